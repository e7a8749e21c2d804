//! Bad scenario input: every class of invalid value is refused with an error that names the
//! file and the field, and nothing panics.

use crate::common;

use dexplan::scenario::Scenario;

/// A valid scenario with `patch` lines spliced in at the top level or into a table.
fn with(table: &str, line: &str) -> String {
    let mut text = String::from("name = \"x\"\n");
    for t in [
        "object",
        "ground",
        "regions",
        "fingers",
        "planner.ik",
        "planner.mcts",
    ] {
        text.push_str(&format!("[{t}]\n"));
        if t == table {
            text.push_str(line);
            text.push('\n');
        }
    }
    text.push_str("[motion]\n");
    if table == "motion" {
        text.push_str(line);
        text.push('\n');
    }
    text.push_str("[[motion.segment]]\nprimitive = \"S\"\n");
    if table == "motion.segment" {
        text.push_str(line);
        text.push('\n');
    }
    text
}

/// Loads the scenario and returns the error text, which must name `field` and the file.
fn refused(tag: &str, text: &str, field: &str) -> String {
    let path = common::scenario_file(tag, text);
    let err = Scenario::load(&path)
        .expect_err("must be refused")
        .to_string();
    assert!(err.contains(field), "error should name `{field}`: {err}");
    assert!(
        err.contains(&path.display().to_string()),
        "error should name the file: {err}"
    );
    err
}

#[test]
fn the_template_itself_is_valid() {
    let path = common::scenario_file("valid", &with("", ""));
    Scenario::load(&path).expect("valid");
}

#[test]
fn zero_or_negative_mass() {
    refused("mass0", &with("object", "mass_kg = 0.0"), "object.mass_kg");
    refused(
        "massneg",
        &with("object", "mass_kg = -1.0"),
        "object.mass_kg",
    );
}

#[test]
fn values_outside_the_physical_range() {
    // Each of these was accepted once and gave inf, null velocities or centimetres of nothing.
    for (tag, table, line, field) in [
        ("heavy", "object", "mass_kg = 1e308", "object.mass_kg"),
        (
            "huge",
            "object",
            "size_m = [0.1, 0.1, 1e6]",
            "object.size_m",
        ),
        ("dt", "motion", "dt_s = 5e-324", "motion.dt_s"),
        (
            "tip",
            "fingers",
            "tip_radius_m = 1e308",
            "fingers.tip_radius_m",
        ),
    ] {
        let err = refused(tag, &with(table, line), field);
        assert!(err.contains("the range dexplan is made for"), "{err}");
    }
    let yaw = "base = [{ position_m = [0.0, 0.0, 0.32], yaw_deg = -1e308 }]";
    refused("yaw", &with("fingers", yaw), "fingers.base[0].yaw_deg");
    let settle = format!("{}[sim]\nsettle_s = 1000.0\n", with("", ""));
    refused("settle", &settle, "settle_s");
}

#[test]
fn negative_friction() {
    refused("mu", &with("object", "mu = -0.1"), "object.mu");
    refused("mue", &with("ground", "mu = -0.5"), "ground.mu");
}

#[test]
fn friction_margins_outside_zero_to_one() {
    for field in ["friction_margin", "ground_friction_margin"] {
        for value in ["1.0", "-0.1"] {
            let text = format!("{}[planner.admm]\n{field} = {value}\n", with("", ""));
            let err = refused(field, &text, field);
            assert!(err.contains("must be in [0, 1)"), "{err}");
        }
    }
}

#[test]
fn torque_test_residual_not_positive() {
    for value in ["0.0", "-1e-3", "inf"] {
        let text = format!(
            "{}[planner.admm]\ntorque_test_residual = {value}\n",
            with("", "")
        );
        let err = refused("torque_test", &text, "torque_test_residual");
        assert!(err.contains("must be a positive number"), "{err}");
    }
}

#[test]
fn restart_probe_iterations_zero() {
    let field = "restart_probe_iterations";
    let text = format!(
        "{}[planner.admm]\nrestarts = 8\n{field} = 0\n",
        with("", "")
    );
    let err = refused(field, &text, field);
    assert!(err.contains("at least 1"), "{err}");
}

#[test]
fn not_a_number() {
    let e = refused(
        "nan",
        &with("object", "size_m = [0.1, nan, 0.1]"),
        "object.size_m",
    );
    assert!(e.contains("finite"), "{e}");
    refused("inf", &with("ground", "height_m = inf"), "ground.height_m");
}

#[test]
fn unknown_fields() {
    refused("unk", &with("object", "colour = \"red\""), "colour");
    refused("unk2", &with("motion.segment", "speed = 2.0"), "speed");
}

#[test]
fn wrong_types() {
    refused("type", &with("object", "mass_kg = \"heavy\""), "mass_kg");
    refused(
        "prim",
        "[motion]\n[[motion.segment]]\nprimitive = \"Q\"\n",
        "primitive",
    );
}

#[test]
fn a_goal_through_the_ground() {
    let e = refused(
        "ground",
        &with("motion.segment", "offset_m = [0.0, 0.0, -0.05]"),
        "motion.segment[0]",
    );
    assert!(e.contains("through the ground"), "{e}");
    refused(
        "startground",
        &with("object", "start_position_m = [0.0, 0.0, 0.01]"),
        "object.start_position_m",
    );
}

#[test]
fn trajectory_length_not_a_multiple_of_d() {
    let e = refused("d", &with("motion", "mode_steps = 7"), "motion.mode_steps");
    assert!(e.contains("multiple"), "{e}");
}

#[test]
fn region_larger_than_its_face() {
    let e = refused(
        "region",
        &with("regions", "half_size_m = [0.06, 0.04]"),
        "regions.half_size_m",
    );
    assert!(e.contains("larger"), "{e}");
}

#[test]
fn bad_inertia() {
    refused(
        "inertia",
        &with(
            "object",
            "inertia_kgm2 = [[1e-3, 0, 0], [0, -1e-3, 0], [0, 0, 1e-3]]",
        ),
        "object.inertia_kgm2",
    );
}

#[test]
fn bad_motion_specs() {
    refused("nomotion", "[motion]\n", "motion");
    refused(
        "both",
        &with(
            "motion",
            "random = { primitive = \"SC\", count = 2, seed = 1 }",
        ),
        "motion",
    );
    refused(
        "count",
        "[motion]\nrandom = { primitive = \"SC\", count = 0, seed = 1 }\n",
        "motion.random.count",
    );
    refused(
        "rot180",
        &with("motion.segment", "rotation_deg = [0, 0, 180]"),
        "rotation_deg",
    );
    refused("dt", &with("motion", "dt_s = 0.0"), "motion.dt_s");
}

#[test]
fn bad_fingers_and_planner_settings() {
    refused(
        "tip",
        &with("fingers", "tip_radius_m = -0.01"),
        "fingers.tip_radius_m",
    );
    refused(
        "model",
        &with("fingers", "model = \"missing.urdf\""),
        "fingers.model",
    );
    refused(
        "ik",
        &with("planner.ik", "tolerance_m = 0.0"),
        "planner.ik.tolerance_m",
    );
    refused(
        "kept",
        &with("planner.mcts", "value_kept_on_failure = 1.5"),
        "planner.mcts.value_kept_on_failure",
    );
    refused(
        "faces",
        &with("regions", "faces = [\"-x\", \"-x\"]"),
        "regions.faces[1]",
    );
}

#[test]
fn a_random_composite_loads_and_is_seeded() {
    let text = "[motion]\nrandom = { primitive = \"SC\", count = 4, seed = 7 }\n";
    let a = Scenario::load(&common::scenario_file("rand_a", text))
        .unwrap()
        .problem
        .task;
    let b = Scenario::load(&common::scenario_file("rand_b", text))
        .unwrap()
        .problem
        .task;
    assert_eq!(a.trajectory.len(), 192);
    assert_eq!(a.trajectory.final_pose(), b.trajectory.final_pose());
    let other = "[motion]\nrandom = { primitive = \"SC\", count = 4, seed = 8 }\n";
    let c = Scenario::load(&common::scenario_file("rand_c", other))
        .unwrap()
        .problem
        .task;
    assert_ne!(a.trajectory.final_pose(), c.trajectory.final_pose());
}

#[test]
fn motions_too_long_to_hold_are_refused_before_they_are_built() {
    // Ten million static steps aborted on allocation; a segment count that overflows would
    // panic. Both are refused by length.
    let e = refused(
        "long",
        &with("motion", "static_steps = 10000000"),
        "motion.static_steps",
    );
    assert!(e.contains("20000"), "{e}");
    refused(
        "overflow",
        &with("motion", "static_steps = 9223372036854775807"),
        "motion.static_steps",
    );
    let many = "[motion]\n[motion.random]\nprimitive = \"SC\"\ncount = 100000\nseed = 1\n";
    refused("count", many, "motion.random.count");
}

#[test]
fn grip_utilisation_outside_its_range() {
    for value in ["0.0", "1.5", "nan"] {
        let text = format!(
            "{}[planner.admm]\ngrip_utilisation = {value}\n",
            with("", "")
        );
        let err = refused("grip", &text, "grip_utilisation");
        assert!(err.contains("must be in (0, 1]"), "{err}");
    }
}

#[test]
fn robust_mu_outside_its_range() {
    for value in ["-0.1", "1.0"] {
        let text = format!("{}[sim]\nrobust_mu = {value}\n", with("", ""));
        let err = refused("robust", &text, "robust_mu");
        assert!(err.contains("must be in [0, 1)"), "{err}");
    }
}
