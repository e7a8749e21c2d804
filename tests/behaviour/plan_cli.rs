//! The `plan` command: every Table II primitive with seed 0 finds a feasible plan within 50
//! evaluations; a hopeless task ends with a clear status and exit code 1; a missing file is
//! named with its cause, once.

use crate::common;

use common::dexplan;

#[test]
fn every_primitive_is_planned_within_50_evaluations() {
    for name in ["S", "SC", "R", "L", "P"] {
        let path = format!("scenarios/primitives/{name}.toml");
        let out = dexplan(&["plan", &path, "--seed", "0", "--json"]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let o: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(o["status"], "found", "{name}");
        let evals = o["evaluations"].as_u64().unwrap();
        assert!((1..=50).contains(&evals), "{name}: {evals}");
        let e = &o["plan"]["evaluation"];
        assert_eq!(e["feasible"], true);
        assert!(e["distance"].as_f64().unwrap() <= 0.03);
        println!("{name}: {evals} evaluations, D = {}", e["distance"]);
    }
}

#[test]
fn a_hopeless_task_ends_with_a_clear_status() {
    let text = "[[fingers.base]]\nposition_m = [-0.0506, 0.0, 1.3]\n\
                [[fingers.base]]\nposition_m = [0.0506, 0.0, 1.3]\nyaw_deg = 180.0\n\
                [motion]\n[[motion.segment]]\nprimitive = \"L\"\n";
    let path = common::scenario_file("cli_hopeless", text);
    let out = dexplan(&["plan", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("NoLegalSequence"), "{text}");
}

#[test]
fn a_missing_scenario_is_named_with_its_cause_once() {
    let out = dexplan(&["plan", "no/such/scenario.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains("no/such/scenario.toml: cannot read"),
        "{text}"
    );
    assert_eq!(
        text.matches("No such file or directory").count(),
        1,
        "{text}"
    );
}

#[test]
fn bad_overrides_are_errors() {
    let out = dexplan(&["plan", "scenarios/primitives/S.toml", "--budget", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--budget"));
}
