//! The two ADMM endings the searches rarely meet: `IterationLimit` (the iteration budget spent
//! before the torque balances) and `NumericalFailure` (clarabel cannot meet its tolerance).
//! Both are statuses of an infeasible evaluation with reward 0 and finite numbers, never a
//! panic, and the command line prints them as such.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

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

#[test]
fn a_conic_tolerance_below_double_precision_is_numerical_failure() {
    // Clarabel stops with insufficient progress when its duality gap has to fall below 1e-15:
    // the sub-problem is not infeasible, the arithmetic is not precise enough.
    let mut task = common::primitive("S");
    let seq = ContactSequence::parse("3,0 3,0 3,0 3,0 3,0 3,0", 2).unwrap();
    assert_eq!(
        score_sequence(&task, &seq).unwrap().evaluation.admm_status,
        AdmmStatus::Converged
    );
    task.settings_mut().admm.solver_tolerance = 1e-15;
    let e = score_sequence(&task, &seq).unwrap().evaluation;
    assert_eq!(e.admm_status, AdmmStatus::NumericalFailure);
    assert!(!e.feasible);
    assert_eq!(e.reward, 0.0);
    assert!(e.distance.is_finite());
}

#[test]
fn the_cli_reports_a_numerical_failure_with_finite_numbers() {
    let shipped = std::fs::read_to_string(common::repo("scenarios/primitives/S.toml")).unwrap();
    let text = format!("{shipped}\n[planner.admm]\nsolver_tolerance = 1e-15\n");
    let path = common::scenario_file("numerical", &text);
    let args = [
        "evaluate",
        path.to_str().unwrap(),
        "--sequence",
        "3,0 3,0 3,0 3,0 3,0 3,0",
    ];
    let out = common::dexplan(&[&args[..], &["--json"]].concat());
    assert!(out.status.success(), "a score, not an error");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["evaluation"]["admm_status"], "numerical_failure");
    assert_eq!(json["evaluation"]["feasible"], false);
    // serde_json writes NaN and infinity as null: the only nulls are the locations of the
    // finger that touches nothing.
    let mut nulls = Vec::new();
    find_nulls(&json, String::new(), &mut nulls);
    assert!(!nulls.is_empty());
    for path in &nulls {
        assert!(path.contains(".fingers[1].location_"), "{path}");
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
