//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dexplan::task::Task;
use std::path::{Path, PathBuf};

/// Path of a file in the repository.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Loads one of the shipped Table II primitives.
pub fn primitive(name: &str) -> Task {
    Task::load(&repo(&format!("scenarios/primitives/{name}.toml"))).expect("shipped scenario loads")
}

/// Writes `text` to a fresh scenario file in a temporary folder and returns its path.
pub fn scenario_file(tag: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dexplan-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs the dexplan binary in the repository root.
pub fn dexplan(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dexplan"))
        .args(args)
        .current_dir(repo(""))
        .output()
        .expect("the dexplan binary runs")
}
