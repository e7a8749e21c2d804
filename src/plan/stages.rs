//! Staged search: a long motion planned a few segments at a time. The first stage searches the
//! modes of the first k segments, evaluated on the motion cut after them; each later stage
//! searches the next k segments below the plan the stage before found, evaluated on the motion
//! up to its own end, so the last stage's plans are plans of the whole motion. A stage without
//! a feasible plan sends the search back to the stage before, for its next feasible plan. All
//! stages share one evaluation budget. With k = 0 (or k at least the number of segments) it is
//! the one search of the whole motion. It is a heuristic: a prefix whose own motion ends off its
//! goal is never extended, though the whole motion might have recovered, so its
//! `NoLegalSequence` means that every stage's candidates were tried, not every sequence.

use crate::plan::Problem;
use crate::plan::mcts::{MctsSettings, Search, SearchOutcome, SearchStatus, merged_outcome};
use crate::plan::plan_file::ContactPlan;
use crate::plan::policy::PolicyValue;
use crate::task::Task;

/// The planning step at the end of each stage of `task` with `segments` segments per stage
/// (0: one stage); the last is the task's end.
pub fn stage_horizons(task: &Task, segments: usize) -> Vec<usize> {
    let traj = &task.trajectory;
    let depth = traj.modes();
    let mut horizons: Vec<usize> = Vec::new();
    if segments > 0 {
        for end in traj.goals.iter().skip(segments - 1).step_by(segments) {
            let n = (end.step + 1) / traj.timing.mode_steps;
            if n > 0 && n < depth && horizons.last().is_none_or(|&h| n > h) {
                horizons.push(n);
            }
        }
    }
    horizons.push(depth);
    horizons
}

/// A search over the stages of one task (see the module docs).
pub struct StagedSearch<'a> {
    problem: &'a Problem,
    policy: &'a dyn PolicyValue,
    settings: MctsSettings,
    /// The planning step at the end of each stage.
    horizons: Vec<usize>,
    /// Every stage search made, with its stage, in the order made.
    searches: Vec<(usize, Search<'a>)>,
    /// The searches of the stages up to the current one (indices into `searches`).
    stack: Vec<usize>,
    /// The first plan of the whole motion found.
    first: Option<ContactPlan>,
    /// Why the search cannot go on, once it cannot.
    end: Option<SearchStatus>,
}

impl<'a> StagedSearch<'a> {
    /// Prepares the search of `problem` in stages of `settings.stage_segments` segments.
    pub fn new(problem: &'a Problem, policy: &'a dyn PolicyValue, settings: MctsSettings) -> Self {
        let horizons = stage_horizons(&problem.task, settings.stage_segments);
        let root = Search::stage(problem, policy, settings.clone(), Vec::new(), horizons[0]);
        Self {
            problem,
            policy,
            settings,
            horizons,
            searches: vec![(0, root)],
            stack: vec![0],
            first: None,
            end: None,
        }
    }

    /// Evaluations of every stage so far.
    fn evaluations(&self) -> usize {
        self.searches.iter().map(|(_, s)| s.evaluations()).sum()
    }

    /// Searches on to the next feasible plan of the whole motion not returned before; `None`
    /// when the budget is spent or no legal sequence is left.
    pub fn next_feasible(&mut self) -> Option<ContactPlan> {
        let last = self.horizons.len() - 1;
        while self.end.is_none() {
            let Some(&top) = self.stack.last() else {
                self.end = Some(SearchStatus::NoLegalSequence);
                break;
            };
            let left = self.settings.budget.saturating_sub(self.evaluations());
            let (stage, search) = &mut self.searches[top];
            let stage = *stage;
            search.allow(search.evaluations() + left);
            let found = search.next_feasible();
            // A stage with nothing left to evaluate is done, whatever the budget.
            let settled = search.ended() == Some(SearchStatus::NoLegalSequence);
            match found {
                Some(plan) if stage == last => {
                    self.first.get_or_insert_with(|| plan.clone());
                    return Some(plan);
                }
                Some(plan) => {
                    let next = Search::stage(
                        self.problem,
                        self.policy,
                        self.settings.clone(),
                        plan.sequence.clone(),
                        self.horizons[stage + 1],
                    );
                    self.searches.push((stage + 1, next));
                    self.stack.push(self.searches.len() - 1);
                }
                None if !settled && self.evaluations() >= self.settings.budget => {
                    self.end = Some(SearchStatus::BudgetExhausted);
                }
                None => {
                    self.stack.pop();
                }
            }
        }
        None
    }

    /// Runs the search to the first feasible plan of the whole motion, the budget, or
    /// exhaustion.
    pub fn run(mut self) -> SearchOutcome {
        self.next_feasible();
        self.outcome()
    }

    /// The outcome so far, every stage's search together: `Found` once a plan of the whole
    /// motion was found (the plan is the first one), else how the search ended, with the
    /// nearest plan of the whole motion evaluated (none if no stage search reached the end).
    pub fn outcome(&self) -> SearchOutcome {
        let last = self.horizons.len() - 1;
        let status = match self.first {
            Some(_) => SearchStatus::Found,
            None => self.end.unwrap_or(SearchStatus::BudgetExhausted),
        };
        let plan = self.first.clone().or_else(|| {
            self.searches
                .iter()
                .filter(|(stage, _)| *stage == last)
                .filter_map(|(_, s)| s.best_plan())
                .min_by(|a, b| a.evaluation.distance.total_cmp(&b.evaluation.distance))
                .cloned()
        });
        let searches: Vec<&Search> = self.searches.iter().map(|(_, s)| s).collect();
        merged_outcome(&searches, status, plan)
    }

    /// Feasible plans of the whole motion found so far.
    pub fn feasible_found(&self) -> usize {
        let last = self.horizons.len() - 1;
        self.searches
            .iter()
            .filter(|(stage, _)| *stage == last)
            .map(|(_, s)| s.feasible_found())
            .sum()
    }
}

/// Plans a problem: PVMCTS with `policy` and the search `settings`, in stages when
/// `settings.stage_segments` asks for them.
pub fn plan(problem: &Problem, policy: &dyn PolicyValue, settings: &MctsSettings) -> SearchOutcome {
    StagedSearch::new(problem, policy, settings.clone()).run()
}
