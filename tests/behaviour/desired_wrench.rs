//! The desired wrench: a static cube needs exactly its weight; replaying the desired wrench
//! through the integrator lands near the goal.

use crate::common;

use dexplan::dynamics::{PoseError, integrate};
use dexplan::motion::se3;

#[test]
fn a_static_cube_needs_exactly_its_weight() {
    let task = common::primitive("S").task;
    for t in 0..24 {
        let w = task.wrenches[t];
        assert_eq!(w.force, nalgebra::Vector3::new(0.0, 0.0, 0.5 * 9.81));
        assert_eq!(w.torque, nalgebra::Vector3::zeros());
    }
}

#[test]
fn integrating_the_desired_wrench_ends_near_the_goal() {
    for name in ["S", "SC", "R", "L", "P"] {
        let task = common::primitive(name).task;
        let n = task.trajectory.len();
        let wrenches = &task.wrenches[..n - 1];
        let poses = integrate(
            &task.object,
            &task.start,
            wrenches,
            task.trajectory.timing.dt,
        );
        let err = PoseError::between(&poses[n - 1], &task.trajectory.final_pose(), 0.1);
        println!(
            "{name}: D = {:.3e} ({:.4} cm, {:.4} deg)",
            err.distance,
            err.cm(),
            err.deg()
        );
        // The scheme's own error, in closed form: v_{k+1} is the left Riemann sum of a(t),
        // which lags v(t) by h/2·a(t) − h²/12·(j(t) − j(0)); the position update
        // p ← p + h·v_{k+1} turns the first term into the (exact to O(h²)) midpoint rule,
        // and the second integrates to −h²·j(0)·T_m/12. With minimum-jerk timing
        // j(0) = 60·|ξ|/T_m³ along the screw, so D ≈ 5h²/T_m² · (|ρ| + β|φ|).
        let h = task.trajectory.timing.dt;
        let tm = task.trajectory.timing.moving_steps as f64 * h;
        let xi = se3::log(&(task.start.inverse() * task.trajectory.final_pose()));
        let predicted = 5.0 * h * h / (tm * tm) * (xi.rho.norm() + 0.1 * xi.phi.norm());
        println!("{name}: predicted D = {predicted:.3e}");
        // Measured: within 0.2 % of the closed form for all five; the O(h⁴) rest is far
        // below the 5 % allowed here.
        assert!(
            (err.distance - predicted).abs() <= 0.05 * predicted,
            "{name}: D = {} vs closed form {predicted}",
            err.distance
        );
    }
}
