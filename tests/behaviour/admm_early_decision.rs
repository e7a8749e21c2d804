//! Failing sequences decided early: a mode whose forces cannot meet the z-update's constraints
//! rejects every sequence through it before any iteration, with the verdict the full first
//! z-update gives (checked on a fresh problem, which knows no mode); a feasible sequence is
//! scored bit for bit the same whatever the problem learnt before (the modes' verdicts and the
//! first iteration's step solutions); a run at a fixed point off balance ends in a few
//! iterations with the verdict and pose error of the patient run.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

fn seq(text: &str) -> ContactSequence {
    ContactSequence::parse(text, 2).unwrap()
}

#[test]
fn a_mode_without_forces_rejects_every_sequence_through_it() {
    // Lifting: in mode 3 the cube is in the air, and with no finger on it nothing holds it up.
    let problem = common::primitive("L");
    let first = score_sequence(&problem, &seq("3,4 3,0 3,4 0,0 3,4 3,4")).unwrap();
    assert_eq!(first.evaluation.admm_status, AdmmStatus::Infeasible);
    assert_eq!(first.evaluation.admm_iterations, 0);
    // Another sequence through the same mode, on the problem that has seen it, and on a fresh
    // one where the full first z-update decides.
    let other = seq("3,4 3,0 1,4 0,0 1,4 1,4");
    let known = score_sequence(&problem, &other).unwrap().evaluation;
    let fresh = score_sequence(&common::primitive("L"), &other)
        .unwrap()
        .evaluation;
    for e in [&known, &fresh] {
        assert_eq!(e.admm_status, AdmmStatus::Infeasible);
        assert_eq!(e.admm_iterations, 0);
        assert!(!e.feasible);
        assert_eq!(e.reward, 0.0);
    }
    assert_eq!(known.distance, fresh.distance);
}

#[test]
fn a_feasible_sequence_scores_the_same_whatever_was_learnt_before() {
    let feasible = seq("3,4 3,0 3,4 3,4 3,4 3,4");
    let fresh = score_sequence(&common::primitive("L"), &feasible).unwrap();
    let problem = common::primitive("L");
    for text in ["3,4 3,0 3,4 0,0 3,4 3,4", "0,0 0,0 0,0 0,0 0,0 0,0"] {
        score_sequence(&problem, &seq(text)).unwrap();
    }
    let after = score_sequence(&problem, &feasible).unwrap();
    assert!(fresh.evaluation.feasible);
    assert_eq!(after.evaluation.distance, fresh.evaluation.distance);
    assert_eq!(after.evaluation.admm_trace, fresh.evaluation.admm_trace);
}

#[test]
fn a_run_at_a_fixed_point_ends_early_with_the_same_verdict_and_pose_error() {
    // Rotating with a finger on the top and margins on: the torque residual stays near
    // 0.12 N·m (1e5 times the tolerance) from the third iteration on and stops changing.
    // Second method: the patient run without the fixed-point test, to its 25 stalls. (The
    // torque test, which decides this sequence after two iterations, is off in both.)
    let text = "1,4 1,0 1,5 1,5 1,5 1,5";
    let mut problem = common::primitive("R");
    problem.settings_mut().admm.torque_test = false;
    let quick = score_sequence(&problem, &seq(text)).unwrap().evaluation;
    problem.settings_mut().admm.fixed_point_window = 0;
    let patient = score_sequence(&problem, &seq(text)).unwrap().evaluation;
    assert_eq!(patient.admm_status, AdmmStatus::Stalled);
    assert!(patient.admm_iterations >= 25, "{}", patient.admm_iterations);
    assert_eq!(quick.admm_status, AdmmStatus::Stalled);
    assert!(quick.admm_iterations <= 12, "{}", quick.admm_iterations);
    assert!(quick.torque_residual > 1e4 * problem.settings().admm.torque_tolerance);
    // The last three iterations changed the residuals by less than 0.1 % each.
    let last = &quick.admm_trace[quick.admm_trace.len() - 3..];
    assert!(
        last.iter()
            .all(|r| r.residual_change.is_some_and(|c| c < 1e-3)),
        "{last:?}"
    );
    assert!(!patient.feasible && !quick.feasible);
    // The wrench barely moved in the iterations saved: D within 5 % of the patient run's.
    let rel = (quick.distance - patient.distance).abs() / patient.distance;
    assert!(rel < 0.05, "D {} vs {}", quick.distance, patient.distance);
}
