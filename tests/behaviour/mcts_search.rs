//! The search: PUCT on a toy tree, the memo (no sequence evaluated twice), pruning by the
//! ADMM's failed mode tests, seeded reproducibility, parallel rounds, greedy first rollouts,
//! and clear statuses when nothing is feasible.

use crate::common;

use dexplan::plan::mcts::{
    ChildStats, MctsSettings, Search, SearchOutcome, SearchStatus, puct_best,
};
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::plan::policy::{Guidance, PolicyInput, PolicyValue, Uniform};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::plan::stages::plan;
use dexplan::scenario::Scenario;
use std::collections::HashSet;

fn child(prior: f64, visits: f64, mean: f64) -> ChildStats {
    ChildStats {
        prior,
        visits,
        value_sum: mean * visits,
    }
}

#[test]
fn puct_picks_the_known_best_child() {
    // Three children visited equally: the one with the highest mean value wins.
    let kids = [
        child(1.0 / 3.0, 4.0, 0.2),
        child(1.0 / 3.0, 4.0, 0.9),
        child(1.0 / 3.0, 4.0, 0.5),
    ];
    assert_eq!(puct_best(&kids, 12.0, 0.5), vec![1]);
    // Unvisited children under a visited parent: the prior decides.
    let fresh = [
        child(0.1, 0.0, 0.0),
        child(0.7, 0.0, 0.0),
        child(0.2, 0.0, 0.0),
    ];
    assert_eq!(puct_best(&fresh, 3.0, 0.5), vec![1]);
    // Exploration: a barely visited child with a decent prior beats a well-visited mediocre
    // one. Scores: 0.3 + 0.5·0.5·√100/11 = 0.527 against 0.0 + 0.5·0.5·10/2 = 1.25.
    let explore = [child(0.5, 10.0, 0.3), child(0.5, 1.0, 0.0)];
    assert_eq!(puct_best(&explore, 100.0, 0.5), vec![1]);
    // With c = 0 it is pure exploitation.
    assert_eq!(puct_best(&explore, 100.0, 0.0), vec![0]);
    // Equal children tie.
    assert_eq!(puct_best(&fresh[..1].repeat(3), 0.0, 0.5), vec![0, 1, 2]);
}

#[test]
fn the_memo_evaluates_every_legal_sequence_exactly_once() {
    let task = common::hopeless_slide();
    let all = common::legal_sequences(&task);
    assert!(all.len() > 5 && all.len() < 200, "{} sequences", all.len());
    let settings = MctsSettings {
        budget: 1000,
        prune_failed_modes: false,
        ..MctsSettings::default()
    };
    let o = plan(&task, &Uniform, &settings);
    assert_eq!(o.status, SearchStatus::NoLegalSequence);
    let distinct: HashSet<&Vec<Mode>> = o.evaluated.iter().map(|e| &e.sequence.modes).collect();
    assert_eq!(
        distinct.len(),
        o.evaluated.len(),
        "a sequence was evaluated twice"
    );
    assert_eq!(
        o.evaluations,
        all.len(),
        "every legal sequence once, then stop"
    );
    assert!(o.evaluated.iter().all(|e| e.reward == 0.0));
    assert!(o.plan.is_some_and(|p| !p.evaluation.feasible));
}

#[test]
fn modes_that_failed_a_test_end_a_hopeless_search_early() {
    let task = common::hopeless_slide();
    let all = common::legal_sequences(&task);
    let settings = MctsSettings {
        budget: 1000,
        ..MctsSettings::default()
    };
    let o = plan(&task, &Uniform, &settings);
    assert_eq!(o.status, SearchStatus::NoLegalSequence);
    assert!(o.stats.pruned > 0);
    assert!(
        o.evaluations < all.len(),
        "{} evaluations of {} legal sequences",
        o.evaluations,
        all.len()
    );
}

#[test]
fn the_budget_ends_a_hopeless_search() {
    let o = plan(
        &common::hopeless_slide(),
        &Uniform,
        &MctsSettings {
            budget: 4,
            prune_failed_modes: false,
            ..MctsSettings::default()
        },
    );
    assert_eq!(o.status, SearchStatus::BudgetExhausted);
    assert_eq!(o.evaluations, 4);
}

#[test]
fn a_lift_with_unreachable_regions_ends_with_no_legal_sequence() {
    // Both bases a metre up: no region is reachable, and lifting needs two contacts.
    let text = "[[fingers.base]]\nposition_m = [-0.0506, 0.0, 1.3]\n\
                [[fingers.base]]\nposition_m = [0.0506, 0.0, 1.3]\nyaw_deg = 180.0\n\
                [motion]\n[[motion.segment]]\nprimitive = \"L\"\n";
    let task = Scenario::load(&common::scenario_file("unreachable_lift", text))
        .unwrap()
        .problem;
    let o = plan(&task, &Uniform, &MctsSettings::default());
    assert_eq!(o.status, SearchStatus::NoLegalSequence);
    assert_eq!(o.evaluations, 0);
    assert!(o.plan.is_none());
    assert!(o.stats.expanded >= 1);
}

#[test]
fn the_same_seed_gives_the_same_search() {
    let task = common::primitive("L");
    for threads in [1, 2] {
        let s = MctsSettings {
            seed: 7,
            threads,
            ..MctsSettings::default()
        };
        let a = plan(&task, &Uniform, &s);
        let b = plan(&task, &Uniform, &s);
        // Everything but the wall times.
        let verdicts = |o: &SearchOutcome| -> Vec<_> {
            (o.evaluated.iter())
                .map(|e| {
                    (
                        e.sequence.clone(),
                        e.reward,
                        e.admm_status,
                        e.admm_iterations,
                    )
                })
                .collect()
        };
        assert_eq!(verdicts(&a), verdicts(&b), "threads = {threads}");
        assert_eq!(a.status, SearchStatus::Found);
        assert_eq!(
            a.plan.unwrap().sequence,
            b.plan.unwrap().sequence,
            "threads = {threads}"
        );
    }
}

#[test]
fn parallel_rounds_find_plans_too() {
    for name in ["S", "R"] {
        let o = plan(
            &common::primitive(name),
            &Uniform,
            &MctsSettings {
                threads: 2,
                ..MctsSettings::default()
            },
        );
        assert_eq!(o.status, SearchStatus::Found, "{name}");
        let distinct: HashSet<_> = o
            .evaluated
            .iter()
            .map(|e| e.sequence.modes.clone())
            .collect();
        assert_eq!(distinct.len(), o.evaluated.len(), "{name}");
    }
}

#[test]
fn ik_is_solved_once_per_task() {
    let task = common::primitive("SC");
    let first = plan(&task, &Uniform, &MctsSettings::default());
    let second = plan(
        &task,
        &Uniform,
        &MctsSettings {
            seed: 3,
            ..MctsSettings::default()
        },
    );
    // The table is built on the first search and kept: the second search spends no IK time
    // and sees the very same table.
    assert!(first.times.ik > 0.0);
    assert!(
        second.times.ik < first.times.ik / 10.0,
        "{} vs {}",
        second.times.ik,
        first.times.ik
    );
    assert!(std::ptr::eq(task.reachability(), task.reachability()));
}

/// A guide that prefers modes whose regions sum higher: prior ∝ 1 + Σ regions, value 0.
struct PreferHigh;

impl PolicyValue for PreferHigh {
    fn guide(&self, input: &PolicyInput) -> Guidance {
        let w: Vec<f64> = input
            .legal
            .iter()
            .map(|m| 1.0 + m.iter().sum::<usize>() as f64)
            .collect();
        let total: f64 = w.iter().sum();
        Guidance {
            prior: w.iter().map(|x| x / total).collect(),
            value: 0.0,
        }
    }

    fn name(&self) -> &str {
        "prefer-high"
    }
}

#[test]
fn the_first_rollout_takes_the_likeliest_action_at_every_step() {
    // Nothing is feasible, so the search goes on past its first rollout.
    let task = common::hopeless_slide();
    let rules = ModeRules::new(&task.task, task.reachability());
    // The likeliest completion by hand: at every step the legal mode with the largest region
    // sum, the earliest of the tied ones.
    let mut likeliest: Vec<Mode> = Vec::new();
    while likeliest.len() < rules.depth() {
        let legal = rules.legal(&likeliest);
        let best = legal
            .iter()
            .map(|&a| rules.modes[a].iter().sum::<usize>())
            .max()
            .unwrap();
        let ties: Vec<usize> = legal
            .into_iter()
            .filter(|&a| rules.modes[a].iter().sum::<usize>() == best)
            .collect();
        assert_eq!(ties.len(), 1, "the test needs one likeliest mode per step");
        likeliest.push(rules.modes[ties[0]].clone());
    }
    let first = |greedy_rollouts: usize, seed: u64| {
        let s = MctsSettings {
            budget: 3,
            seed,
            greedy_rollouts,
            // Its modes fail the ADMM's tests: tested ahead, none would be evaluated.
            test_modes_ahead: false,
            ..MctsSettings::default()
        };
        let o = plan(&task, &PreferHigh, &s);
        assert_eq!(o.evaluations, 3);
        o.evaluated[0].sequence.modes.clone()
    };
    for seed in 0..4 {
        assert_eq!(first(1, seed), likeliest, "seed {seed}");
    }
    // Drawn from the prior instead, the first rollout wanders off the likeliest path.
    let drawn = (0..16).filter(|&seed| first(0, seed) != likeliest).count();
    // (14 of 16 with this guide; greedy rollouts would leave it in none.)
    assert!(
        drawn >= 8,
        "only {drawn} of 16 drawn rollouts left the likeliest path"
    );
}

#[test]
fn pruning_by_failed_mode_tests_never_loses_a_feasible_sequence() {
    // Every legal sequence of a slide scored one by one, then a pruned search run to the end:
    // it must find every feasible one of them.
    let task = common::primitive("S");
    let all = common::legal_sequences(&task);
    assert!(all.len() < 2000, "{} sequences", all.len());
    let feasible: HashSet<Vec<Mode>> = all
        .iter()
        .filter(|m| {
            let seq = ContactSequence {
                modes: (*m).clone(),
            };
            score_sequence(&task, &seq).unwrap().evaluation.feasible
        })
        .cloned()
        .collect();
    assert!(
        !feasible.is_empty() && feasible.len() < all.len(),
        "{} of {} feasible",
        feasible.len(),
        all.len()
    );
    let settings = MctsSettings {
        budget: all.len(),
        ..MctsSettings::default()
    };
    let fresh = common::primitive("S");
    let mut search = Search::new(&fresh, &Uniform, settings);
    while search.next_feasible().is_some() {}
    let o = search.outcome();
    assert!(o.stats.pruned > 0, "nothing was pruned");
    let found: HashSet<Vec<Mode>> = o
        .evaluated
        .iter()
        .filter(|e| e.feasible)
        .map(|e| e.sequence.modes.clone())
        .collect();
    assert_eq!(
        found,
        feasible,
        "{} of {} legal sequences evaluated",
        o.evaluations,
        all.len()
    );
}
