//! A search out of budget says how many complete legal sequences it has neither evaluated nor
//! ruled out: the forward count of the rules matches a depth-first enumeration of them, and a
//! search given that many more evaluations settles (here, proves a hopeless slide infeasible)
//! within them, also when its budget ends with the last sequence left.

use crate::common;

use dexplan::plan::mcts::{MctsSettings, SearchStatus};
use dexplan::plan::modes::ModeRules;
use dexplan::plan::policy::Uniform;
use dexplan::plan::stages::plan;

#[test]
fn the_forward_count_matches_the_enumeration() {
    for problem in [
        common::hopeless_slide(),
        common::primitive("S"),
        common::primitive("R"),
        common::primitive("P"),
    ] {
        let rules = ModeRules::new(&problem.task, problem.reachability());
        let enumerated = common::legal_sequences(&problem).len();
        assert!(enumerated > 0);
        assert_eq!(rules.count_complete(|_, _| true), enumerated as f64);
        // A filter counts only the sequences it keeps: here those whose first mode is the
        // first allowed one.
        let first = (0..rules.modes.len())
            .find(|&a| rules.allowed[0][a])
            .unwrap();
        let kept = common::legal_sequences(&problem)
            .iter()
            .filter(|s| s[0] == rules.modes[first])
            .count();
        assert_eq!(
            rules.count_complete(|n, a| n > 0 || a == first),
            kept as f64
        );
    }
}

#[test]
fn the_sequences_left_are_enough_to_settle_the_search() {
    let problem = common::hopeless_slide();
    // Without the tests ahead every mode of the slide is tried by the ADMM itself.
    let settings = |budget| MctsSettings {
        budget,
        test_modes_ahead: false,
        ..MctsSettings::default()
    };
    let short = plan(&problem, &Uniform, &settings(2));
    assert_eq!(short.status, SearchStatus::BudgetExhausted);
    let left = short.sequences_left.expect("an unstaged search counts");
    assert!(left >= 1.0 && left.fract() == 0.0, "{left}");
    let legal = common::legal_sequences(&problem).len() as f64;
    assert!(left + 2.0 <= legal, "{left} left of {legal}");
    let settled = plan(&problem, &Uniform, &settings(2 + left as usize));
    assert_eq!(settled.status, SearchStatus::NoLegalSequence);
    assert!(settled.evaluations as f64 <= 2.0 + left);
    assert_eq!(settled.sequences_left, Some(0.0));
    // A budget of exactly the evaluations that settle it: the last one leaves nothing to
    // evaluate, which proves the slide infeasible, not merely out of budget.
    let exact = plan(&problem, &Uniform, &settings(settled.evaluations));
    assert_eq!(exact.status, SearchStatus::NoLegalSequence);
    assert_eq!(exact.evaluations, settled.evaluations);
}
