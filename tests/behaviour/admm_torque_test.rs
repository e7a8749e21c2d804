//! The torque test: a run still far from balance tests its modes on a convex relaxation of the
//! bilinear torque, and a mode whose regions cannot turn the object closely enough ends the run
//! as `Infeasible` after two iterations, and every later sequence through it before any. Its
//! verdict is checked against the patient run without the test (to the stall rule): not
//! feasible either, its integrated motion leaving D_th on the way. Feasible sequences of the
//! same problem keep their scores bit for bit.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

fn seq(text: &str) -> ContactSequence {
    ContactSequence::parse(text, 2).unwrap()
}

/// The R problem without the torque test and the fixed-point test: the run goes on to the
/// stall rule.
fn patient_r() -> dexplan::plan::Problem {
    let mut problem = common::primitive("R");
    let admm = &mut problem.settings_mut().admm;
    admm.torque_test = false;
    admm.fixed_point_window = 0;
    problem
}

#[test]
fn a_mode_that_cannot_turn_the_cube_rejects_every_sequence_through_it() {
    // Rotating in place with one finger on −x and one on top: the ground's sliding friction
    // resists more torque than the two can give within their narrowed cones.
    let problem = common::primitive("R");
    let threshold = problem.settings().score.threshold;
    let first = score_sequence(&problem, &seq("1,4 1,0 1,5 1,5 1,5 1,5"))
        .unwrap()
        .evaluation;
    assert_eq!(first.admm_status, AdmmStatus::Infeasible);
    assert!(first.admm_iterations <= 2, "{}", first.admm_iterations);
    assert!(!first.feasible);
    assert_eq!(first.reward, 0.0);
    // Another sequence through the same turning modes: decided before any iteration.
    let other = "3,5 0,5 1,5 1,5 1,5 1,5";
    let known = score_sequence(&problem, &seq(other)).unwrap().evaluation;
    assert_eq!(known.admm_status, AdmmStatus::Infeasible);
    assert_eq!(known.admm_iterations, 0);
    // Second method: both run on to the stall rule without the test.
    let patient = patient_r();
    for text in ["1,4 1,0 1,5 1,5 1,5 1,5", other] {
        let e = score_sequence(&patient, &seq(text)).unwrap().evaluation;
        assert_eq!(e.admm_status, AdmmStatus::Stalled, "{text}");
        assert!(e.admm_iterations >= 25, "{text}: {}", e.admm_iterations);
        assert!(!e.feasible && e.reward == 0.0, "{text}");
        assert!(e.path_distance > threshold, "{text}: {}", e.path_distance);
    }
}

#[test]
fn feasible_sequences_score_the_same_after_the_test_rejected_others() {
    let feasible = seq("1,0 1,2 1,2 1,2 1,2 1,2");
    let fresh = score_sequence(&common::primitive("R"), &feasible).unwrap();
    let problem = common::primitive("R");
    for text in ["1,4 1,0 1,5 1,5 1,5 1,5", "5,4 5,0 5,2 5,2 5,2 5,2"] {
        let e = score_sequence(&problem, &seq(text)).unwrap().evaluation;
        assert_eq!(e.admm_status, AdmmStatus::Infeasible, "{text}");
    }
    let after = score_sequence(&problem, &feasible).unwrap();
    let without = score_sequence(&patient_r(), &feasible).unwrap();
    assert!(fresh.evaluation.feasible);
    for e in [&after.evaluation, &without.evaluation] {
        assert_eq!(e.distance, fresh.evaluation.distance);
        assert_eq!(e.admm_trace, fresh.evaluation.admm_trace);
    }
}
