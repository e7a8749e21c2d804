//! What a search leaves: its status, plan, evaluated sequences, times, statistics and the
//! expanded nodes learning reads.

use super::Search;
use crate::plan::admm::AdmmStatus;
use crate::plan::diagnosis::{Ended, why_no_plan};
use crate::plan::modes::Mode;
use crate::plan::plan_file::ContactPlan;
use crate::plan::sequence::ContactSequence;
use serde::{Deserialize, Serialize};

/// An expanded node of the tree, as learning reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    /// The modes chosen on the way to the node (the state).
    pub chosen: Vec<Mode>,
    /// Its legal actions (indices into the rules' modes), in the order of `child_visits`.
    pub legal: Vec<usize>,
    /// Visits of each child.
    pub child_visits: Vec<f64>,
    /// Visits of the node.
    pub visits: f64,
    /// Sum of the values backed up through the node.
    pub value_sum: f64,
    /// Whether the search settled every complete sequence below it: each one evaluated, or
    /// through a mode that failed a per-mode test (a staged search settles only its stage).
    pub exhausted: bool,
}

/// How a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchStatus {
    /// A feasible sequence (D ≤ D_th) was found.
    Found,
    /// The evaluation budget ran out first.
    BudgetExhausted,
    /// No legal sequence is left to evaluate and none evaluated is feasible: each was
    /// evaluated, or goes through a mode that failed a per-mode test of the ADMM (so none
    /// could be feasible; `stats.pruned` counts those), or none exists.
    NoLegalSequence,
}

/// Where the time went [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchTimes {
    /// Whole search.
    pub total: f64,
    /// Reachability IK (once per task).
    pub ik: f64,
    /// Evaluations (ADMM + integration), wall time of the parallel rounds.
    pub evaluation: f64,
    /// The ADMM's per-mode tests run ahead of the evaluations
    /// ([`MctsSettings::test_modes_ahead`]).
    #[serde(default)]
    pub mode_tests: f64,
    /// Everything else: selection, expansion, policy, rollouts.
    pub search: f64,
}

/// Tree statistics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchStats {
    /// Nodes in the tree.
    pub nodes: usize,
    /// Nodes expanded.
    pub expanded: usize,
    /// Expanded non-terminal nodes with no legal action.
    pub dead_ends: usize,
    /// Rollout or terminal sequences answered from the memo.
    pub memo_hits: usize,
    /// Legal actions left out, and leaves closed, because a mode on them had failed a
    /// per-mode test of the ADMM (no sequence through it can be feasible).
    #[serde(default)]
    pub pruned: usize,
    /// Leaves valued 0 without an evaluation because every completion below them began as an
    /// infeasible evaluated sequence did up to where it left the motion.
    #[serde(default)]
    pub diverged: usize,
    /// Rollouts whose walk reached the node limit ([`MctsSettings::rollout_node_limit`])
    /// before it found a complete legal sequence, and went on remembering dead states.
    #[serde(default)]
    pub cut_short: usize,
    /// Mean number of legal actions of the expanded nodes.
    pub legal_actions_mean: f64,
    /// Largest number of legal actions of a node.
    pub legal_actions_max: usize,
    /// Mean number of legal actions of the expanded nodes at each depth n.
    pub legal_actions_by_depth: Vec<f64>,
}

/// The outcome of a search.
#[derive(Debug, Clone, Serialize)]
pub struct SearchOutcome {
    /// How it ended.
    pub status: SearchStatus,
    /// The first feasible plan, or else the evaluated plan with the smallest D.
    pub plan: Option<ContactPlan>,
    /// Evaluations used.
    pub evaluations: usize,
    /// Time split.
    pub times: SearchTimes,
    /// Tree statistics.
    pub stats: SearchStats,
    /// Every evaluated sequence with its reward, in evaluation order.
    pub evaluated: Vec<EvaluatedSequence>,
    /// Complete legal sequences the search neither evaluated nor ruled out by a failed per-mode
    /// test: at most this many more evaluations settle it (find a feasible one or prove none
    /// is). None for a staged search.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sequences_left: Option<f64>,
    /// Why no plan was found, in words (none when one was): the planning step no legal
    /// sequence gets past and why, or how the evaluated sequences failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// A sequence the search evaluated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvaluatedSequence {
    /// The contact sequence.
    pub sequence: ContactSequence,
    /// Its reward (0 when infeasible).
    pub reward: f64,
    /// Whether it is feasible.
    pub feasible: bool,
    /// How its ADMM ended.
    pub admm_status: AdmmStatus,
    /// ADMM iterations run (of the run kept: the first, or the restart that made it feasible).
    pub admm_iterations: usize,
    /// ADMM restarts run after the first run.
    pub restart_runs: usize,
    /// Iterations of those restarts, summed.
    pub restart_iterations: usize,
    /// The first step whose integrated pose is more than D_th off the desired one (left out
    /// when none is).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged_at_step: Option<usize>,
    /// Wall time of its evaluation (ADMM, integration, scoring) [s].
    pub time_s: f64,
}

impl EvaluatedSequence {
    /// The record of `sequence` evaluated into `plan`.
    pub fn of(sequence: &ContactSequence, plan: &ContactPlan) -> Self {
        let e = &plan.evaluation;
        Self {
            sequence: sequence.clone(),
            reward: e.reward,
            feasible: e.feasible,
            admm_status: e.admm_status,
            admm_iterations: e.admm_iterations,
            restart_runs: e.restart_runs,
            restart_iterations: e.restart_iterations,
            diverged_at_step: e.diverged_at_step,
            time_s: e.wall_time_s,
        }
    }
}

/// The outcome of searches of one task (one, or the stages of a staged search) with the given
/// status and plan: their evaluations in order, times and tree statistics together.
pub fn merged_outcome(
    searches: &[&Search],
    status: SearchStatus,
    plan: Option<ContactPlan>,
) -> SearchOutcome {
    let mut stats = SearchStats::default();
    let mut times = SearchTimes::default();
    let mut evaluated = Vec::new();
    let depth = searches
        .iter()
        .map(|s| s.legal_sums.len())
        .max()
        .unwrap_or(0);
    let mut sums = vec![(0.0, 0); depth];
    for s in searches {
        stats.nodes += s.nodes.len();
        stats.expanded += s.stats.expanded;
        stats.dead_ends += s.stats.dead_ends;
        stats.memo_hits += s.stats.memo_hits;
        stats.pruned += s.stats.pruned;
        stats.diverged += s.stats.diverged;
        stats.cut_short += s.stats.cut_short;
        stats.legal_actions_max = stats.legal_actions_max.max(s.stats.legal_actions_max);
        for (sum, &(a, b)) in sums.iter_mut().zip(&s.legal_sums) {
            sum.0 += a;
            sum.1 += b;
        }
        times.ik += s.ik_time;
        times.total += s.run_time + s.ik_time;
        times.evaluation += s.eval_time;
        times.mode_tests += s.test_time;
        evaluated.extend(s.evaluated.iter().cloned());
    }
    times.search = times.total - times.ik - times.evaluation - times.mode_tests;
    stats.legal_actions_by_depth = sums
        .iter()
        .map(|&(s, n)| if n > 0 { s / n as f64 } else { 0.0 })
        .collect();
    let (sum, count) = sums.iter().fold((0.0, 0), |(s, c), &(a, b)| (s + a, c + b));
    stats.legal_actions_mean = if count > 0 { sum / count as f64 } else { 0.0 };
    let why = match (status, searches.first()) {
        (SearchStatus::Found, _) | (_, None) => None,
        (_, Some(first)) => {
            let failed = |n: usize, mode: &Mode| {
                (searches.iter()).find_map(|s| s.memory.modes.failed_test(n, mode))
            };
            let ended = Ended {
                status,
                failed: &failed,
                evaluated: &evaluated,
                nearest: plan.as_ref(),
            };
            Some(why_no_plan(first.problem, &first.rules, &ended))
        }
    };
    SearchOutcome {
        status,
        evaluations: evaluated.len(),
        plan,
        times,
        stats,
        evaluated,
        sequences_left: match searches {
            [one] if one.stage.is_none() && one.prefix.is_empty() => Some(one.sequences_left()),
            _ => None,
        },
        why,
    }
}
