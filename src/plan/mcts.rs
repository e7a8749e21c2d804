//! PVMCTS (paper III-A, SPEC §4): a tree over contact-mode sequences, PUCT selection guided by
//! a [`PolicyValue`], leaves valued by max(κ·value, reward of a rollout), a memo so no sequence
//! is evaluated twice, and a stop at the first feasible sequence or the evaluation budget.
//!
//! Each round selects up to `threads` leaves (virtual loss keeps them apart), evaluates their
//! sequences in parallel, then backs the values up in selection order, so a run is
//! reproducible for a given seed and thread count, and with one thread it is the plain
//! sequential search.

use crate::plan::Problem;
use crate::plan::admm::{self, AdmmStatus, Memory};
use crate::plan::diagnosis::{Ended, why_no_plan};
use crate::plan::modes::{Mode, ModeRules};
use crate::plan::plan_file::ContactPlan;
use crate::plan::policy::{Guidance, PolicyInput, PolicyValue, intermediate_goal};
use crate::plan::score::{Finish, score_with_memory};
use crate::plan::sequence::ContactSequence;
use crate::pool;
use crate::settings::{Invalid, at_least_one, non_negative, unit_interval};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet, VecDeque};
use std::time::Instant;

/// Search settings, the `[planner.mcts]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MctsSettings {
    /// Exploration constant c of PUCT (default 0.5).
    pub c_puct: f64,
    /// Evaluations before giving up (default 50, paper IV-D).
    pub budget: usize,
    /// Seed of the tie-breaking and rollout sampling (default 0).
    pub seed: u64,
    /// Evaluations run in parallel per round (default 1).
    pub threads: usize,
    /// Steps h between the two poses of the intermediate goal λ_n (default 48: one segment of
    /// the default timing, so a contact chosen in a static phase sees the motion it leads into;
    /// with one mode, 8, the goal of every static mode but the last says "no motion").
    pub goal_horizon: usize,
    /// Visits added along a selected path until its value is backed up (default 1).
    pub virtual_loss: f64,
    /// Segments of the motion per stage of a staged search (default 0: the whole motion at
    /// once, as the paper searches). With k > 0 the search plans the first k segments, then
    /// the next k below the plan it found, and so on, backtracking into the stage before when
    /// one has no feasible plan (`plan::stages`).
    pub stage_segments: usize,
    /// Nodes a rollout's walk may visit while backtracking out of dead ends (default 10000).
    /// A walk that reaches it (`stats.cut_short`) goes on as a walk that remembers the states
    /// it found dead (a planning step and the mode before it: the rules and the per-mode tests
    /// look back one mode only) and never enters one again, so it visits each at most once and
    /// either finds a completion or proves that none exists. Below the limit a walk draws as
    /// it always did, so the limit only decides when the memory starts.
    pub rollout_node_limit: usize,
    /// The first this many rollouts of a search take the likeliest action at every step (ties
    /// broken at random), later ones draw each action from the prior (default 1): the learned
    /// prior's first guess is usually right, but once it fails the search needs completions
    /// that differ early, which only drawn rollouts give (measured in `reports/learning.md`,
    /// *Table I with the searches before*). With the untrained search's uniform prior both
    /// draw uniformly.
    pub greedy_rollouts: usize,
    /// Leave out every mode that failed one of the ADMM's per-mode tests (forces that meet the
    /// constraints exist; the regions can give the torque the motion needs) in one of this
    /// search's evaluations, at that planning step, from then on (default true): no sequence
    /// through it can be feasible, whatever its other modes. Off, such sequences are still
    /// evaluated (the ADMM rejects them at once) and each counts in the budget, as the paper's
    /// search does.
    pub prune_failed_modes: bool,
    /// With `prune_failed_modes`, also run the ADMM's per-mode tests on a mode before the
    /// search first chooses it at a planning step (every child when a node is expanded, each
    /// mode a rollout draws), so that no evaluation is spent on a sequence through a mode that
    /// fails one (default true). A test solves a small conic problem over the mode's steps
    /// (`admm::mode_passes`), once per mode and step in a search, and its time is
    /// [`SearchTimes::mode_tests`]. Off, such modes are found failing only by evaluating a
    /// sequence through them.
    pub test_modes_ahead: bool,
    /// Treat the modes of an infeasible evaluated sequence up to the planning step where its
    /// integrated motion first left the desired one (a diverged prefix) as a likely failure
    /// (default true): those modes, their forces solved together, already failed to follow the
    /// motion there. Rollouts complete a leaf with sequences that change one of them (the
    /// latest first, as rollouts backtrack); a leaf below which every completion begins with a
    /// diverged prefix is valued 0 without an evaluation instead of by the guide (its terminal
    /// nodes are still evaluated if the search selects them, so nothing is proved infeasible
    /// this way). Off, a rollout may repeat them and vary only modes after the failure.
    pub avoid_diverged_prefixes: bool,
    /// The share κ of the guide's value a new leaf keeps when the sequence its rollout
    /// completes is infeasible: the leaf is valued max(reward, κ·value) (default 0; κ = 1 is
    /// SPEC §4's max(value, reward)). With κ > 0 a subtree the guide rates highly keeps the
    /// search below it while every rollout there fails (a planning search stops at its first
    /// success, so no reward above 0 is ever backed up), and the learned value is overconfident
    /// past the training tasks (`reports/calibration.md`); at κ = 0 a failed rollout's outcome
    /// replaces the guess, and the learned guide steers by its prior (and its classifier's
    /// gate). The untrained guide's value is 0, so its search is the same for every κ.
    /// Measured in `reports/learning.md`, *What a failed rollout leaves in the tree*.
    pub value_kept_on_failure: f64,
    /// Rollouts spread away from the modes blamed for earlier failures (default false; on in
    /// the learning tasks' `scenarios/learning/sc_composite.toml`, which `table1` plans): each
    /// legal mode's prior in a rollout is divided by 1 + the number of infeasible evaluated
    /// sequences that chose that mode at that planning step and whose motion left the desired
    /// one within that step's look-ahead, i.e. at a step the mode's intermediate goal λ_n =
    /// [q(nd), q(nd + h)] covered. A step where the rules left one legal mode chose nothing;
    /// where they left none at every such step (a long stretch of motion, where no mode may
    /// change), the blame goes to the last choice before, which fixed those modes. A peaked
    /// prior then stops drawing the modes that led into the same failure again and again,
    /// while modes far before the failure, which got the motion that far, keep their prior.
    /// Off, rollouts draw from the guide's prior alone.
    /// Measured in `reports/learning.md`, *Rollouts that spread away from blamed modes*.
    pub rollout_novelty: bool,
}

impl Default for MctsSettings {
    fn default() -> Self {
        Self {
            c_puct: 0.5,
            budget: 50,
            seed: 0,
            threads: 1,
            goal_horizon: 48,
            virtual_loss: 1.0,
            stage_segments: 0,
            rollout_node_limit: 10_000,
            greedy_rollouts: 1,
            prune_failed_modes: true,
            test_modes_ahead: true,
            avoid_diverged_prefixes: true,
            value_kept_on_failure: 0.0,
            rollout_novelty: false,
        }
    }
}

impl MctsSettings {
    /// Checks every value; on failure returns the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        non_negative("c_puct", self.c_puct)?;
        at_least_one("budget", self.budget)?;
        at_least_one("threads", self.threads)?;
        non_negative("virtual_loss", self.virtual_loss)?;
        at_least_one("rollout_node_limit", self.rollout_node_limit)?;
        unit_interval("value_kept_on_failure", self.value_kept_on_failure)
    }
}

/// How the search picks a child on the way down.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Exploration {
    /// The child with the best PUCT score U (planning).
    #[default]
    Greedy,
    /// A child drawn with probability softmax(U/τ) (self-play data collection, paper III-A-5):
    /// the search spreads over more of the tree and its visit counts make policy targets.
    Softmax {
        /// Temperature τ (the authors use 0.1).
        temperature: f64,
    },
}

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
    /// ADMM iterations run.
    pub admm_iterations: usize,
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
            diverged_at_step: e.diverged_at_step,
            time_s: e.wall_time_s,
        }
    }
}

#[derive(Debug, Clone)]
struct Node {
    parent: Option<usize>,
    /// Action taken from the parent (index into the rules' modes).
    action: usize,
    depth: usize,
    prior: f64,
    visits: f64,
    value_sum: f64,
    children: Vec<usize>,
    expanded: bool,
    exhausted: bool,
}

/// Prior, visits and value sum of a child, as PUCT sees them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChildStats {
    /// Prior P from the policy.
    pub prior: f64,
    /// Visit count N (virtual loss included).
    pub visits: f64,
    /// Sum of backed-up values W.
    pub value_sum: f64,
}

/// PUCT (paper III-A, AlphaZero): the children maximising Q + c·P·√(ΣN)/(1 + N), with
/// Q = W/N (0 when unvisited) and ΣN the parent's visits. Returns every index within 1e-12 of
/// the best score (the caller breaks ties).
pub fn puct_best(children: &[ChildStats], parent_visits: f64, c: f64) -> Vec<usize> {
    let scores = puct_scores(children, parent_visits, c);
    let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (0..children.len())
        .filter(|&i| scores[i] >= best - 1e-12)
        .collect()
}

/// The PUCT score U = Q + c·P·√(ΣN)/(1 + N) of every child (Q = 0 when unvisited).
pub fn puct_scores(children: &[ChildStats], parent_visits: f64, c: f64) -> Vec<f64> {
    children
        .iter()
        .map(|k| {
            let q = if k.visits > 0.0 {
                k.value_sum / k.visits
            } else {
                0.0
            };
            q + c * k.prior * parent_visits.max(0.0).sqrt() / (1.0 + k.visits)
        })
        .collect()
}

/// The state of one rollout's depth-first walk.
struct Walk {
    /// Take the likeliest action at every step (else draw from the prior).
    greedy: bool,
    /// Leave out the diverged prefixes.
    avoid: bool,
    /// Nodes visited so far.
    visited: usize,
    /// Past the node limit: skip the states known dead, remember the ones found dead, and
    /// walk on without limit.
    remember: bool,
    /// A complete sequence evaluated before, taken if no new one is found.
    fallback: Option<Vec<Mode>>,
    /// Whether a diverged prefix was left out.
    avoided: bool,
    /// Complete sequences and diverged prefixes passed over so far: a subtree where none was
    /// is dead for every path into it, one where some was only for this one.
    passed_over: usize,
}

impl Walk {
    /// Whether the walk reached the node limit `limit` without remembering dead states.
    fn cut_short(&self, limit: usize) -> bool {
        !self.remember && self.visited > limit
    }
}

/// What a rollout found below a leaf.
enum Completion {
    /// A complete legal sequence: a new one, or else one evaluated before.
    Sequence(Vec<Mode>),
    /// Every complete legal sequence below begins as a diverged sequence did
    /// ([`MctsSettings::avoid_diverged_prefixes`]): the leaf is valued 0 without an evaluation.
    Diverged,
    /// No complete legal sequence below.
    None,
}

/// What one selected leaf needs.
enum Job {
    /// A value already known (memo, dead end, or a rollout that found no completion).
    Known(f64),
    /// The value of a sequence another leaf of the same round evaluates, at least `floor`.
    Pending { sequence: Vec<Mode>, floor: f64 },
    /// Evaluate this sequence; the leaf's value is max(`floor`, reward).
    Evaluate {
        sequence: ContactSequence,
        floor: f64,
    },
}

/// The search over one task, or over one stage of it: the planning steps from the end of a
/// fixed prefix of modes to a horizon, evaluated on the task cut at the horizon.
pub struct Search<'a> {
    problem: &'a Problem,
    /// The task cut at the horizon, when the horizon is not the task's end.
    stage: Option<Problem>,
    /// Modes fixed before the root.
    prefix: Vec<Mode>,
    /// Planning steps of a complete sequence.
    horizon: usize,
    policy: &'a dyn PolicyValue,
    settings: MctsSettings,
    rules: ModeRules,
    /// What this search's evaluations taught the ADMM: above all the modes that fail its
    /// per-mode tests, which the search then never chooses again at their planning step.
    /// The search's own, so what it chooses depends on its own evaluations alone.
    memory: Memory,
    nodes: Vec<Node>,
    memo: HashMap<Vec<Mode>, f64>,
    /// The first modes of each infeasible evaluated sequence, up to and with the planning step
    /// where its integrated motion first left the desired one.
    diverged: HashSet<Vec<Mode>>,
    /// For a planning step and a mode: how many infeasible evaluated sequences had the mode
    /// there and left the motion within its look-ahead ([`MctsSettings::rollout_novelty`]).
    blamed: HashMap<(usize, Mode), u32>,
    /// The states no complete legal sequence leaves (the sequence's length and its last
    /// mode), found by rollouts past the node limit. The rules and the per-mode tests look
    /// back one mode only, and modes only ever fail more, so a state found dead stays dead.
    dead: HashSet<(usize, usize)>,
    /// Sequences sent for evaluation in the current round.
    pending: HashSet<Vec<Mode>>,
    rng: ChaCha8Rng,
    exploration: Exploration,
    /// What is done to the feasible plans it evaluates.
    finish: Finish,
    stats: SearchStats,
    legal_sums: Vec<(f64, usize)>,
    ik_time: f64,
    /// Rollouts made so far (the first `greedy_rollouts` are greedy).
    rollouts: usize,
    /// Wall time spent in `next_feasible` [s].
    run_time: f64,
    /// Wall time of evaluations [s].
    eval_time: f64,
    /// Wall time of the per-mode tests run ahead [s].
    test_time: f64,
    /// Every evaluated sequence with its reward.
    evaluated: Vec<EvaluatedSequence>,
    /// Feasible plans found but not yet returned.
    queue: VecDeque<ContactPlan>,
    first_feasible: Option<ContactPlan>,
    best: Option<ContactPlan>,
    feasible: usize,
    /// Why the search cannot go on, once it cannot.
    end: Option<SearchStatus>,
}

impl<'a> Search<'a> {
    /// Prepares a search: the problem's reachability table (solved on the problem's first
    /// search, every IK query once, then kept) and the rules.
    pub fn new(problem: &'a Problem, policy: &'a dyn PolicyValue, settings: MctsSettings) -> Self {
        Self::stage(problem, policy, settings, Vec::new(), usize::MAX)
    }

    /// A search of the modes after `prefix` up to planning step `horizon` (at most the task's
    /// end), each sequence evaluated on the task cut there and accepted only if it extends to
    /// a complete legal sequence of the whole task. The guide sees the whole task.
    pub fn stage(
        problem: &'a Problem,
        policy: &'a dyn PolicyValue,
        settings: MctsSettings,
        prefix: Vec<Mode>,
        horizon: usize,
    ) -> Self {
        let t0 = Instant::now();
        let rules = ModeRules::new(&problem.task, problem.reachability());
        let ik_time = t0.elapsed().as_secs_f64();
        let depth = rules.depth();
        let horizon = horizon.min(depth);
        let root_depth = prefix.len();
        let stage = (horizon < depth).then(|| {
            let steps = horizon * problem.task.trajectory.timing.mode_steps;
            Problem::new(problem.task.prefix(steps), problem.settings().clone())
        });
        Self {
            problem,
            stage,
            horizon,
            policy,
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            exploration: Exploration::Greedy,
            finish: Finish::Full,
            settings,
            rules,
            memory: Memory::default(),
            prefix,
            nodes: vec![Node {
                parent: None,
                action: usize::MAX,
                depth: root_depth,
                prior: 1.0,
                visits: 0.0,
                value_sum: 0.0,
                children: Vec::new(),
                expanded: false,
                exhausted: false,
            }],
            memo: HashMap::new(),
            diverged: HashSet::new(),
            blamed: HashMap::new(),
            dead: HashSet::new(),
            pending: HashSet::new(),
            stats: SearchStats::default(),
            legal_sums: vec![(0.0, 0); depth + 1],
            ik_time,
            rollouts: 0,
            run_time: 0.0,
            eval_time: 0.0,
            test_time: 0.0,
            evaluated: Vec::new(),
            queue: VecDeque::new(),
            first_feasible: None,
            best: None,
            feasible: 0,
            end: None,
        }
    }

    /// The same search picking children by `exploration` instead of the best PUCT score.
    pub fn with_exploration(mut self, exploration: Exploration) -> Self {
        self.exploration = exploration;
        self
    }

    /// Leaves its feasible plans unfinished ([`Finish::EvaluationOnly`]: no rolled tips, no
    /// grip forces), which changes no reward and so nothing the search does: for searches
    /// whose rewards and sequences are all that is kept (self-play, completion labels).
    pub fn evaluation_only(mut self) -> Self {
        self.finish = Finish::EvaluationOnly;
        self
    }

    /// The mode-rules of the task (legal actions).
    pub fn rules(&self) -> &ModeRules {
        &self.rules
    }

    /// The legal actions after `chosen` ([`ModeRules::legal`]) but those whose mode failed a
    /// per-mode test of this search's ADMM runs at this planning step: no sequence through
    /// them can be feasible.
    fn legal(&mut self, chosen: &[Mode]) -> Vec<usize> {
        let mut legal = self.rules.legal(chosen);
        let before = legal.len();
        self.drop_failed(chosen.len(), &mut legal);
        self.stats.pruned += before - legal.len();
        legal
    }

    /// The legal actions after `chosen` as the search knows them now: the rules' but those
    /// whose mode failed a per-mode test of its ADMM runs at that planning step (with
    /// `prune_failed_modes`). Runs no test and counts nothing.
    pub fn legal_known(&self, chosen: &[Mode]) -> Vec<usize> {
        let mut legal = self.rules.legal(chosen);
        self.drop_failed(chosen.len(), &mut legal);
        legal
    }

    /// Leaves out of `legal` the modes known to fail a per-mode test at planning step `step`.
    fn drop_failed(&self, step: usize, legal: &mut Vec<usize>) {
        if self.settings.prune_failed_modes {
            let verdicts = &self.memory.modes;
            legal.retain(|&a| !verdicts.fails(step, &self.rules.modes[a]));
        }
    }

    /// Whether mode `a` may be chosen at planning step `step`: it passes the ADMM's per-mode
    /// tests there, run now if not known yet, where `test_modes_ahead` (with
    /// `prune_failed_modes`) asks; else always. A mode that fails counts in `stats.pruned`.
    fn passes_ahead(&mut self, step: usize, a: usize) -> bool {
        if !(self.settings.prune_failed_modes && self.settings.test_modes_ahead) {
            return true;
        }
        let t0 = Instant::now();
        let problem = self.stage.as_ref().unwrap_or(self.problem);
        let settings = problem.settings();
        let passes = admm::mode_passes(
            &problem.task,
            step,
            &self.rules.modes[a],
            &settings.admm,
            &self.memory,
            settings.score.angle_allowance(),
        );
        self.test_time += t0.elapsed().as_secs_f64();
        self.stats.pruned += usize::from(!passes);
        passes
    }

    /// The modes on the path from the root to `node`.
    fn modes_of(&self, mut node: usize) -> Vec<Mode> {
        let mut out = Vec::new();
        while let Some(p) = self.nodes[node].parent {
            out.push(self.rules.modes[self.nodes[node].action].clone());
            node = p;
        }
        out.reverse();
        [self.prefix.as_slice(), &out].concat()
    }

    /// The child with the best PUCT score among those not exhausted; ties broken at random.
    fn best_child(&mut self, node: usize) -> Option<usize> {
        let open: Vec<usize> = self.nodes[node]
            .children
            .iter()
            .copied()
            .filter(|&c| !self.nodes[c].exhausted)
            .collect();
        let stats: Vec<ChildStats> = open
            .iter()
            .map(|&c| ChildStats {
                prior: self.nodes[c].prior,
                visits: self.nodes[c].visits,
                value_sum: self.nodes[c].value_sum,
            })
            .collect();
        let parent_visits = self.nodes[node].visits;
        if let Exploration::Softmax { temperature } = self.exploration {
            let scores = puct_scores(&stats, parent_visits, self.settings.c_puct);
            return self.draw_softmax(&scores, temperature).map(|k| open[k]);
        }
        let best = puct_best(&stats, parent_visits, self.settings.c_puct);
        match best.len() {
            0 => None,
            1 => Some(open[best[0]]),
            k => Some(open[best[self.rng.gen_range(0..k)]]),
        }
    }

    /// An index drawn with probability softmax(scores/τ); `None` when there is none.
    fn draw_softmax(&mut self, scores: &[f64], temperature: f64) -> Option<usize> {
        let top = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let weights: Vec<f64> = scores
            .iter()
            .map(|u| ((u - top) / temperature.max(1e-9)).exp())
            .collect();
        let total: f64 = weights.iter().sum();
        if weights.is_empty() || !total.is_finite() {
            return None;
        }
        let mut x = self.rng.gen_range(0.0..total);
        for (k, w) in weights.iter().enumerate() {
            if x < *w {
                return Some(k);
            }
            x -= w;
        }
        Some(weights.len() - 1)
    }

    /// Walks down by PUCT to a leaf (unexpanded or terminal), adding virtual loss on the way.
    fn select(&mut self) -> Option<usize> {
        let mut node = 0;
        loop {
            if self.nodes[node].exhausted {
                return None;
            }
            self.nodes[node].visits += self.settings.virtual_loss;
            if !self.nodes[node].expanded || self.nodes[node].depth == self.horizon {
                return Some(node);
            }
            match self.best_child(node) {
                Some(c) => node = c,
                None => {
                    // Every child exhausted: so is this node.
                    self.nodes[node].visits -= self.settings.virtual_loss;
                    self.mark_exhausted(node);
                    return self.select_again(node);
                }
            }
        }
    }

    /// Undo the virtual loss above `node` and select afresh.
    fn select_again(&mut self, node: usize) -> Option<usize> {
        let mut p = self.nodes[node].parent;
        while let Some(i) = p {
            self.nodes[i].visits -= self.settings.virtual_loss;
            p = self.nodes[i].parent;
        }
        self.select()
    }

    fn mark_exhausted(&mut self, node: usize) {
        self.nodes[node].exhausted = true;
        let mut p = self.nodes[node].parent;
        while let Some(i) = p {
            let all = self.nodes[i]
                .children
                .iter()
                .all(|&c| self.nodes[c].exhausted);
            if !all {
                break;
            }
            self.nodes[i].exhausted = true;
            p = self.nodes[i].parent;
        }
    }

    /// The policy's prior and value (clamped to [0, 1]) at a state with the given legal
    /// actions.
    fn guide(&self, chosen: &[Mode], legal: &[usize]) -> Guidance {
        let modes: Vec<&Mode> = legal.iter().map(|&a| &self.rules.modes[a]).collect();
        let input = PolicyInput {
            chosen,
            legal: &modes,
            goal: intermediate_goal(&self.problem.task, chosen.len(), self.settings.goal_horizon),
            depth: self.rules.depth(),
        };
        let g = self.policy.guide(&input);
        Guidance {
            value: g.value.clamp(0.0, 1.0),
            ..g
        }
    }

    /// Expands a non-terminal leaf; returns the network value, or `None` at a dead end.
    fn expand(&mut self, node: usize) -> Option<f64> {
        let chosen = self.modes_of(node);
        let mut legal = self.legal(&chosen);
        legal.retain(|&a| self.passes_ahead(chosen.len(), a));
        self.nodes[node].expanded = true;
        self.stats.expanded += 1;
        let depth = self.nodes[node].depth;
        self.legal_sums[depth].0 += legal.len() as f64;
        self.legal_sums[depth].1 += 1;
        self.stats.legal_actions_max = self.stats.legal_actions_max.max(legal.len());
        if legal.is_empty() {
            self.stats.dead_ends += 1;
            return None;
        }
        let Guidance { prior, value } = self.guide(&chosen, &legal);
        for (&a, &p) in legal.iter().zip(&prior) {
            self.nodes.push(Node {
                parent: Some(node),
                action: a,
                depth: depth + 1,
                prior: p,
                visits: 0.0,
                value_sum: 0.0,
                children: Vec::new(),
                expanded: false,
                exhausted: false,
            });
            let id = self.nodes.len() - 1;
            self.nodes[node].children.push(id);
        }
        Some(value)
    }

    /// Completes `chosen` with legal actions drawn from the prior, or the likeliest ones for the
    /// first `greedy_rollouts` rollouts (without replacement either way, so dead ends are
    /// backtracked out of), preferring a sequence not evaluated yet and, with
    /// `avoid_diverged_prefixes`, one that does not begin as an evaluated sequence did up to
    /// where it left the motion: [`Completion::Diverged`] when every one found does (and the
    /// walk saw them all), [`Completion::None`] when there is none. A walk that reaches the
    /// node limit first goes on remembering dead states ([`MctsSettings::rollout_node_limit`]).
    fn rollout(&mut self, chosen: Vec<Mode>) -> Completion {
        let avoid = self.settings.avoid_diverged_prefixes;
        if avoid && (1..=chosen.len()).any(|l| self.diverged.contains(&chosen[..l])) {
            return Completion::Diverged;
        }
        let mut walk = Walk {
            greedy: self.rollouts < self.settings.greedy_rollouts,
            avoid,
            visited: 0,
            remember: false,
            fallback: None,
            avoided: false,
            passed_over: 0,
        };
        self.rollouts += 1;
        let limit = self.settings.rollout_node_limit;
        let mut found = self.rollout_from(chosen.clone(), &mut walk);
        if found.is_none() && walk.fallback.is_none() && walk.avoided {
            if !walk.cut_short(limit) {
                return Completion::Diverged;
            }
            // The walk was cut short: take a completion through a diverged prefix.
            (walk.avoid, walk.visited) = (false, 0);
            found = self.rollout_from(chosen.clone(), &mut walk);
        }
        if found.is_none() && walk.fallback.is_none() && walk.cut_short(limit) {
            self.stats.cut_short += 1;
            (walk.remember, walk.avoided) = (true, false);
            found = self.rollout_from(chosen, &mut walk);
            if found.is_none() && walk.fallback.is_none() && walk.avoided {
                return Completion::Diverged;
            }
        }
        match found.or(walk.fallback) {
            Some(sequence) => Completion::Sequence(sequence),
            None => Completion::None,
        }
    }

    fn rollout_from(&mut self, chosen: Vec<Mode>, walk: &mut Walk) -> Option<Vec<Mode>> {
        walk.visited += 1;
        if walk.avoid && self.diverged.contains(&chosen) {
            walk.avoided = true;
            walk.passed_over += 1;
            return None;
        }
        if chosen.len() == self.horizon {
            if !self.completes(&chosen) {
                return None;
            }
            if self.memo.contains_key(&chosen) || self.pending.contains(&chosen) {
                walk.passed_over += 1;
                walk.fallback.get_or_insert(chosen);
                return None;
            }
            return Some(chosen);
        }
        if walk.cut_short(self.settings.rollout_node_limit) {
            return None;
        }
        let mut legal = self.legal(&chosen);
        if legal.is_empty() {
            return None;
        }
        let mut prior = self.guide(&chosen, &legal).prior;
        if self.settings.rollout_novelty && !self.blamed.is_empty() {
            for (p, &a) in prior.iter_mut().zip(&legal) {
                let key = (chosen.len(), self.rules.modes[a].clone());
                *p /= 1.0 + f64::from(self.blamed.get(&key).copied().unwrap_or(0));
            }
        }
        while !legal.is_empty() {
            let pick = self.draw_rollout_action(&prior, walk.greedy);
            let a = legal.swap_remove(pick);
            prior.swap_remove(pick);
            if !self.passes_ahead(chosen.len(), a) {
                continue;
            }
            let state = (chosen.len() + 1, a);
            if walk.remember && self.dead.contains(&state) {
                continue;
            }
            let passed_over = walk.passed_over;
            let mut next = chosen.clone();
            next.push(self.rules.modes[a].clone());
            if let Some(done) = self.rollout_from(next, walk) {
                return Some(done);
            }
            if walk.remember && walk.passed_over == passed_over {
                self.dead.insert(state);
            }
            if walk.cut_short(self.settings.rollout_node_limit) {
                return None;
            }
        }
        None
    }

    /// An index drawn with probability ∝ prior, or the likeliest (ties at random) while
    /// `greedy` holds; uniform when the prior is all zero.
    fn draw_rollout_action(&mut self, prior: &[f64], greedy: bool) -> usize {
        let top = prior.iter().copied().fold(0.0, f64::max);
        if top <= 0.0 {
            return self.rng.gen_range(0..prior.len());
        }
        // Weights relative to the largest, so a greedy and a drawn rollout use the random
        // stream alike: with a uniform prior they pick the same action.
        let weights: Vec<f64> = prior
            .iter()
            .map(|&p| match greedy {
                true => f64::from(u8::from(p >= top * (1.0 - 1e-12))),
                false => p / top,
            })
            .collect();
        let mut x = self.rng.gen_range(0.0..weights.iter().sum::<f64>());
        let mut k = 0;
        while k + 1 < weights.len() && x >= weights[k] {
            x -= weights[k];
            k += 1;
        }
        k
    }

    /// What the selected leaf needs: a value known now, or an evaluation.
    fn prepare(&mut self, leaf: usize) -> Job {
        let chosen = self.modes_of(leaf);
        if self.settings.prune_failed_modes && self.memory.modes.any_fails(&chosen) {
            // A mode on the path failed a per-mode test after this node was made.
            self.stats.pruned += 1;
            self.nodes[leaf].expanded = true;
            self.mark_exhausted(leaf);
            return Job::Known(0.0);
        }
        if self.nodes[leaf].depth == self.horizon {
            self.nodes[leaf].expanded = true;
            self.mark_exhausted(leaf);
            if !self.completes(&chosen) {
                return Job::Known(0.0);
            }
            return self.job_for(chosen, 0.0);
        }
        let Some(value) = self.expand(leaf) else {
            self.mark_exhausted(leaf);
            return Job::Known(0.0);
        };
        match self.rollout(chosen) {
            Completion::None => {
                // No complete legal sequence below this node.
                self.mark_exhausted(leaf);
                Job::Known(0.0)
            }
            Completion::Diverged => {
                // Not exhausted: its terminal nodes are still evaluated once selected.
                self.stats.diverged += 1;
                Job::Known(0.0)
            }
            Completion::Sequence(seq) => {
                self.job_for(seq, self.settings.value_kept_on_failure * value)
            }
        }
    }

    /// The job for a complete sequence: from the memo, pending in this round, or new.
    fn job_for(&mut self, sequence: Vec<Mode>, floor: f64) -> Job {
        if let Some(&r) = self.memo.get(&sequence) {
            self.stats.memo_hits += 1;
            return Job::Known(floor.max(r));
        }
        if self.pending.contains(&sequence) {
            self.stats.memo_hits += 1;
            return Job::Pending { sequence, floor };
        }
        self.pending.insert(sequence.clone());
        Job::Evaluate {
            sequence: ContactSequence { modes: sequence },
            floor,
        }
    }

    /// Keeps the diverged prefix of an infeasible evaluated sequence: its modes up to the
    /// planning step of the first step whose pose is off the motion (a pose is the outcome of
    /// the wrench of the step before); and blames the modes chosen at the planning steps whose
    /// look-ahead reached that step ([`MctsSettings::rollout_novelty`]).
    fn note_divergence(&mut self, modes: &[Mode], plan: &ContactPlan) {
        let e = &plan.evaluation;
        if let (false, Some(t)) = (e.feasible, e.diverged_at_step) {
            let d = plan.mode_steps.max(1);
            let step = t.saturating_sub(1) / d;
            let prefix = &modes[..(step + 1).min(modes.len())];
            // Planning step n looks ahead to step nd + h: blame those that saw step t − 1.
            let first = t.saturating_sub(1 + self.settings.goal_horizon).div_ceil(d);
            // Blame the choices among them (steps with more than one legal mode); where the
            // rules forced every one, the choice that forced them: the last one before.
            let choice = |n: usize| self.rules.legal(&modes[..n]).len() > 1;
            let mut blame: Vec<usize> = (first..prefix.len()).filter(|&n| choice(n)).collect();
            if blame.is_empty() {
                blame.extend((0..first.min(prefix.len())).rev().find(|&n| choice(n)));
            }
            for n in blame {
                *self.blamed.entry((n, modes[n].clone())).or_default() += 1;
            }
            self.diverged.insert(prefix.to_vec());
        }
    }

    /// Whether a sequence up to the horizon extends to the whole task (always, at its end).
    fn completes(&self, chosen: &[Mode]) -> bool {
        self.stage.is_none() || self.rules.completes(chosen)
    }

    /// Adds `value` along the path from `leaf` and removes its virtual loss.
    fn backup(&mut self, leaf: usize, value: f64) {
        let mut node = Some(leaf);
        while let Some(i) = node {
            let n = &mut self.nodes[i];
            n.visits += 1.0 - self.settings.virtual_loss;
            n.value_sum += value;
            node = n.parent;
        }
    }

    /// Runs the search to the first feasible sequence, the budget, or exhaustion.
    pub fn run(mut self) -> SearchOutcome {
        self.next_feasible();
        self.outcome()
    }

    /// Searches on to the next feasible plan not returned before (the memo keeps every
    /// sequence evaluated once); `None` when the budget is spent or no legal sequence is left.
    pub fn next_feasible(&mut self) -> Option<ContactPlan> {
        let t0 = Instant::now();
        let found = self.search_feasible();
        self.run_time += t0.elapsed().as_secs_f64();
        found
    }

    fn search_feasible(&mut self) -> Option<ContactPlan> {
        let budget = self.settings.budget;
        loop {
            if let Some(p) = self.queue.pop_front() {
                return Some(p);
            }
            if self.end.is_some() {
                return None;
            }
            if self.evaluated.len() >= budget {
                self.end = Some(self.budget_end());
                continue;
            }
            // Select up to `threads` leaves that need evaluations.
            let mut batch: Vec<(usize, Job)> = Vec::new();
            let mut jobs = 0;
            while jobs < self.settings.threads && self.evaluated.len() + jobs < budget {
                let Some(leaf) = self.select() else { break };
                let job = self.prepare(leaf);
                if matches!(job, Job::Evaluate { .. }) {
                    jobs += 1;
                }
                batch.push((leaf, job));
            }
            if batch.is_empty() {
                self.end = Some(SearchStatus::NoLegalSequence);
                continue;
            }
            let te = Instant::now();
            let plans = self.evaluate_batch(&batch);
            self.eval_time += te.elapsed().as_secs_f64();
            self.pending.clear();
            let mut plans = plans.into_iter();
            // Evaluated sequences first (in selection order), so pending ones can be read
            // from the memo; then back every value up in selection order.
            let mut values = Vec::with_capacity(batch.len());
            for (leaf, job) in &batch {
                let value = match job {
                    Job::Known(v) => Some(*v),
                    Job::Pending { .. } => None,
                    Job::Evaluate { sequence, floor } => {
                        let plan = plans.next().expect("one plan per evaluation job");
                        let r = plan.evaluation.reward;
                        self.memo.insert(sequence.modes.clone(), r);
                        self.note_divergence(&sequence.modes, &plan);
                        self.evaluated.push(EvaluatedSequence::of(sequence, &plan));
                        if plan.evaluation.feasible {
                            self.feasible += 1;
                            self.first_feasible.get_or_insert_with(|| plan.clone());
                            self.queue.push_back(plan.clone());
                        }
                        let better = self
                            .best
                            .as_ref()
                            .is_none_or(|b| plan.evaluation.distance < b.evaluation.distance);
                        if better {
                            self.best = Some(plan);
                        }
                        Some(floor.max(r))
                    }
                };
                values.push((*leaf, value));
            }
            for ((leaf, value), (_, job)) in values.into_iter().zip(&batch) {
                let value = value.unwrap_or_else(|| match job {
                    Job::Pending { sequence, floor } => floor.max(self.memo[sequence]),
                    _ => unreachable!("only pending jobs lack a value"),
                });
                self.backup(leaf, value);
            }
        }
    }

    /// The outcome so far: `Found` once any feasible plan was found (the plan is the first
    /// one), else how the search ended (or `BudgetExhausted` while it could go on).
    pub fn outcome(&self) -> SearchOutcome {
        let status = if self.first_feasible.is_some() {
            SearchStatus::Found
        } else {
            self.end.unwrap_or(SearchStatus::BudgetExhausted)
        };
        let plan = self.first_feasible.clone().or_else(|| self.best.clone());
        merged_outcome(&[self], status, plan)
    }

    /// How a search that has used its budget ends: `NoLegalSequence` when nothing is left to
    /// evaluate (every complete legal sequence evaluated or through a failed mode, so none is
    /// feasible; only an unstaged search counts them), else `BudgetExhausted`.
    fn budget_end(&self) -> SearchStatus {
        match self.stage.is_none() && self.prefix.is_empty() && self.sequences_left() == 0.0 {
            true => SearchStatus::NoLegalSequence,
            false => SearchStatus::BudgetExhausted,
        }
    }

    /// The complete legal sequences through no mode that failed a per-mode test (with
    /// `prune_failed_modes`), less those evaluated.
    fn sequences_left(&self) -> f64 {
        let prune = self.settings.prune_failed_modes;
        let passes = |n: usize, mode: &Mode| !prune || !self.memory.modes.fails(n, mode);
        let total = self
            .rules
            .count_complete(|n, a| passes(n, &self.rules.modes[a]));
        let evaluated = (self.memo.keys())
            .filter(|seq| seq.iter().enumerate().all(|(n, m)| passes(n, m)))
            .count();
        (total - evaluated as f64).max(0.0)
    }

    /// How the search ended, if it has: `Found` is not among these (a search goes on past
    /// its first plan when asked), only the budget or having nothing left.
    pub fn ended(&self) -> Option<SearchStatus> {
        self.end
    }

    /// The evaluated plan with the smallest D so far.
    pub fn best_plan(&self) -> Option<&ContactPlan> {
        self.best.as_ref()
    }

    /// Evaluations so far.
    pub fn evaluations(&self) -> usize {
        self.evaluated.len()
    }

    /// Lets the search run to `budget` evaluations in all (a staged search shares one budget
    /// among its stages' searches).
    pub fn allow(&mut self, budget: usize) {
        self.settings.budget = budget;
        if self.end == Some(SearchStatus::BudgetExhausted) && self.evaluated.len() < budget {
            self.end = None;
        }
    }

    /// Every expanded node with at least one child, in the order they were created.
    pub fn expanded_nodes(&self) -> Vec<NodeRecord> {
        (0..self.nodes.len())
            .filter(|&i| self.nodes[i].expanded && !self.nodes[i].children.is_empty())
            .map(|i| {
                let n = &self.nodes[i];
                NodeRecord {
                    chosen: self.modes_of(i),
                    legal: n.children.iter().map(|&c| self.nodes[c].action).collect(),
                    child_visits: n.children.iter().map(|&c| self.nodes[c].visits).collect(),
                    visits: n.visits,
                    value_sum: n.value_sum,
                    exhausted: n.exhausted,
                }
            })
            .collect()
    }

    /// Feasible plans found so far.
    pub fn feasible_found(&self) -> usize {
        self.feasible
    }

    /// Evaluates the batch's jobs, in parallel when there are several.
    fn evaluate_batch(&self, batch: &[(usize, Job)]) -> Vec<ContactPlan> {
        let sequences: Vec<&ContactSequence> = batch
            .iter()
            .filter_map(|(_, j)| match j {
                Job::Evaluate { sequence, .. } => Some(sequence),
                Job::Known(_) | Job::Pending { .. } => None,
            })
            .collect();
        let problem = self.stage.as_ref().unwrap_or(self.problem);
        let run = |s: &&ContactSequence| {
            score_with_memory(problem, s, &self.memory, self.finish)
                .expect("legal sequences fit the task")
        };
        pool::map(&sequences, sequences.len(), run, |_, _| ())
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
