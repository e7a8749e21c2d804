//! Rollouts spread away from blamed modes (`rollout_novelty`): under a peaked prior, the
//! evaluation after a failure reuses less often the modes it chose at the planning steps whose
//! look-ahead saw where it left the motion (or, where the rules forced every mode there, at the
//! choice before them).

use crate::common;
use dexplan::plan::Problem;
use dexplan::plan::mcts::{EvaluatedSequence, MctsSettings, Search};
use dexplan::plan::modes::ModeRules;
use dexplan::plan::policy::{Guidance, PolicyInput, PolicyValue};
use dexplan::scenario::Scenario;

/// A guide whose prior halves from one legal action to the next: most rollouts take the first
/// legal modes, as a confident learned prior does.
struct Peaked;

impl PolicyValue for Peaked {
    fn guide(&self, input: &PolicyInput) -> Guidance {
        let weights: Vec<f64> = (0..input.legal.len())
            .map(|i| 0.5f64.powi(i as i32))
            .collect();
        let total: f64 = weights.iter().sum();
        Guidance {
            prior: weights.iter().map(|w| w / total).collect(),
            value: 0.0,
        }
    }

    fn name(&self) -> &str {
        "peaked"
    }
}

/// A random mixed composite of `count` segments.
fn composite(count: usize, seed: u64) -> Problem {
    let text = format!(
        "[motion]\n[motion.random]\nprimitives = [\"S\", \"SC\", \"R\", \"L\", \"P\"]\ncount = {count}\nseed = {seed}\n"
    );
    Scenario::load(&common::scenario_file("novelty", &text))
        .unwrap()
        .problem
}

/// The planning steps blamed for a failure that left the motion at step t: of the steps
/// n ≤ (t − 1) / d whose look-ahead nd + h reaches step t − 1, those where the rules left a
/// choice (more than one legal mode after the modes before); where they left none, the last
/// step before with a choice. Also whether it came to that fallback.
fn blamed_steps(
    e: &EvaluatedSequence,
    rules: &ModeRules,
    d: usize,
    h: usize,
) -> Option<(Vec<usize>, bool)> {
    if e.feasible {
        return None;
    }
    let t = e.diverged_at_step?;
    let last = (t - 1) / d;
    let first = (0..=last).find(|&n| n * d + h >= t - 1).unwrap_or(last);
    let modes = &e.sequence.modes;
    let choice = |n: &usize| rules.legal(&modes[..*n]).len() > 1;
    let within: Vec<usize> = (first..=last).filter(choice).collect();
    match within.is_empty() {
        false => Some((within, false)),
        true => Some(((0..first).rev().find(choice).into_iter().collect(), true)),
    }
}

/// Of the blamed (step, mode) pairs of every failure, how many the next evaluation has too (the
/// search run on to the end of `budget`), of how many; and how many failures were blamed on a
/// choice before their look-ahead.
fn reuse(problem: &Problem, novelty: bool, budget: usize) -> (usize, usize, usize) {
    let settings = MctsSettings {
        budget,
        rollout_novelty: novelty,
        ..MctsSettings::default()
    };
    let (d, h) = (
        problem.task.trajectory.timing.mode_steps,
        settings.goal_horizon,
    );
    let mut search = Search::new(problem, &Peaked, settings);
    while search.next_feasible().is_some() {}
    let evaluated = search.outcome().evaluated;
    let (mut same, mut pairs, mut before) = (0, 0, 0);
    for (i, e) in evaluated.iter().enumerate() {
        let Some((steps, fallback)) = blamed_steps(e, search.rules(), d, h) else {
            continue;
        };
        before += usize::from(fallback);
        if let Some(later) = evaluated.get(i + 1) {
            for n in steps {
                pairs += 1;
                same += usize::from(later.sequence.modes[n] == e.sequence.modes[n]);
            }
        }
    }
    (same, pairs, before)
}

#[test]
fn the_next_rollout_reuses_a_failures_blamed_modes_less_often() {
    // Summed over a few mixed composites where the peaked prior fails: per task the searches
    // part ways after the first failure, so one task's share can move either way.
    let (mut on, mut off, mut before) = ((0, 0), (0, 0), 0);
    for seed in [1004513, 1004018, 1004002, 1004010] {
        let problem = composite(4, seed);
        let (same, pairs, _) = reuse(&problem, false, 12);
        off = (off.0 + same, off.1 + pairs);
        let (same, pairs, fallback) = reuse(&problem, true, 12);
        on = (on.0 + same, on.1 + pairs);
        before += fallback;
        eprintln!("{seed}: off {off:?}, on {on:?}, blamed before the look-ahead {before}");
    }
    assert!(off.1 > 0 && on.1 > 0, "no failure to blame");
    // Some failures come after a stretch of forced modes (1004010's last segment).
    assert!(
        before > 0,
        "no failure was blamed on a choice before its look-ahead"
    );
    let share = |(same, pairs): (usize, usize)| same as f64 / pairs as f64;
    assert!(
        share(on) < share(off),
        "blamed modes reused {:.3} with novelty, {:.3} without",
        share(on),
        share(off)
    );
}
