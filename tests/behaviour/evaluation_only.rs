//! A search that leaves its feasible plans unfinished (`Search::evaluation_only`, as self-play
//! and completion labelling run it) is the same search: finishing a plan (rolled tips, grip
//! forces) changes no reward, so the same sequences are evaluated in the same order with the
//! same rewards, ADMM statuses and iterations, and the tree is the same node for node. Checked
//! on a training-mode search run to its budget against the same search finishing every plan,
//! and on the rotating primitive's plan, whose finished finger forces differ from the solved
//! ones while its evaluation does not.

use crate::common;

use dexplan::plan::mcts::{EvaluatedSequence, Exploration, MctsSettings, NodeRecord, Search};
use dexplan::plan::policy::Uniform;
use dexplan::plan::score::{Finish, score_with_memory};
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Scenario;

/// What an evaluation decides, without its wall times.
fn decided(e: &EvaluatedSequence) -> impl PartialEq + std::fmt::Debug {
    (
        e.sequence.clone(),
        e.reward,
        e.feasible,
        e.admm_status,
        e.admm_iterations,
        e.diverged_at_step,
    )
}

#[test]
fn an_unfinished_search_evaluates_and_grows_the_same_tree() {
    let text = "[motion]\n[motion.random]\nprimitive = \"SC\"\ncount = 2\nseed = 11\n";
    let problem = Scenario::load(&common::scenario_file("evaluation-only", text))
        .unwrap()
        .problem;
    let run = |unfinished: bool| -> (Vec<EvaluatedSequence>, Vec<NodeRecord>) {
        let settings = MctsSettings {
            budget: 24,
            ..problem.settings().mcts.clone()
        };
        let mut search = Search::new(&problem, &Uniform, settings)
            .with_exploration(Exploration::Softmax { temperature: 0.1 });
        if unfinished {
            search = search.evaluation_only();
        }
        while search.next_feasible().is_some() {}
        (search.outcome().evaluated, search.expanded_nodes())
    };
    let (full, full_tree) = run(false);
    let (bare, bare_tree) = run(true);
    assert!(full.iter().filter(|e| e.feasible).count() >= 2);
    assert_eq!(full.len(), bare.len());
    for (a, b) in full.iter().zip(&bare) {
        assert_eq!(decided(a), decided(b));
    }
    assert_eq!(full_tree, bare_tree);
}

#[test]
fn an_unfinished_plan_has_the_same_evaluation_and_the_solved_forces() {
    let problem = common::primitive("R");
    assert!(problem.settings().admm.grip_utilisation < 1.0);
    let seq = ContactSequence::parse("1,0 1,2 1,2 1,2 1,2 1,2", 2).unwrap();
    let memory = problem.admm_memory();
    let full = score_with_memory(&problem, &seq, memory, Finish::Full).unwrap();
    let bare = score_with_memory(&problem, &seq, memory, Finish::EvaluationOnly).unwrap();
    let (a, b) = (&full.evaluation, &bare.evaluation);
    assert!(a.feasible);
    assert_eq!(
        (a.reward, a.distance, a.admm_status, a.admm_iterations),
        (b.reward, b.distance, b.admm_status, b.admm_iterations)
    );
    let forces = |p: &dexplan::plan::plan_file::ContactPlan| -> Vec<[f64; 3]> {
        (p.steps.iter())
            .flat_map(|s| s.fingers.iter().map(|f| f.force_world))
            .collect()
    };
    // The grip adds internal forces where both fingers touch: the finished forces differ.
    assert_ne!(forces(&full), forces(&bare));
}
