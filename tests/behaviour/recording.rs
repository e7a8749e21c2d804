//! Recordings: `--record` writes an .rrd that the matching Rerun command verifies.

use crate::common;

use std::path::PathBuf;
use std::process::Command;

/// The `rerun` command: $DEXPLAN_RERUN, or the one `scripts/setup-rerun.sh` installs.
fn rerun() -> PathBuf {
    let path = std::env::var_os("DEXPLAN_RERUN")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::repo(".tools/rerun-0.36.3/rerun"));
    assert!(
        path.is_file(),
        "{} not found: run `bash scripts/setup-rerun.sh` (the README's test command does)",
        path.display()
    );
    path
}

use common::dexplan;

#[test]
fn run_and_plan_recordings_verify_with_the_rerun_command() {
    let dir = common::temp_dir("rrd");
    let run_rrd = dir.join("run.rrd");
    let plan_rrd = dir.join("plan.rrd");
    let out = dexplan(&[
        "run",
        "scenarios/primitives/L.toml",
        "--record",
        run_rrd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = dexplan(&[
        "plan",
        "scenarios/primitives/S.toml",
        "--record",
        plan_rrd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Each recording is written beside its file and renamed when finished: nothing else is left.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["plan.rrd", "run.rrd"]);
    for file in [&run_rrd, &plan_rrd] {
        let v = Command::new(rerun())
            .args(["rrd", "verify"])
            .arg(file)
            .env("RERUN_ANALYTICS", "false")
            .output()
            .expect("rerun runs");
        assert!(
            v.status.success()
                && String::from_utf8_lossy(&v.stderr).contains("verified without error"),
            "{}: {}{}",
            file.display(),
            String::from_utf8_lossy(&v.stdout),
            String::from_utf8_lossy(&v.stderr)
        );
    }
    // The execution recording holds both timelines and the scene's entities.
    let stats = Command::new(rerun())
        .args(["rrd", "stats"])
        .arg(&run_rrd)
        .output()
        .expect("rerun runs");
    let text = String::from_utf8_lossy(&stats.stdout).to_string()
        + &String::from_utf8_lossy(&stats.stderr);
    for needle in [
        "sim_time",
        "plan_step",
        "world/object",
        "world/finger_1/links",
        "error/position_cm",
    ] {
        assert!(text.contains(needle), "`rerun rrd print` shows no {needle}");
    }
}
