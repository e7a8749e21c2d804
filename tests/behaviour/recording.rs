//! Recordings: `--record` writes an .rrd that the matching Rerun command verifies and decodes
//! to the plan's own numbers.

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

/// Runs `rerun ARGS`, returning stdout and stderr together.
fn rerun_output(args: &[&str], file: &std::path::Path) -> (bool, String) {
    let out = Command::new(rerun())
        .args(args)
        .arg(file)
        .env("RERUN_ANALYTICS", "false")
        .output()
        .expect("rerun runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

/// The (index, value) rows of the one-scalar entity `entity` in rerun's table print of a
/// recording (`rrd print -vvv`): the second and third cells of every row line of its chunks.
fn printed_scalars(print: &str, entity: &str) -> Vec<(i64, f64)> {
    let mut rows = Vec::new();
    let mut inside = false;
    for line in print.lines() {
        if line.starts_with("Chunk(") {
            inside = line.ends_with(&format!("- {entity} - "));
        } else if inside && line.contains("row_") {
            let cells: Vec<&str> = line
                .split('┆')
                .map(|c| c.trim_matches([' ', '│']))
                .collect();
            let value = cells[2].trim_matches(['[', ']']);
            rows.push((cells[1].parse().unwrap(), value.parse().unwrap()));
        }
    }
    rows
}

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
    let plan_json = dir.join("plan.json");
    let out = dexplan(&[
        "plan",
        "scenarios/primitives/S.toml",
        "--record",
        plan_rrd.to_str().unwrap(),
        "--out",
        plan_json.to_str().unwrap(),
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
    assert_eq!(names, ["plan.json", "plan.rrd", "run.rrd"]);
    // dexplan writes no RRD footer (the chunk index rerun adds for random access into large
    // files; the viewer loads files without one), so `verify` is told not to require it.
    for file in [&run_rrd, &plan_rrd] {
        let (ok, text) = rerun_output(&["rrd", "verify", "--check-footers", "false"], file);
        assert!(
            ok && text.contains("verified without error"),
            "{}: {text}",
            file.display()
        );
    }
    // rerun's decoder reads back the plan's torque residual at every plan step, bit for bit.
    let (ok, print) = rerun_output(&["rrd", "print", "-vvv"], &plan_rrd);
    assert!(ok, "{print}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan_json).unwrap()).unwrap();
    let expected: Vec<(i64, f64)> = (plan["steps"].as_array().unwrap().iter().enumerate())
        .map(|(k, s)| (k as i64, s["residual"]["torque"].as_f64().unwrap()))
        .collect();
    assert_eq!(expected.len(), 48);
    assert_eq!(printed_scalars(&print, "/plan/torque_residual"), expected);
    // rerun's chunk store takes every row of the execution recording: `rrd optimize` loads it
    // and writes it out again with rerun's own encoder (footer included), which then verifies
    // fully and holds the same number of rows.
    let optimized = dir.join("run-optimized.rrd");
    let target = optimized.to_str().unwrap();
    let (ok, text) = rerun_output(&["rrd", "optimize", "-o", target], &run_rrd);
    assert!(ok, "{text}");
    let (ok, text) = rerun_output(&["rrd", "verify"], &optimized);
    assert!(ok && text.contains("verified without error"), "{text}");
    let rows = |file: &std::path::Path| {
        let (ok, text) = rerun_output(&["rrd", "stats"], file);
        assert!(ok, "{text}");
        let line = text
            .lines()
            .find(|l| l.starts_with("num_rows ="))
            .map(str::to_string);
        line.unwrap_or_else(|| panic!("no num_rows in {text}"))
    };
    assert_eq!(rows(&run_rrd), rows(&optimized));
    // The execution recording holds both timelines and the scene's entities.
    let (_, text) = rerun_output(&["rrd", "stats"], &run_rrd);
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
