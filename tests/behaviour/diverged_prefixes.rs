//! The search's use of where an infeasible sequence left the motion
//! (`avoid_diverged_prefixes`): later rollouts change a mode up to that point instead of
//! repeating those modes, and the plan file says where it left (`diverged_at_step`).

use crate::common;
use dexplan::plan::Problem;
use dexplan::plan::mcts::{EvaluatedSequence, MctsSettings, Search};
use dexplan::plan::modes::Mode;
use dexplan::plan::policy::Uniform;
use dexplan::scenario::Scenario;

/// The diverged prefix of an evaluated sequence (its modes up to the planning step of the
/// first step off the motion); `None` when it is feasible or never left the motion.
fn diverged_prefix(e: &EvaluatedSequence, mode_steps: usize) -> Option<Vec<Mode>> {
    if e.feasible {
        assert_eq!(
            e.diverged_at_step, None,
            "a feasible plan stays on the motion"
        );
        return None;
    }
    let t = e.diverged_at_step?;
    Some(e.sequence.modes[..=(t.saturating_sub(1) / mode_steps)].to_vec())
}

/// A random SC composite: `segments,seed`.
fn composite(spec: &str) -> Problem {
    let (count, seed) = spec.split_once(',').unwrap();
    let text =
        format!("[motion]\n[motion.random]\nprimitive = \"SC\"\ncount = {count}\nseed = {seed}\n");
    Scenario::load(&common::scenario_file("diverged", &text))
        .unwrap()
        .problem
}

/// Evaluations (of `budget`, the search run on past its feasible plans) that begin with the
/// diverged prefix of an earlier one.
fn repeats(task: &str, avoid: bool, budget: usize) -> (usize, usize) {
    let problem = composite(task);
    let settings = MctsSettings {
        budget,
        avoid_diverged_prefixes: avoid,
        ..MctsSettings::default()
    };
    let mut search = Search::new(&problem, &Uniform, settings);
    while search.next_feasible().is_some() {}
    let outcome = search.outcome();
    let mode_steps = problem.task.trajectory.timing.mode_steps;
    let evaluated: Vec<&Vec<Mode>> = outcome
        .evaluated
        .iter()
        .map(|e| &e.sequence.modes)
        .collect();
    let prefixes: Vec<Option<Vec<Mode>>> = (outcome.evaluated.iter())
        .map(|e| diverged_prefix(e, mode_steps))
        .collect();
    let repeated = (1..evaluated.len())
        .filter(|&j| (prefixes[..j].iter().flatten()).any(|p| evaluated[j].starts_with(p)))
        .count();
    (repeated, evaluated.len())
}

#[test]
fn later_rollouts_change_the_modes_up_to_where_a_sequence_left_the_motion() {
    // (Of the composites tried for the test, these repeat one most often without it.)
    for task in ["3,3", "4,2"] {
        let (off, n_off) = repeats(task, false, 25);
        let (on, n_on) = repeats(task, true, 25);
        assert!(
            on < off,
            "{task}: {on} of {n_on} evaluations repeat a diverged prefix avoiding them, {off} of {n_off} not"
        );
    }
}
