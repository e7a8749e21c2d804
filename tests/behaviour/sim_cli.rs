//! The simulation commands' errors: a bad backend name, and a plan file made for another
//! scenario, are clear errors (exit code 2).

use crate::common;

use common::dexplan;

#[test]
fn a_bad_backend_name_is_a_clear_error() {
    let out = dexplan(&["run", "scenarios/primitives/S.toml", "--backend", "bullet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bullet") && err.contains("rapier"), "{err}");
}

#[test]
fn a_plan_for_another_scenario_is_refused() {
    let dir = common::temp_dir("mismatch");
    let plan = dir.join("plan.json");
    let out = dexplan(&[
        "plan",
        "scenarios/primitives/S.toml",
        "--out",
        plan.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    // Same motion, a heavier cube.
    let heavy = common::scenario_file(
        "heavy",
        "[object]\nmass_kg = 0.8\n[motion]\n[[motion.segment]]\nprimitive = \"S\"\n",
    );
    let out = dexplan(&[
        "execute",
        heavy.to_str().unwrap(),
        "--plan",
        plan.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("does not match") && err.contains("mass"),
        "{err}"
    );
    // And a file that is not a plan at all.
    let junk = dir.join("junk.json");
    std::fs::write(&junk, "{\"format\": \"something/else\"}").unwrap();
    let out = dexplan(&[
        "execute",
        "scenarios/primitives/S.toml",
        "--plan",
        junk.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("something/else"));
}
