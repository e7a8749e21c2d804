//! Paper Table III reproduced: every primitive of a suite planned with several seeds by the
//! untrained search, next to the paper's numbers.

use super::paper::PaperTables;
use crate::plan::mcts::{MctsSettings, SearchStatus, plan};
use crate::plan::policy::PolicyValue;
use crate::task::Task;
use serde::Serialize;
use std::fmt::Write;

/// Which optimiser constraints a run used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraints {
    /// The paper's problem: exact friction cones, no floor on ground normal forces.
    Paper,
    /// The scenario's own settings (dexplan's defaults: friction margin 0.3, 1 N ground
    /// floor, chosen for executable plans; see `reports/executability.md`).
    Scenario,
}

impl Constraints {
    /// Both, in report order.
    pub const ALL: [Constraints; 2] = [Constraints::Paper, Constraints::Scenario];

    /// The task with these constraints.
    pub fn apply(self, task: &Task) -> Task {
        let mut t = task.clone();
        if self == Constraints::Paper {
            t.planner.admm.friction_margin = 0.0;
            t.planner.admm.min_ground_normal = 0.0;
        }
        t
    }

    /// A heading for the report.
    pub fn label(self) -> &'static str {
        match self {
            Constraints::Paper => {
                "The paper's problem (exact friction cones, no floor on ground normal forces)"
            }
            Constraints::Scenario => {
                "dexplan's defaults (cones narrowed by 30 %, ground normal forces ≥ 1 N)"
            }
        }
    }
}

/// One planning run.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub error_cm: f64,
    /// Angle error of the plan found [deg].
    pub error_deg: f64,
}

/// Plans `task` under `constraints` with seeds 0..seeds.
pub fn run_seeds(
    task: &Task,
    constraints: Constraints,
    policy: &dyn PolicyValue,
    seeds: u64,
) -> Vec<Run> {
    let task = &constraints.apply(task);
    let base = &task.planner.mcts;
    (0..seeds)
        .map(|seed| {
            let settings = MctsSettings {
                seed,
                ..base.clone()
            };
            let o = plan(task, policy, &settings);
            let (error_cm, error_deg) = o.plan.as_ref().map_or((f64::NAN, f64::NAN), |p| {
                (p.evaluation.error_cm, p.evaluation.error_deg)
            });
            Run {
                constraints,
                task: task.name.clone(),
                seed,
                status: o.status,
                evaluations: o.evaluations,
                time_s: o.times.total,
                error_cm,
                error_deg,
            }
        })
        .collect()
}

/// Aggregates of one task's runs (errors over successful runs only, as in the paper).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Successful runs.
    pub success: usize,
    /// Runs.
    pub runs: usize,
    /// Average and worst evaluations.
    pub evals: (f64, usize),
    /// Average and worst time [s].
    pub time: (f64, f64),
    /// Average error [cm, deg].
    pub error_avg: (f64, f64),
    /// Worst error [cm, deg].
    pub error_worst: (f64, f64),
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
            evals: (
                runs.iter().map(|r| r.evaluations as f64).sum::<f64>() / n,
                runs.iter().map(|r| r.evaluations).max().unwrap_or(0),
            ),
            time: (
                runs.iter().map(|r| r.time_s).sum::<f64>() / n,
                runs.iter().map(|r| r.time_s).fold(0.0, f64::max),
            ),
            error_avg: (
                ok.iter().map(|r| r.error_cm).sum::<f64>() / m,
                ok.iter().map(|r| r.error_deg).sum::<f64>() / m,
            ),
            error_worst: (
                ok.iter().map(|r| r.error_cm).fold(0.0, f64::max),
                ok.iter().map(|r| r.error_deg).fold(0.0, f64::max),
            ),
        }
    }
}

/// The Markdown report: one table per constraint setting, rows by task in first-seen order.
pub fn markdown(runs: &[Run], seeds: u64, command: &str) -> String {
    let paper = PaperTables::load();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table III reproduced: untrained PVMCTS on the primitive motions\n"
    );
    let _ = writeln!(
        s,
        "Each Table II primitive (T = 48) planned with seeds 0..{} by the untrained search \
         (uniform prior, value 0, budget 50, c = 0.5), one evaluation thread. Errors are the \
         plan's integrated final pose error (SPEC §3), averaged over successful runs as in the \
         paper. Paper figures are from its Table III (Python, the authors' machine). Times \
         include the reachability IK.\n",
        seeds - 1
    );
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    for constraints in Constraints::ALL {
        let mine: Vec<&Run> = runs
            .iter()
            .filter(|r| r.constraints == constraints)
            .collect();
        if mine.is_empty() {
            continue;
        }
        let mut tasks: Vec<&str> = Vec::new();
        for r in &mine {
            if !tasks.contains(&r.task.as_str()) {
                tasks.push(&r.task);
            }
        }
        let _ = writeln!(s, "## {}\n", constraints.label());
        let _ = writeln!(
            s,
            "| task | success | evals avg / worst | paper | time avg / worst [s] | paper [s] | speed-up (avg) | error avg [cm, °] | paper | error worst [cm, °] | paper |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for t in tasks {
            let these: Vec<Run> = mine
                .iter()
                .filter(|r| r.task == t)
                .map(|r| (*r).clone())
                .collect();
            let m = Summary::of(&these);
            let p = paper.table3.get(t);
            let na = || "–".to_string();
            let _ = writeln!(
                s,
                "| {t} | {}/{} | {:.1} / {} | {} | {:.3} / {:.3} | {} | {} | {:.2}, {:.2} | {} | {:.2}, {:.2} | {} |",
                m.success,
                m.runs,
                m.evals.0,
                m.evals.1,
                p.map_or_else(na, |p| format!("{} / {}", p.evals_avg, p.evals_worst)),
                m.time.0,
                m.time.1,
                p.map_or_else(na, |p| format!("{:.2} / {:.2}", p.time_avg, p.time_worst)),
                p.map_or_else(na, |p| format!("{:.0}×", p.time_avg / m.time.0.max(1e-9))),
                m.error_avg.0,
                m.error_avg.1,
                p.map_or_else(na, |p| format!(
                    "{:.2}, {:.2}",
                    p.error_avg[0], p.error_avg[1]
                )),
                m.error_worst.0,
                m.error_worst.1,
                p.map_or_else(na, |p| format!(
                    "{:.2}, {:.2}",
                    p.error_worst[0], p.error_worst[1]
                )),
            );
        }
        let _ = writeln!(s);
    }
    s
}
