//! Experiments: the planning runs behind the reports (paper Table III on the primitives,
//! Table I on random composites, the cross-backend runs), their records and aggregates;
//! `report` renders them.

pub mod cross;
pub mod table1;
pub mod table3;

use crate::plan::Problem;
use crate::plan::mcts::{SearchOutcome, SearchStatus};
use serde::{Deserialize, Serialize};

/// Which optimiser constraints a run used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraints {
    /// The paper's problem: exact friction cones, no floor on ground normal forces, pinches anywhere.
    Paper,
    /// The scenario's own settings (dexplan's defaults: friction margin 0.3, 1 N ground
    /// floor, chosen for executable plans; see `reports/executability.md`).
    Scenario,
}

impl Constraints {
    /// Both, in report order.
    pub const ALL: [Constraints; 2] = [Constraints::Paper, Constraints::Scenario];

    /// The problem with these constraints.
    pub fn apply(self, problem: &Problem) -> Problem {
        let mut p = problem.clone();
        if self == Constraints::Paper {
            let admm = &mut p.settings_mut().admm;
            admm.friction_margin = 0.0;
            admm.ground_friction_margin = 0.0;
            admm.min_ground_normal = 0.0;
            admm.pinch_height = 0.0;
        }
        p
    }

    /// A heading for the report.
    pub fn label(self) -> &'static str {
        match self {
            Constraints::Paper => {
                "The paper's problem (exact friction cones, no floor on ground normal forces, pinches anywhere)"
            }
            Constraints::Scenario => {
                "dexplan's defaults (cones narrowed by 30 %, ground normal forces ≥ 1 N)"
            }
        }
    }
}

/// One planning run (read back from a report's runs file, where a plan's missing errors are
/// `null`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// Constraints the optimiser used.
    pub constraints: Constraints,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// How the search ended.
    pub status: SearchStatus,
    /// Evaluations used.
    pub evaluations: usize,
    /// Wall time of the search [s].
    pub time_s: f64,
    /// Position error of the plan found [cm].
    #[serde(deserialize_with = "nan_when_null")]
    pub error_cm: f64,
    /// Angle error of the plan found [deg].
    #[serde(deserialize_with = "nan_when_null")]
    pub error_deg: f64,
}

/// A number written as JSON, where NaN is written `null`.
fn nan_when_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Run {
    /// The record of a search's outcome.
    pub fn of(
        constraints: Constraints,
        task: &str,
        seed: u64,
        outcome: &SearchOutcome,
        time_s: f64,
    ) -> Self {
        let (error_cm, error_deg) = outcome.plan.as_ref().map_or((f64::NAN, f64::NAN), |p| {
            (p.evaluation.error_cm, p.evaluation.error_deg)
        });
        Self {
            constraints,
            task: task.to_string(),
            seed,
            status: outcome.status,
            evaluations: outcome.evaluations,
            time_s,
            error_cm,
            error_deg,
        }
    }
}

/// Aggregates of one task's runs (errors over successful runs only, as in the paper).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Successful runs.
    pub success: usize,
    /// Runs.
    pub runs: usize,
    /// Average evaluations.
    pub evals_avg: f64,
    /// Most evaluations.
    pub evals_worst: usize,
    /// Average time [s].
    pub time_avg: f64,
    /// Longest time [s].
    pub time_worst: f64,
    /// Average error over successful runs.
    pub error_avg: ErrorPair,
    /// Worst error over successful runs.
    pub error_worst: ErrorPair,
}

/// A pose error as reported.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorPair {
    /// Position error [cm].
    pub cm: f64,
    /// Angle error [deg].
    pub deg: f64,
}

impl Summary {
    /// Summarises runs of one task.
    pub fn of(runs: &[Run]) -> Self {
        let ok: Vec<&Run> = runs
            .iter()
            .filter(|r| r.status == SearchStatus::Found)
            .collect();
        let n = runs.len().max(1) as f64;
        let m = ok.len().max(1) as f64;
        Self {
            success: ok.len(),
            runs: runs.len(),
            evals_avg: runs.iter().map(|r| r.evaluations as f64).sum::<f64>() / n,
            evals_worst: runs.iter().map(|r| r.evaluations).max().unwrap_or(0),
            time_avg: runs.iter().map(|r| r.time_s).sum::<f64>() / n,
            time_worst: runs.iter().map(|r| r.time_s).fold(0.0, f64::max),
            error_avg: ErrorPair {
                cm: ok.iter().map(|r| r.error_cm).sum::<f64>() / m,
                deg: ok.iter().map(|r| r.error_deg).sum::<f64>() / m,
            },
            error_worst: ErrorPair {
                cm: ok.iter().map(|r| r.error_cm).fold(0.0, f64::max),
                deg: ok.iter().map(|r| r.error_deg).fold(0.0, f64::max),
            },
        }
    }
}
