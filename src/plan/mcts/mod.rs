//! PVMCTS (paper III-A, SPEC §4): a tree over contact-mode sequences, PUCT selection guided by
//! a [`PolicyValue`], leaves valued by max(κ·value, reward of a rollout), a memo so no sequence
//! is evaluated twice, and a stop at the first feasible sequence or the evaluation budget.
//!
//! Each round selects up to `threads` leaves (virtual loss keeps them apart), evaluates their
//! sequences in parallel, then backs the values up in selection order, so a run is
//! reproducible for a given seed and thread count, and with one thread it is the plain
//! sequential search.

mod outcome;
mod rollout;
mod settings;

pub use outcome::{
    EvaluatedSequence, NodeRecord, SearchOutcome, SearchStats, SearchStatus, SearchTimes,
    merged_outcome,
};
use rollout::Completion;
pub use settings::{Exploration, MctsSettings};

use crate::plan::Problem;
use crate::plan::admm::{self, Memory};
use crate::plan::modes::{Mode, ModeRules};
use crate::plan::plan_file::ContactPlan;
use crate::plan::policy::{Guidance, PolicyInput, PolicyValue, intermediate_goal};
use crate::plan::score::{Finish, score_with_memory};
use crate::plan::sequence::ContactSequence;
use crate::pool;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, HashSet, VecDeque};
use std::time::Instant;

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
