//! The staged search: a long motion planned a few segments at a time gives plans of the whole
//! motion (checked by evaluating them again on the whole task), one stage is the plain search,
//! the stages share one budget, and a prefix is only searched when it extends to a complete
//! legal sequence (checked against a backward recursion over the rules).

use dexplan::learn::tasks::{BASE_SCENARIO, SC_ONLY, TEST_SEED_BASE, composite_task};
use dexplan::plan::Problem;
use dexplan::plan::mcts::{MctsSettings, Search, SearchStatus};
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::plan::policy::Uniform;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::plan::stages::{plan, stage_horizons};
use std::collections::HashMap;
use std::path::Path;

fn sc_composite(segments: usize, seed: u64) -> Problem {
    composite_task(Path::new(BASE_SCENARIO), SC_ONLY, segments, seed).unwrap()
}

fn staged(k: usize, budget: usize) -> MctsSettings {
    MctsSettings {
        budget,
        stage_segments: k,
        ..MctsSettings::default()
    }
}

#[test]
fn stages_end_at_segment_ends() {
    let p = sc_composite(3, TEST_SEED_BASE + 3000);
    // 48 steps per segment, 8 per mode: 6 planning steps per segment.
    assert_eq!(stage_horizons(&p.task, 1), vec![6, 12, 18]);
    assert_eq!(stage_horizons(&p.task, 2), vec![12, 18]);
    assert_eq!(stage_horizons(&p.task, 3), vec![18]);
    assert_eq!(stage_horizons(&p.task, 0), vec![18]);
}

#[test]
fn a_staged_search_plans_the_whole_motion() {
    let p = sc_composite(3, TEST_SEED_BASE + 3000);
    let depth = p.task.trajectory.modes();
    let o = plan(&p, &Uniform, &staged(1, 50));
    assert_eq!(o.status, SearchStatus::Found, "{:?}", o.evaluated);
    assert!(o.evaluations <= 50);
    // The first evaluations are of the first stage: six planning steps.
    assert_eq!(o.evaluated[0].sequence.modes.len(), 6);
    let plan = o.plan.unwrap();
    assert_eq!(plan.steps.len(), p.task.trajectory.len());
    assert_eq!(plan.sequence.len(), depth);
    // Legal as a whole: every mode among the legal actions after the ones before it.
    let rules = ModeRules::new(&p.task, p.reachability());
    for n in 0..depth {
        let legal: Vec<&Mode> = rules
            .legal(&plan.sequence[..n])
            .into_iter()
            .map(|a| &rules.modes[a])
            .collect();
        assert!(legal.contains(&&plan.sequence[n]), "mode {n} is not legal");
    }
    // Feasible on the whole task when evaluated again from scratch.
    let again = score_sequence(
        &p,
        &ContactSequence {
            modes: plan.sequence.clone(),
        },
    )
    .unwrap();
    assert!(again.evaluation.feasible);
    assert!((again.evaluation.distance - plan.evaluation.distance).abs() < 1e-9);
}

#[test]
fn one_stage_is_the_plain_search() {
    let p = sc_composite(2, TEST_SEED_BASE + 2000);
    let plain = Search::new(&p, &Uniform, staged(0, 20)).run();
    for k in [0, 2, 5] {
        let o = plan(&p, &Uniform, &staged(k, 20));
        assert_eq!(o.status, plain.status);
        let seqs = |o: &dexplan::plan::mcts::SearchOutcome| -> Vec<Vec<Mode>> {
            o.evaluated
                .iter()
                .map(|e| e.sequence.modes.clone())
                .collect()
        };
        assert_eq!(seqs(&o), seqs(&plain), "stage_segments = {k}");
    }
}

#[test]
fn the_stages_share_one_budget() {
    for budget in [1, 3] {
        let p = sc_composite(4, TEST_SEED_BASE + 4000);
        let o = plan(&p, &Uniform, &staged(1, budget));
        assert!(o.evaluations <= budget, "{} > {budget}", o.evaluations);
        if o.status != SearchStatus::Found {
            assert_eq!(o.status, SearchStatus::BudgetExhausted);
            assert_eq!(o.evaluations, budget);
        }
    }
}

/// Whether mode `a` at planning step `n` leads to a complete sequence, by recursion from the
/// end over the rules' legal actions (which read only the number of modes and the last one).
fn extends(
    rules: &ModeRules,
    n: usize,
    a: usize,
    memo: &mut HashMap<(usize, usize), bool>,
) -> bool {
    if n + 1 == rules.depth() {
        return true;
    }
    if let Some(&v) = memo.get(&(n, a)) {
        return v;
    }
    let chosen = vec![rules.modes[a].clone(); n + 1];
    let v = rules
        .legal(&chosen)
        .into_iter()
        .any(|b| extends(rules, n + 1, b, memo));
    memo.insert((n, a), v);
    v
}

#[test]
fn a_prefix_completes_as_a_backward_recursion_says() {
    // Mixed composites wander out of the fingers' reach: find one where some prefixes
    // complete and some do not, and compare on every (step, mode) a prefix can end in.
    let mix = &dexplan::motion::Primitive::ALL;
    let (mut yes, mut no) = (0, 0);
    for seed in 0..12 {
        let p = composite_task(Path::new(BASE_SCENARIO), mix, 3, TEST_SEED_BASE + seed).unwrap();
        let rules = ModeRules::new(&p.task, p.reachability());
        let mut memo = HashMap::new();
        for n in 0..rules.depth() {
            for a in 0..rules.modes.len() {
                let chosen = vec![rules.modes[a].clone(); n + 1];
                // Only modes legal at step n (after themselves: no change is always allowed).
                if !rules.legal(&chosen[..n]).contains(&a) {
                    continue;
                }
                let expected = extends(&rules, n, a, &mut memo);
                assert_eq!(
                    rules.completes(&chosen),
                    expected,
                    "seed {seed}, step {n}, mode {a}"
                );
                match expected {
                    true => yes += 1,
                    false => no += 1,
                }
            }
        }
    }
    assert!(yes > 0 && no > 0, "{yes} prefixes complete, {no} do not");
}
