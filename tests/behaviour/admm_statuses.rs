//! The two ADMM endings the searches rarely meet: `IterationLimit` (the iteration budget spent
//! before the torque balances) and `NumericalFailure` (clarabel cannot meet its tolerance in a
//! z-update; an x-update's unfinished iterate inside the regions is taken).
//! Both are statuses of an infeasible evaluation with reward 0 and finite numbers, never a
//! panic, and the command line prints them as such.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Scenario;

/// P's plan: both fingers on the top face, one letting go while the cube pivots.
const P_PLAN: &str = "3,4 3,0 3,4 3,4 3,4 3,4";

#[test]
fn the_iteration_budget_spent_before_the_torque_balances_is_iteration_limit() {
    let mut task = common::primitive("P");
    let seq = ContactSequence::parse(P_PLAN, 2).unwrap();
    let full = score_sequence(&task, &seq).unwrap().evaluation;
    assert!(full.feasible);
    let needed = full.admm_iterations;
    assert!(needed > 2, "the plan needs {needed} iterations");
    let tolerance = task.settings().admm.torque_tolerance;

    task.settings_mut().admm.max_iterations = 2;
    let cut = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(cut.admm_status, AdmmStatus::IterationLimit);
    assert_eq!(cut.admm_iterations, 2);
    assert_eq!(cut.admm_trace.len(), 2);
    assert!(cut.torque_residual > tolerance, "{}", cut.torque_residual);
    assert!(!cut.feasible);
    assert_eq!(cut.reward, 0.0);
    assert!(cut.distance.is_finite() && cut.error_deg.is_finite());
}

/// A mixed composite (MIXx4-1004001: lift, pivot, …) and a sequence of its search where the
/// z-update of the eleventh iteration presses a finger against its force bound and clarabel
/// stops with insufficient progress.
const STUCK: &str = "[motion]\n[motion.random]\nprimitives = [\"S\", \"SC\", \"R\", \"L\", \"P\"]\ncount = 4\nseed = 1004001\n";
const STUCK_PLAN: &str = "1,4 1,0 1,5 1,5 1,5 1,5 1,5 1,0 1,4 1,4 1,4 1,4 1,4 0,4 3,4 3,4 3,4 3,4 3,4 3,4 3,4 3,4 3,4 3,4";

#[test]
fn a_z_update_clarabel_cannot_finish_is_numerical_failure() {
    let path = common::scenario_file("stuck", STUCK);
    let task = Scenario::load(&path).unwrap().problem;
    let seq = ContactSequence::parse(STUCK_PLAN, 2).unwrap();
    let e = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(e.admm_status, AdmmStatus::NumericalFailure);
    assert!(!e.feasible);
    assert_eq!(e.reward, 0.0);
    assert!(e.distance.is_finite());
}

#[test]
fn an_unfinished_x_update_inside_the_regions_is_taken() {
    // At a gap tolerance of 1e-15 clarabel cannot finish S's x-update (insufficient progress);
    // its iterate stays in the region, so the run goes on and ends as at clarabel's default
    // 1e-8, with the same motion to a hundredth of a millimetre.
    let mut task = common::primitive("S");
    let seq = ContactSequence::parse("3,0 3,0 3,0 3,0 3,0 3,0", 2).unwrap();
    let default = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(default.admm_status, AdmmStatus::Converged);
    task.settings_mut().admm.solver_tolerance = 1e-15;
    let tight = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(tight.admm_status, AdmmStatus::Converged);
    assert!(tight.feasible);
    assert!(
        (tight.error_cm - default.error_cm).abs() < 1e-3,
        "{} vs {} cm",
        tight.error_cm,
        default.error_cm
    );
}

#[test]
fn the_cli_reports_a_numerical_failure_with_finite_numbers() {
    let path = common::scenario_file("stuck_cli", STUCK);
    let args = ["evaluate", path.to_str().unwrap(), "--sequence", STUCK_PLAN];
    let out = common::dexplan(&[&args[..], &["--json"]].concat());
    assert!(out.status.success(), "a score, not an error");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["evaluation"]["admm_status"], "numerical_failure");
    assert_eq!(json["evaluation"]["feasible"], false);
    // serde_json writes NaN and infinity as null: the only nulls are the locations of a
    // finger that touches nothing and the first iteration's residual change (none before it).
    let mut nulls = Vec::new();
    find_nulls(&json, String::new(), &mut nulls);
    assert!(!nulls.is_empty());
    for path in &nulls {
        assert!(
            path.contains("].location_") || path == ".evaluation.admm_trace[0].residual_change",
            "{path}"
        );
    }
    let summary = String::from_utf8_lossy(&common::dexplan(&args).stdout).into_owned();
    assert!(summary.contains("ADMM NumericalFailure"), "{summary}");
}

fn find_nulls(v: &serde_json::Value, at: String, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => out.push(at),
        serde_json::Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                find_nulls(x, format!("{at}[{i}]"), out);
            }
        }
        serde_json::Value::Object(map) => {
            for (k, x) in map {
                find_nulls(x, format!("{at}.{k}"), out);
            }
        }
        _ => {}
    }
}
