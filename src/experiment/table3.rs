//! Paper Table III's runs: every primitive planned with several seeds by one guide, under
//! the paper's constraints and under the scenario's own.

use super::{Constraints, Run};
use crate::plan::Problem;
use crate::plan::mcts::MctsSettings;
use crate::plan::policy::PolicyValue;
use crate::plan::stages::plan;

/// Plans `problem` under `constraints` with seeds 0..seeds.
pub fn run_seeds(
    problem: &Problem,
    constraints: Constraints,
    policy: &dyn PolicyValue,
    seeds: u64,
) -> Vec<Run> {
    let problem = &constraints.apply(problem);
    let base = &problem.settings().mcts;
    (0..seeds)
        .map(|seed| {
            let settings = MctsSettings {
                seed,
                ..base.clone()
            };
            let o = plan(problem, policy, &settings);
            Run::of(constraints, &problem.task.name, seed, &o, o.times.total)
        })
        .collect()
}
