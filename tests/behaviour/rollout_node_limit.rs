//! A rollout whose walk reaches its node limit goes on remembering the states it found dead,
//! so the limit never makes a search give up: with a limit of one node a search still plans,
//! and run to the end it evaluates every legal sequence (enumerated apart by the rules) once;
//! a search that ends with no legal sequence has proved it, checked against a forward count
//! of the complete legal sequences whose every mode passes the ADMM's per-mode tests, each
//! mode tested at each planning step on a memory of its own.

use crate::common;
use std::collections::HashSet;

use dexplan::learn::tasks::{SC_ONLY, composite_task};
use dexplan::plan::Problem;
use dexplan::plan::admm::{Memory, mode_passes};
use dexplan::plan::mcts::{MctsSettings, Search, SearchOutcome, SearchStatus};
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::plan::policy::Uniform;
use dexplan::scenario::Scenario;

fn search(problem: &Problem, rollout_node_limit: usize) -> (SearchOutcome, bool) {
    let settings = MctsSettings {
        rollout_node_limit,
        ..MctsSettings::default()
    };
    let mut search = Search::new(problem, &Uniform, settings);
    while search.next_feasible().is_some() {}
    let root_settled = search.expanded_nodes().first().is_some_and(|n| n.exhausted);
    (search.outcome(), root_settled)
}

/// The complete legal sequences whose every mode passes the per-mode tests (a float count).
fn passing_sequences(problem: &Problem) -> f64 {
    let rules = ModeRules::new(&problem.task, problem.reachability());
    let settings = problem.settings();
    let (memory, allowance) = (Memory::default(), settings.score.angle_allowance());
    rules.count_complete(|n, a| {
        mode_passes(
            &problem.task,
            n,
            &rules.modes[a],
            &settings.admm,
            &memory,
            allowance,
        )
    })
}

#[test]
fn a_walk_past_its_node_limit_still_finds_a_plan() {
    let text = "[motion]\n[motion.random]\nprimitive = \"SC\"\ncount = 1\nseed = 3\n";
    let problem = Scenario::load(&common::scenario_file("node-limit", text))
        .unwrap()
        .problem;
    let (outcome, _) = search(&problem, 1);
    assert!(outcome.stats.cut_short > 0);
    assert_eq!(outcome.status, SearchStatus::Found, "{:?}", outcome.stats);
}

#[test]
fn a_walk_remembering_dead_states_misses_no_legal_sequence() {
    // Every walk past its limit at once: the search still evaluates each legal sequence of a
    // slide no contact sequence can follow, and only then ends.
    let problem = common::hopeless_slide();
    let all = common::legal_sequences(&problem);
    let settings = MctsSettings {
        budget: 1000,
        prune_failed_modes: false,
        rollout_node_limit: 1,
        ..MctsSettings::default()
    };
    let mut search = Search::new(&problem, &Uniform, settings);
    while search.next_feasible().is_some() {}
    let outcome = search.outcome();
    assert!(outcome.stats.cut_short > 0);
    assert_eq!(outcome.status, SearchStatus::NoLegalSequence);
    let distinct: HashSet<&Vec<Mode>> = (outcome.evaluated.iter())
        .map(|e| &e.sequence.modes)
        .collect();
    assert_eq!(distinct.len(), outcome.evaluated.len());
    assert_eq!(outcome.evaluations, all.len());
}

#[test]
fn no_legal_sequence_after_walks_cut_short_is_a_proof() {
    // Table I's 1008001 (T = 384): its walks reach the node limit; the search ends with no
    // legal sequence, its root settled, and no complete legal sequence passes the tests.
    let base = common::repo("scenarios/learning/sc_composite.toml");
    let problem = composite_task(&base, SC_ONLY, 8, 1_008_001).unwrap();
    assert!(ModeRules::new(&problem.task, problem.reachability()).has_complete_sequence());
    let (outcome, root_settled) = search(&problem, MctsSettings::default().rollout_node_limit);
    assert!(outcome.stats.cut_short > 0, "{:?}", outcome.stats);
    assert_eq!(outcome.status, SearchStatus::NoLegalSequence);
    assert!(root_settled);
    assert_eq!(passing_sequences(&problem), 0.0);
}
