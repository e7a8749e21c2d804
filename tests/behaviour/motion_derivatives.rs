//! Desired motions: twist and acceleration of every primitive against central differences of
//! the poses on a fine time grid, and the screw shapes (pivot edge, arcs).

use crate::common;

use dexplan::motion::{Goal, Primitive, screw_state, se3};
use dexplan::world::BoxObject;
use nalgebra::{Isometry3, Vector3};

/// World angular velocity from two orientations h apart: log(R(t+h) R(t−h)ᵀ) / 2h.
fn omega_fd(a: &Isometry3<f64>, b: &Isometry3<f64>, h: f64) -> Vector3<f64> {
    (b.rotation * a.rotation.inverse()).scaled_axis() / (2.0 * h)
}

#[test]
fn twist_and_acceleration_match_central_differences() {
    let cube = BoxObject::default();
    let start = Isometry3::translation(0.0, 0.0, 0.05);
    let duration = 2.4;
    let h = 1e-5;
    for p in Primitive::ALL {
        let goal = Goal::table2(p).resolve(&start, &cube);
        let xi = se3::log(&(start.inverse() * goal));
        for k in 1..200 {
            let tau = k as f64 / 200.0;
            let dtau = h / duration;
            let s = screw_state(&start, &xi, tau, duration);
            let sm = screw_state(&start, &xi, tau - dtau, duration);
            let sp = screw_state(&start, &xi, tau + dtau, duration);
            let v_fd = (sp.pose.translation.vector - sm.pose.translation.vector) / (2.0 * h);
            let w_fd = omega_fd(&sm.pose, &sp.pose, h);
            let a_fd = (sp.velocity - sm.velocity) / (2.0 * h);
            let al_fd = (sp.angular_velocity - sm.angular_velocity) / (2.0 * h);
            // Second-pose differences: p(t+h) − 2p(t) + p(t−h) over h², independent of the
            // analytic velocity.
            let a_pose_fd = (sp.pose.translation.vector - 2.0 * s.pose.translation.vector
                + sm.pose.translation.vector)
                / (h * h);
            // Central differences err by O(h²) ≈ 1e-10 relative; rounding in the quotients
            // is ≈ 1e-16/h = 1e-11 (first) and 1e-16/h² = 1e-6 (second differences).
            assert!((s.velocity - v_fd).norm() < 1e-8, "{p:?} v at τ = {tau}");
            assert!(
                (s.angular_velocity - w_fd).norm() < 1e-8,
                "{p:?} ω at τ = {tau}"
            );
            assert!(
                (s.acceleration - a_fd).norm() < 1e-7,
                "{p:?} a at τ = {tau}"
            );
            assert!(
                (s.angular_acceleration - al_fd).norm() < 1e-7,
                "{p:?} α at τ = {tau}"
            );
            assert!(
                (s.acceleration - a_pose_fd).norm() < 1e-4,
                "{p:?} a from poses"
            );
        }
    }
}

#[test]
fn trajectory_steps_are_static_then_moving_and_end_on_the_goal() {
    for name in ["S", "SC", "R", "L", "P"] {
        let task = common::primitive(name).task;
        let traj = &task.trajectory;
        assert_eq!(traj.len(), 48);
        assert_eq!(traj.modes(), 6);
        for t in 0..24 {
            assert!(traj.steps[t].is_static(0.0), "{name} step {t}");
        }
        for t in 24..47 {
            assert!(!traj.steps[t].is_static(1e-9), "{name} step {t}");
        }
        assert!(traj.steps[47].is_static(0.0));
        let goal = Goal::table2(task.goals[0].primitive).resolve(&task.start, &task.object);
        assert_eq!(traj.final_pose(), goal);
    }
}

#[test]
fn sliding_with_curvature_follows_an_arc() {
    // The screw of a planar move with yaw is a rotation about a vertical axis: every step is
    // the same distance from that axis.
    let task = common::primitive("SC").task;
    let xi = se3::log(&(task.start.inverse() * task.trajectory.final_pose()));
    let w = xi.phi;
    let axis_point = w.cross(&xi.rho) / w.norm_squared() + task.start.translation.vector;
    let radius = |p: Vector3<f64>| {
        let d = p - axis_point;
        (d - w.normalize() * d.dot(&w.normalize())).norm()
    };
    let r0 = radius(task.start.translation.vector);
    assert!(r0 > 0.01);
    for s in &task.trajectory.steps {
        assert!((radius(s.pose.translation.vector) - r0).abs() < 1e-12);
    }
}
