//! A stalled ADMM still leaves a solution (forces in their cones, locations in their regions)
//! whose integrated motion judges it, as after an iteration limit: a more patient ADMM on the
//! same sequence, a second method, agrees that the sequence works; and a stalled solution far
//! off balance that ends near the goal by chance is refused, because its path is not. The
//! stall test itself must not give up early: the default waits long enough for sequences that
//! settle slowly. With `require_balance` a stalled solution is refused however near it ends.

use crate::common;

use dexplan::learn::tasks::{BASE_SCENARIO, SC_ONLY, composite_task};
use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::plan_file::PlanEvaluation;
use dexplan::plan::score::reward;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

/// Slide with curvature, two segments (T = 96), motion seed 1 002 014: the sequence below was
/// the best one of an exhaustive search when stalls counted as failures.
const SEQUENCE: &str = "3,2 0,2 1,2 1,2 1,2 1,2 1,2 1,0 1,2 1,2 1,2 1,2";

/// The ADMM ended with the torque balanced to `tolerance` and the sequence is feasible.
fn assert_balanced(e: &PlanEvaluation, tolerance: f64) {
    assert!(
        matches!(e.admm_status, AdmmStatus::Converged | AdmmStatus::Feasible),
        "{:?}",
        e.admm_status
    );
    assert!(e.torque_residual <= tolerance, "{}", e.torque_residual);
    assert!(e.feasible);
}

/// Stall iterations of an impatient ADMM (dexplan's default before it was measured too few).
const IMPATIENT: usize = 3;

#[test]
fn a_stalled_solution_is_judged_by_its_pose_error() {
    let mut task = composite_task(&common::repo(BASE_SCENARIO), SC_ONLY, 2, 1_002_014).unwrap();
    let seq = ContactSequence::parse(SEQUENCE, 2).unwrap();
    let threshold = task.settings().score.threshold;

    // An impatient ADMM: at the largest ρ the torque residual shrinks by less than the required
    // factor three times in a row (about 1e-4 N·m), and it stops.
    task.settings_mut().admm.stall_iterations = IMPATIENT;
    let quick = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(quick.admm_status, AdmmStatus::Stalled);
    assert!(quick.torque_residual > task.settings().admm.torque_tolerance);
    assert!(quick.distance < threshold / 10.0, "D = {}", quick.distance);
    assert!(quick.path_distance >= quick.distance);
    assert!(quick.path_distance < threshold / 10.0);
    assert!(quick.feasible);
    assert_eq!(quick.reward, reward(quick.distance, threshold));

    // Patient: the locations settle and the torque is balanced to the tolerance.
    task.settings_mut().admm.stall_iterations = task.settings().admm.max_iterations;
    let patient = score_sequence(&task, &seq).unwrap().evaluation;
    assert_balanced(&patient, task.settings().admm.torque_tolerance);
    // The two solutions end within 1 mm (D) of each other.
    assert!((patient.distance - quick.distance).abs() < 1e-3);
}

#[test]
fn require_balance_refuses_a_stalled_solution_that_ends_near_the_goal() {
    let mut task = composite_task(&common::repo(BASE_SCENARIO), SC_ONLY, 2, 1_002_014).unwrap();
    let seq = ContactSequence::parse(SEQUENCE, 2).unwrap();
    task.settings_mut().admm.stall_iterations = IMPATIENT;
    let judged_by_d = score_sequence(&task, &seq).unwrap().evaluation;
    task.settings_mut().score.require_balance = true;
    let strict = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(strict.admm_status, AdmmStatus::Stalled);
    // The same solution, within a tenth of the threshold, feasible only when judged by D.
    assert_eq!(strict.distance, judged_by_d.distance);
    assert!(strict.distance < task.settings().score.threshold / 10.0);
    assert!(judged_by_d.feasible);
    assert!(!strict.feasible);
    assert_eq!(strict.reward, 0.0);
}

#[test]
fn a_solution_that_ends_near_the_goal_by_chance_is_refused() {
    // Three segments (T = 144), motion seed 1 003 011: this sequence stalls with a torque
    // residual of about 0.4 N·m, spins the cube, and ends 16° from the goal (D < D_th).
    // The torque test rejects it after two iterations (its turning modes cannot give the
    // torque); here it is off, to test what decides without it.
    let mut task = composite_task(&common::repo(BASE_SCENARIO), SC_ONLY, 3, 1_003_011).unwrap();
    let text = "3,5 0,5 1,5 1,5 1,5 1,5 1,5 0,5 4,5 4,5 4,5 4,5 4,5 4,0 4,5 4,5 4,5 4,5";
    let seq = ContactSequence::parse(text, 2).unwrap();
    let tested = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(tested.admm_status, AdmmStatus::Infeasible);
    assert!(tested.admm_iterations <= 2 && !tested.feasible);
    task.settings_mut().admm.stall_iterations = IMPATIENT;
    task.settings_mut().admm.torque_test = false;
    let threshold = task.settings().score.threshold;
    let e = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(e.admm_status, AdmmStatus::Stalled);
    assert!(e.torque_residual > 0.1, "{}", e.torque_residual);
    assert!(e.distance < threshold, "D = {}", e.distance);
    assert!(e.path_distance > 5.0 * threshold, "{}", e.path_distance);
    assert!(!e.feasible);
    assert_eq!(e.reward, 0.0);

    // Second method: the patient ADMM on the same sequence does not end near the goal at all.
    task.settings_mut().admm.stall_iterations = task.settings().admm.max_iterations;
    let patient = score_sequence(&task, &seq).unwrap().evaluation;
    assert!(
        patient.distance > 5.0 * threshold,
        "D = {}",
        patient.distance
    );
    assert!(!patient.feasible);
}

#[test]
fn the_default_stall_test_waits_for_a_slowly_settling_sequence() {
    // Four segments (T = 192), motion seed 1 004 009: the second sequence the learned search
    // tried. Given up after 6 iterations it is off balance by about 8e-3 N·m and the cube
    // spins; with the default patience it balances within tolerance and tracks the motion.
    let mut task = composite_task(&common::repo(BASE_SCENARIO), SC_ONLY, 4, 1_004_009).unwrap();
    let text = "1,2 1,2 1,2 1,2 1,2 1,2 1,2 0,2 1,2 1,2 1,2 1,2 \
                1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,0 1,3 1,3 1,3 1,3";
    let seq = ContactSequence::parse(text, 2).unwrap();
    let threshold = task.settings().score.threshold;
    let tolerance = task.settings().admm.torque_tolerance;
    let default = score_sequence(&task, &seq).unwrap().evaluation;
    assert_balanced(&default, tolerance);
    assert!(
        default.path_distance < threshold / 5.0,
        "{}",
        default.path_distance
    );

    task.settings_mut().admm.stall_iterations = IMPATIENT;
    let impatient = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(impatient.admm_status, AdmmStatus::Stalled);
    assert!(impatient.torque_residual > 1e3 * tolerance);
    assert!(!impatient.feasible);
    assert!(impatient.path_distance > 5.0 * threshold);
}

#[test]
fn the_default_stall_test_waits_for_a_sequence_that_balances_after_17_iterations() {
    // Two segments (T = 96), motion seed 1 002 016: the learned search's first sequence. Given
    // up after 14 iterations (10 at the largest ρ) it is off balance by about 2e-4 N·m and
    // ends 2° off the goal, within D ≤ 0.03; waited for, it balances and ends within 0.5°.
    let mut task = composite_task(&common::repo(BASE_SCENARIO), SC_ONLY, 2, 1_002_016).unwrap();
    let seq = ContactSequence::parse("0,2 0,2 1,2 1,2 1,2 1,2 1,2 0,2 1,2 1,2 1,2 1,2", 2).unwrap();
    let tolerance = task.settings().admm.torque_tolerance;
    let default = score_sequence(&task, &seq).unwrap().evaluation;
    assert_balanced(&default, tolerance);
    assert!(default.error_deg < 0.5, "{}°", default.error_deg);

    task.settings_mut().admm.stall_iterations = 10;
    let hasty = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(hasty.admm_status, AdmmStatus::Stalled);
    assert!(hasty.torque_residual > 100.0 * tolerance);
    assert!(hasty.error_deg > 1.5, "{}°", hasty.error_deg);
}
