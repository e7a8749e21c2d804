//! Sequences that cannot work come back infeasible with reward 0, as a status, not a panic.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

#[test]
fn lifting_with_no_finger_is_infeasible() {
    let task = common::primitive("L");
    let seq = ContactSequence::parse("0,0 0,0 0,0 0,0 0,0 0,0", 2).unwrap();
    let plan = score_sequence(&task, &seq).unwrap();
    // Once the cube leaves the ground nothing can hold it up: the force balance (3a) has no
    // solution, which clarabel proves.
    assert_eq!(plan.evaluation.admm_status, AdmmStatus::Infeasible);
    assert_eq!(plan.evaluation.reward, 0.0);
    assert!(!plan.evaluation.feasible);
}

#[test]
fn rotating_with_one_finger_on_top_is_infeasible() {
    // Turning the cube 90° in place against sliding ground friction needs a torque about z of
    // about μₑ·m·g·0.07 m = 0.28 N·m with no net horizontal force; a single finger on the top
    // face can only make torque with a horizontal force, which then cannot balance.
    let task = common::primitive("R");
    for text in ["5,0 5,0 5,0 5,0 5,0 5,0", "0,5 0,5 0,5 0,5 0,5 0,5"] {
        let seq = ContactSequence::parse(text, 2).unwrap();
        let plan = score_sequence(&task, &seq).unwrap();
        let e = &plan.evaluation;
        assert_ne!(e.admm_status, AdmmStatus::Converged, "{text}");
        assert!(e.torque_residual > 1e-3, "{text}: {}", e.torque_residual);
        assert_eq!(e.reward, 0.0, "{text}");
        assert!(!e.feasible);
    }
}

#[test]
fn a_sequence_that_does_not_fit_the_task_is_an_error() {
    let task = common::primitive("S");
    let wrong_length = ContactSequence::parse("3,0 3,0", 2).unwrap();
    assert!(score_sequence(&task, &wrong_length).is_err());
    let shared = ContactSequence::parse("3,3 3,0 3,0 3,0 3,0 3,0", 2).unwrap();
    assert!(score_sequence(&task, &shared).is_err());
    let unknown = ContactSequence::parse("7,0 3,0 3,0 3,0 3,0 3,0", 2).unwrap();
    assert!(score_sequence(&task, &unknown).is_err());
}
