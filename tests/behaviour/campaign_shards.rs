//! Campaigns: shards run as separate processes (one by `--shard`, one by Slurm's variables)
//! and merged give the same lines and report as the campaign run whole; a variant run alone by
//! its index gives its line; a rerun resumes everything; a bad campaign file names its field.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A campaign of 2 variants of S and 2 of L (fast primitives) with task and world draws.
fn campaign_file(dir: &Path) -> PathBuf {
    let suite = dir.join("suite.toml");
    let s = common::repo("scenarios/primitives/S.toml");
    let l = common::repo("scenarios/primitives/L.toml");
    std::fs::write(&suite, format!("scenarios = [{s:?}, {l:?}]\n")).unwrap();
    let file = dir.join("small.toml");
    std::fs::write(
        &file,
        "base = \"suite.toml\"\ncount = 2\nseed = 11\n\
         [task]\nmass_kg = [0.3, 0.9]\nsize_scale = [0.8, 1.1]\ngoal_scale = { values = [0.8, 1.2] }\n\
         [world]\nmu_factor = [0.8, 1.2]\n",
    )
    .unwrap();
    file
}

fn dexplan(args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dexplan"));
    c.args(args).current_dir(common::repo(""));
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

fn ok(out: Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// The lines of a lines file without their wall times, by index.
fn lines_without_times(file: &Path) -> Vec<serde_json::Value> {
    let mut lines: Vec<serde_json::Value> = std::fs::read_to_string(file)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            for t in ["plan_time_s", "sim_time_s", "realtime_factor"] {
                v["result"].as_object_mut().map(|r| r.remove(t));
            }
            v
        })
        .collect();
    lines.sort_by_key(|v| v["index"].as_u64());
    lines
}

/// The report from its first section on (the header holds wall time and the command).
fn report_body(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("report.md")).unwrap();
    text[text.find("## Success").expect("a Success section")..].to_string()
}

#[test]
fn merged_shards_equal_the_whole_campaign() {
    let dir = common::temp_dir("shards");
    let file = campaign_file(&dir);
    let f = file.to_str().unwrap();
    let whole = dir.join("whole");
    let shards = dir.join("shards");
    let merged = dir.join("merged");
    let (w, s, m) = (
        whole.to_str().unwrap(),
        shards.to_str().unwrap(),
        merged.to_str().unwrap(),
    );
    let printed = ok(
        dexplan(&["campaign", f, "--out", w, "--record-worst", "0"], &[])
            .output()
            .unwrap(),
    );
    assert!(printed.contains("4 of 4 variants done"), "{printed}");
    // Two shards at once, as two processes: one by --shard, one as Slurm array task 1 of 2.
    let first = dexplan(&["campaign", f, "--out", s, "--shard", "0/2"], &[])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
    ];
    let second = ok(dexplan(&["campaign", f, "--out", s], &slurm)
        .output()
        .unwrap());
    assert!(second.contains("2 of 2 variants done"), "{second}");
    assert!(first.wait_with_output().unwrap().status.success());
    assert!(shards.join("variants-0-of-2.jsonl").exists());
    assert!(shards.join("variants-1-of-2.jsonl").exists());
    assert!(
        !shards.join("report.md").exists(),
        "a shard writes no report"
    );
    let printed = ok(dexplan(&["merge", s, "--out", m], &[]).output().unwrap());
    assert!(printed.contains("4 of 4 variants merged"), "{printed}");
    assert_eq!(
        lines_without_times(&whole.join("variants.jsonl")),
        lines_without_times(&merged.join("variants.jsonl"))
    );
    assert_eq!(report_body(&whole), report_body(&merged));

    // Variant 3 alone, by its index, ends as the campaign's line says.
    let alone = dexplan(&["campaign", f, "--variant", "3"], &[])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&alone.stdout);
    let line = &lines_without_times(&whole.join("variants.jsonl"))[3];
    let outcome = line["outcome"].as_str().unwrap();
    assert!(
        text.to_lowercase().contains(&outcome.replace('_', "")),
        "{text} vs {outcome}"
    );
    let cm = line["result"]["sim_error"][0].as_f64().unwrap();
    assert!(text.contains(&format!("{cm:.2}")), "{text} vs {cm}");

    // A rerun resumes every variant and appends nothing.
    let before = std::fs::read_to_string(whole.join("variants.jsonl")).unwrap();
    let printed = ok(
        dexplan(&["campaign", f, "--out", w, "--record-worst", "0"], &[])
            .output()
            .unwrap(),
    );
    assert_eq!(printed.matches("(resumed)").count(), 4, "{printed}");
    assert_eq!(
        before,
        std::fs::read_to_string(whole.join("variants.jsonl")).unwrap()
    );
    // Another count is another campaign: refused, not mixed.
    let other = dexplan(&["campaign", f, "--out", w, "--count", "1"], &[])
        .output()
        .unwrap();
    assert!(!other.status.success());
    assert!(String::from_utf8_lossy(&other.stderr).contains("--fresh"));
}

#[test]
fn a_bad_campaign_file_names_its_field() {
    let dir = common::temp_dir("bad");
    campaign_file(&dir);
    let cases = [
        ("[task]\nmass_kg = [1.0, 0.5]\n", "task.mass_kg"),
        ("[world]\nmu_factor = { values = [] }\n", "world.mu_factor"),
        ("[task]\nmass = [1.0, 2.0]\n", "mass"),
        ("count = 0\n", "count"),
    ];
    for (i, (extra, field)) in cases.iter().enumerate() {
        let count = if extra.starts_with("count") {
            ""
        } else {
            "count = 2\n"
        };
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, format!("base = \"suite.toml\"\n{count}{extra}")).unwrap();
        let out = dexplan(
            &[
                "campaign",
                file.to_str().unwrap(),
                "--out",
                "/nonexistent/x",
            ],
            &[],
        )
        .output()
        .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra}: {err}");
        assert!(err.contains(&format!("bad{i}.toml")), "{extra}: {err}");
        assert!(err.contains(field), "{extra}: {err}");
    }
}
