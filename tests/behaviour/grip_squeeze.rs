//! A feasible plan's finger forces carry internal forces (`grip_utilisation`): the wrench of
//! every step is the ADMM's, each touching finger uses at most the target share of its friction
//! cone where the bounds allow, and no joint torque is raised past half its limit. Checked on
//! the rotating primitive (two fingers on opposite faces) against the same plan without the
//! squeeze (`grip_utilisation = 1`), with the wrench and the utilisations computed here from
//! the plan file alone.

use crate::common;

use dexplan::plan::Problem;
use dexplan::plan::plan_file::{ContactPlan, PlanStep};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// The rotating primitive's plan: finger 1 on −x, then finger 2 on +x, both through the turn.
const TURN: &str = "1,0 1,2 1,2 1,2 1,2 1,2";

fn plan(problem: &Problem) -> ContactPlan {
    let seq = ContactSequence::parse(TURN, 2).unwrap();
    score_sequence(problem, &seq).unwrap()
}

fn rotation(step: &PlanStep) -> UnitQuaternion<f64> {
    let [w, x, y, z] = step.desired.quaternion_wxyz;
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// The step's net finger force and torque about the object's centre, from the file.
fn finger_wrench(step: &PlanStep) -> (Vector3<f64>, Vector3<f64>) {
    let centre = Vector3::from(step.desired.position);
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    for f in &step.fingers {
        if let Some(p) = f.location_world {
            let fw = Vector3::from(f.force_world);
            force += fw;
            torque += (Vector3::from(p) - centre).cross(&fw);
        }
    }
    (force, torque)
}

/// |f_t| / (μ f_n) of every touching finger at a step, from the file; a force under 1 mN
/// needs no friction (0: the solvers leave such forces, pointing anywhere, where nothing is
/// pushed).
fn utilisations(plan: &ContactPlan, step: &PlanStep) -> Vec<f64> {
    let rot = rotation(step);
    step.fingers
        .iter()
        .filter(|f| f.location_object.is_some())
        .map(|f| {
            let region = &plan.regions[f.region - 1];
            let inward = -(rot * Vector3::from(region.normal));
            let force = Vector3::from(f.force_world);
            if force.norm() < 1e-3 {
                return 0.0;
            }
            let fn_ = force.dot(&inward);
            (force - inward * fn_).norm() / (plan.object.mu * fn_)
        })
        .collect()
}

/// The largest |Jᵀf + g| / limit over the joints of the touching fingers at a step, their
/// postures by IK of the tip at the contact.
fn largest_torque_share(problem: &Problem, step: &PlanStep) -> f64 {
    let rot = rotation(step);
    let mut largest: f64 = 0.0;
    for (c, f) in step.fingers.iter().enumerate() {
        let Some(p) = f.location_world else { continue };
        let finger = &problem.task.fingers[c];
        let region = problem.task.region(f.region).unwrap();
        let tip = nalgebra::Point3::from(p) + rot * region.normal * finger.tip_radius;
        let q = finger.ik(&tip, None, &problem.settings().ik_settings()).q;
        let tau = finger.jacobian(&q).transpose() * Vector3::from(f.force_world)
            + finger.gravity_torque(&q, &dexplan::world::GRAVITY);
        for (t, l) in tau.iter().zip(finger.effort_limits()) {
            largest = largest.max(t.abs() / l);
        }
    }
    largest
}

#[test]
fn squeezed_forces_keep_the_wrench_and_hold_with_friction_to_spare() {
    let problem = common::primitive("R");
    let mut loose = problem.clone();
    loose.settings_mut().admm.grip_utilisation = 1.0;
    let (squeezed, plain) = (plan(&problem), plan(&loose));
    assert!(squeezed.evaluation.feasible && plain.evaluation.feasible);
    // The evaluation is the ADMM's, bit for bit.
    assert_eq!(squeezed.evaluation.reward, plain.evaluation.reward);
    assert_eq!(squeezed.evaluation.distance, plain.evaluation.distance);
    let target = problem.settings().admm.grip_utilisation;
    let mut held = 0;
    for (s, p) in squeezed.steps.iter().zip(&plain.steps) {
        let (fs, ts) = finger_wrench(s);
        let (fp, tp) = finger_wrench(p);
        assert!((fs - fp).norm() < 1e-9, "force {fs} vs {fp}");
        assert!((ts - tp).norm() < 1e-9, "torque {ts} vs {tp}");
        let us = utilisations(&squeezed, s);
        let up = utilisations(&plain, p);
        if us.len() < 2 {
            continue;
        }
        for (a, b) in us.iter().zip(&up) {
            // Never worse than the ADMM's; at the target unless a bound stopped it.
            assert!(*a <= b.max(target) + 1e-9, "{a} against {b}");
        }
        if up.iter().any(|u| *u > target + 1e-6) {
            held += 1;
            let worst = us.iter().cloned().fold(0.0, f64::max);
            if worst > target + 1e-6 {
                let share = largest_torque_share(&problem, s);
                assert!(
                    (share - 0.5).abs() < 1e-6,
                    "at {worst}, torques at {share} of limits"
                );
            }
        }
    }
    // The turn's 24 steps use 70 % of the narrowed cones without the squeeze.
    assert!(held >= 20, "{held} steps squeezed");
}
