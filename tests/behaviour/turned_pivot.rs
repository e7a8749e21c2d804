//! A pivot segment without a rotation tips the object over its own edge wherever it is turned:
//! Table II's 45° about the object's y axis where the segment starts (as random composites
//! draw pivots), so a cube turned 30° about z ends at R₀·R_y(45°), resting on the same bottom
//! edge it pivoted about, not balanced on a vertex; given explicitly, a rotation stays in world
//! axes.

use crate::common;
use dexplan::scenario::Scenario;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

fn end_pose(extra: &str) -> (Isometry3<f64>, Isometry3<f64>, dexplan::world::BoxObject) {
    let text = format!(
        "[object]\nstart_rotation_deg = [0, 0, 30]\n[motion]\n[[motion.segment]]\nprimitive = \"P\"\n{extra}"
    );
    let task = Scenario::load(&common::scenario_file("turned_pivot", &text))
        .unwrap()
        .problem
        .task;
    let steps = &task.trajectory.steps;
    (steps[0].pose, steps.last().unwrap().pose, task.object)
}

/// The vertices within 1 µm of the lowest one, in world coordinates.
fn lowest(pose: &Isometry3<f64>, object: &dexplan::world::BoxObject) -> Vec<Vector3<f64>> {
    let v: Vec<Vector3<f64>> = object
        .vertices()
        .iter()
        .map(|p| (pose * p).coords)
        .collect();
    let z = v.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    v.into_iter().filter(|p| p.z < z + 1e-6).collect()
}

#[test]
fn a_turned_cube_pivots_over_its_own_edge() {
    let (start, end, object) = end_pose("");
    let deg = std::f64::consts::PI / 180.0;
    let want = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30.0 * deg)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 45.0 * deg);
    assert!(
        end.rotation.angle_to(&want) < 1e-9,
        "{:?}",
        end.rotation.euler_angles()
    );
    // It ends on one edge, which was on the ground at the start and has not moved.
    let edge = lowest(&end, &object);
    assert_eq!(edge.len(), 2, "ends on {} vertices", edge.len());
    let before = lowest(&start, &object);
    for p in &edge {
        assert!(
            before.iter().any(|q| (p - q).norm() < 1e-9),
            "the edge moved: {p}"
        );
    }
}

#[test]
fn an_explicit_rotation_stays_in_world_axes() {
    let (_, end, _) = end_pose("rotation_deg = [0, 45, 0]\n");
    let deg = std::f64::consts::PI / 180.0;
    let want = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 45.0 * deg)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30.0 * deg);
    assert!(end.rotation.angle_to(&want) < 1e-9);
}
