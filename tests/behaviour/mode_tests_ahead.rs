//! The ADMM's per-mode tests run on a mode alone (`admm::mode_passes`) against the ADMM run on
//! whole sequences through it, and the search that runs them before choosing a mode
//! (`test_modes_ahead`): it spends no evaluation on a sequence the ADMM rejects outright.

use crate::common;
use dexplan::plan::Problem;
use dexplan::plan::admm::{AdmmStatus, Memory, mode_passes};
use dexplan::plan::mcts::{MctsSettings, SearchOutcome, SearchStatus};
use dexplan::plan::policy::Uniform;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::plan::stages::plan;
use dexplan::scenario::Scenario;

/// A curved slide, then a straight one.
fn composite() -> Problem {
    let text = "[motion]\n[[motion.segment]]\nprimitive = \"SC\"\n\
                [[motion.segment]]\nprimitive = \"S\"\n";
    Scenario::load(&common::scenario_file("ahead_composite", text))
        .unwrap()
        .problem
}

/// Whether the ADMM rejected the sequence before any iteration (a mode's test failed).
fn rejected_outright(status: AdmmStatus, iterations: usize) -> bool {
    status == AdmmStatus::Infeasible && iterations == 0
}

#[test]
fn a_mode_failing_a_test_alone_is_one_the_admm_rejects_in_every_sequence() {
    // Each sampled legal sequence of the slide is scored by the ADMM on the problem (which
    // learns its own verdicts run by run); its modes are tested alone on a memory of their
    // own. A sequence with a failing mode must be infeasible, and a sequence the ADMM rejects
    // before any iteration must have one.
    let problem = common::primitive("S");
    let all = common::legal_sequences(&problem);
    let every = (all.len() / 150).max(1);
    let settings = problem.settings();
    let (memory, allowance) = (Memory::default(), settings.score.angle_allowance());
    let (mut failing, mut feasible, mut outright) = (0, 0, 0);
    for modes in all.iter().step_by(every) {
        let fails = (modes.iter().enumerate()).any(|(m, regions)| {
            !mode_passes(
                &problem.task,
                m,
                regions,
                &settings.admm,
                &memory,
                allowance,
            )
        });
        let seq = ContactSequence {
            modes: modes.clone(),
        };
        let e = score_sequence(&problem, &seq).unwrap().evaluation;
        let rejected = rejected_outright(e.admm_status, e.admm_iterations);
        assert!(
            !(fails && e.feasible),
            "{modes:?}: a failing mode, yet feasible"
        );
        assert!(
            !rejected || fails,
            "{modes:?}: rejected, yet every mode passes alone"
        );
        failing += usize::from(fails);
        feasible += usize::from(e.feasible);
        outright += usize::from(rejected);
    }
    let sampled = all.len().div_ceil(every);
    assert!(
        failing > 0 && outright > 0 && feasible > 0 && failing < sampled,
        "of {sampled}: {failing} with a failing mode, {outright} rejected, {feasible} feasible"
    );
}

#[test]
fn a_search_testing_modes_ahead_spends_no_evaluation_on_a_rejected_sequence() {
    let search = |problem: &Problem, ahead: bool| -> SearchOutcome {
        let settings = MctsSettings {
            budget: 40,
            test_modes_ahead: ahead,
            ..MctsSettings::default()
        };
        plan(problem, &Uniform, &settings)
    };
    let rejected = |o: &SearchOutcome| {
        (o.evaluated.iter())
            .filter(|e| rejected_outright(e.admm_status, e.admm_iterations))
            .count()
    };
    // A task with no feasible sequence (every legal one is evaluated or pruned), and one with.
    for (task, status) in [
        (
            common::hopeless_slide as fn() -> Problem,
            SearchStatus::NoLegalSequence,
        ),
        (composite, SearchStatus::Found),
    ] {
        let without = search(&task(), false);
        let with = search(&task(), true);
        assert!(
            rejected(&without) > 0,
            "without the tests ahead no evaluation was rejected outright ({} evaluations)",
            without.evaluations
        );
        assert_eq!(rejected(&with), 0, "{} evaluations", with.evaluations);
        assert!(with.stats.pruned > 0 && with.times.mode_tests > 0.0);
        assert!(with.evaluations < without.evaluations);
        assert_eq!((without.status, with.status), (status, status));
    }
}
