//! Pinches hold a lifted object from above its centre of mass (`pinch_height`): two point
//! contacts cannot resist a turn about the line through them, and a line through the centre
//! leaves the object in neutral balance about it. Checked on the lift's plan against the
//! region geometry computed here from the scenario (the highest point of the finger's face
//! region at the step's pose), and against the same plan with the rows off (`pinch_height = 0`),
//! where the contacts sit at the centre's height, where the lever cost pulls them.

use crate::common;

use dexplan::plan::Problem;
use dexplan::plan::plan_file::ContactPlan;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

const LIFT: &str = "3,4 3,0 3,4 3,4 3,4 3,4";

fn plan(problem: &Problem) -> ContactPlan {
    let seq = ContactSequence::parse(LIFT, 2).unwrap();
    score_sequence(problem, &seq).unwrap()
}

/// Per step held by the fingers alone, each finger's height above the centre of mass and the
/// height of its region's highest point (world up, metres).
fn pinch_heights(problem: &Problem, plan: &ContactPlan) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for step in plan.steps.iter().filter(|s| s.ground.is_empty()) {
        let [w, x, y, z] = step.desired.quaternion_wxyz;
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let touching: Vec<_> = step
            .fingers
            .iter()
            .filter_map(|f| f.location_object.map(|p| (f.region, p)))
            .collect();
        if touching.len() < 2 {
            continue;
        }
        for (id, p) in touching {
            let region = problem.task.regions.iter().find(|r| r.id == id).unwrap();
            let up = |v: Vector3<f64>| (rotation * v).z;
            let top = up(region.center.coords)
                + (0..2)
                    .map(|i| up(region.tangents[i]).abs() * region.half_size[i])
                    .sum::<f64>();
            out.push((up(Vector3::from(p)), top));
        }
    }
    out
}

#[test]
fn a_lift_is_pinched_above_the_centre_of_mass() {
    let problem = common::primitive("L");
    let share = problem.settings().admm.pinch_height;
    assert_eq!(share, 0.5, "the default");
    let lifted = plan(&problem);
    assert!(lifted.evaluation.feasible);
    let heights = pinch_heights(&problem, &lifted);
    assert!(heights.len() >= 20, "{} pinched steps", heights.len());
    for (h, top) in heights {
        assert!(top > 0.0);
        // The interior point stops a hair inside; 1e-6 m.
        assert!(h >= share * top - 1e-6, "{h} m below {share} x {top} m");
    }
}

#[test]
fn without_the_rows_the_pinch_goes_through_the_centre() {
    let mut problem = common::primitive("L");
    problem.settings_mut().admm.pinch_height = 0.0;
    let through = plan(&problem);
    assert!(through.evaluation.feasible);
    for (h, top) in pinch_heights(&problem, &through) {
        assert!(h.abs() < 1e-3 * top, "{h} m off the centre's height");
    }
}
