//! What a failed rollout leaves in the tree: with `value_kept_on_failure = κ` a new leaf whose
//! rollout completes an infeasible sequence is valued κ·value. At κ = 0 a guide's value no
//! longer steers a search in which everything fails (it searches as the untrained one), and
//! at κ = 1 a subtree the guide rates highly keeps the search below it.

use crate::common;

use dexplan::plan::mcts::{MctsSettings, SearchOutcome, SearchStatus};
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::plan::policy::{Guidance, PolicyInput, PolicyValue, Uniform};
use dexplan::plan::stages::plan;

/// Uniform prior; value 0.9 on every state whose first mode is `favoured`, else 0.
struct Favours {
    favoured: Mode,
}

impl PolicyValue for Favours {
    fn guide(&self, input: &PolicyInput) -> Guidance {
        let k = input.legal.len().max(1) as f64;
        let value = match input.chosen.first() {
            Some(m) if *m == self.favoured => 0.9,
            _ => 0.0,
        };
        Guidance {
            prior: vec![1.0 / k; input.legal.len()],
            value,
        }
    }

    fn name(&self) -> &str {
        "favours"
    }
}

fn settings(kept: f64) -> MctsSettings {
    // Every mode goes to the ADMM, so the hopeless slide has many sequences to fail.
    MctsSettings {
        budget: 12,
        prune_failed_modes: false,
        test_modes_ahead: false,
        value_kept_on_failure: kept,
        ..MctsSettings::default()
    }
}

fn sequences(o: &SearchOutcome) -> Vec<Vec<Mode>> {
    o.evaluated
        .iter()
        .map(|e| e.sequence.modes.clone())
        .collect()
}

#[test]
fn a_failed_rollout_at_zero_keeps_nothing_of_the_value() {
    let problem = common::hopeless_slide();
    let untrained = plan(&problem, &Uniform, &settings(1.0));
    assert_eq!(untrained.status, SearchStatus::BudgetExhausted);
    // The untrained value is 0: κ changes nothing.
    assert_eq!(
        sequences(&plan(&problem, &Uniform, &settings(0.0))),
        sequences(&untrained)
    );
    // The first modes in the order the untrained search tried them: favour the last one.
    let firsts: Vec<Mode> = untrained
        .evaluated
        .iter()
        .map(|e| e.sequence.modes[0].clone())
        .fold(Vec::new(), |mut v, m| {
            if !v.contains(&m) {
                v.push(m);
            }
            v
        });
    assert!(firsts.len() >= 2, "{firsts:?}");
    let guide = Favours {
        favoured: firsts[firsts.len() - 1].clone(),
    };
    let forgets = plan(&problem, &guide, &settings(0.0));
    assert_eq!(sequences(&forgets), sequences(&untrained));
    // At κ = 1 the first failure below the favoured mode backs up 0.9 to it, against
    // siblings whose failures back up 0 and whose exploration term is at most
    // 0.5·P·√N/(1 + N_child) ≤ 0.5·(1/4)·√12 < 0.9 (P ≤ 1/4 for four or more legal first modes,
    // N ≤ 12 the budget): the next evaluation is below it too. The untrained order goes
    // elsewhere next.
    let rules = ModeRules::new(&problem.task, problem.reachability());
    let legal_first = rules.allowed[0].iter().filter(|&&a| a).count();
    assert!(legal_first >= 4, "{legal_first} legal first modes");
    let keeps = plan(&problem, &guide, &settings(1.0));
    let below = |o: &SearchOutcome| -> Vec<bool> {
        (o.evaluated.iter())
            .map(|e| e.sequence.modes[0] == guide.favoured)
            .collect()
    };
    let next_after_first = |o: &SearchOutcome| {
        let b = below(o);
        let i = b
            .iter()
            .position(|&x| x)
            .expect("reaches the favoured mode");
        b.get(i + 1).copied()
    };
    assert_eq!(next_after_first(&untrained), Some(false));
    assert_eq!(next_after_first(&keeps), Some(true));
    assert_eq!(keeps.evaluations, 12);
}
