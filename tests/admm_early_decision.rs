//! Failing sequences decided early: a mode whose forces cannot meet the z-update's constraints
//! rejects every sequence through it before any iteration, with the verdict the full first
//! z-update gives (checked on a fresh problem, which knows no mode); a feasible sequence is
//! scored bit for bit the same whatever the problem learnt before; the optional pace test gives
//! up a stalled rotation in a few iterations with the same verdict.

mod common;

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
fn the_pace_test_gives_up_a_stalled_rotation_early_with_the_same_verdict() {
    // Rotating with a finger on the top and margins on: the torque residual stays near
    // 0.12 N·m (1e5 times the tolerance) from the third iteration on.
    let text = "1,4 1,0 1,5 1,5 1,5 1,5";
    let mut problem = common::primitive("R");
    let patient = score_sequence(&problem, &seq(text)).unwrap().evaluation;
    problem.settings_mut().admm.pace_window = 3;
    let quick = score_sequence(&problem, &seq(text)).unwrap().evaluation;
    assert_eq!(patient.admm_status, AdmmStatus::Stalled);
    assert!(patient.admm_iterations >= 25, "{}", patient.admm_iterations);
    assert_eq!(quick.admm_status, AdmmStatus::Stalled);
    assert!(quick.admm_iterations <= 8, "{}", quick.admm_iterations);
    assert!(quick.torque_residual > 1e4 * problem.settings().admm.torque_tolerance);
    assert!(!patient.feasible && !quick.feasible);
}
