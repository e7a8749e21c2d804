//! The `inspect` command: the pivot's moving modes show 2 ground contacts, suites expand, and a
//! bad scenario is a clear error with exit code 2.

use crate::common;

use common::dexplan;

#[test]
fn pivot_moving_modes_have_two_ground_contacts() {
    let out = dexplan(&["inspect", "scenarios/primitives/P.toml", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let modes = report["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 6);
    for m in &modes[3..] {
        assert_eq!(m["is_static"], false);
        // The final step is at rest on the goal, still on its edge: 2 contacts throughout.
        assert_eq!(m["ground_contacts"], serde_json::json!([2, 2]), "{m}");
    }
    for m in &modes[..3] {
        assert_eq!(m["ground_contacts"], serde_json::json!([4, 4]));
    }
}

#[test]
fn the_suite_expands_to_its_five_tasks_and_every_face_is_reachable_at_rest() {
    let out = dexplan(&["inspect", "scenarios/primitives/suite.toml", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let reports: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let names: Vec<&str> = reports
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["S", "SC", "R", "L", "P"]);
    // At the start pose, between them the two fingers reach all five faces (SPEC §6).
    let first = &reports[0]["modes"][0]["reachable"];
    let mut all: Vec<u64> = first
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|f| f.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()))
        .collect();
    all.sort();
    all.dedup();
    assert_eq!(all, [1, 2, 3, 4, 5]);
}

#[test]
fn a_bad_scenario_is_a_clear_error() {
    let path = common::scenario_file(
        "cli_bad",
        "[object]\nmass_kg = -1\n[motion]\n[[motion.segment]]\nprimitive = \"S\"\n",
    );
    let out = dexplan(&["inspect", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("object.mass_kg") && err.contains("must be in [0.001, 1000] kg"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}
