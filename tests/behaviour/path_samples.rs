//! `collect --paths`: besides the tree's nodes, a sample of every state on a feasible evaluated
//! sequence that the tree did not expand. The tree's samples are those of a collection without
//! it, in the same order; every added state is new, its parent is a sample, and each added state
//! completes, by the policy targets of the added states below it, into a sequence that the ADMM,
//! run again here, finds feasible with the sample's reward.

use crate::common;

use dexplan::learn::data::collect_task;
use dexplan::learn::features::ActionSpace;
use dexplan::learn::tasks::{BASE_SCENARIO, SC_ONLY, composite_task};
use dexplan::learn::{CollectSettings, Sample};
use dexplan::plan::policy::Uniform;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use std::collections::{HashMap, HashSet};

fn settings(paths: bool) -> CollectSettings {
    CollectSettings {
        scenario: common::repo(BASE_SCENARIO),
        tasks: 1,
        segments: 3,
        budget: 8,
        seed: 40,
        paths,
        ..CollectSettings::default()
    }
}

#[test]
fn feasible_sequences_add_their_unexpanded_states_with_true_labels() {
    let tree = collect_task(&settings(false), 0, &Uniform).unwrap();
    let with = collect_task(&settings(true), 0, &Uniform).unwrap();
    assert!(tree.feasible > 0, "the task needs a feasible sequence");
    assert_eq!(with.feasible, tree.feasible);
    let n = tree.samples.len();
    assert_eq!(
        &with.samples[..n],
        &tree.samples[..],
        "tree samples changed"
    );
    let added: &[Sample] = &with.samples[n..];
    assert!(
        !added.is_empty(),
        "a 3-segment task's tree is not 18 modes deep in 8 evaluations"
    );

    let depth = with.steps / 8;
    let tree_states: HashSet<&[u8]> = tree.samples.iter().map(|s| s.modes.as_slice()).collect();
    let mut states = tree_states.clone();
    for s in added {
        assert!(states.insert(&s.modes), "state {:?} sampled twice", s.modes);
        assert!((1..depth).contains(&s.modes.len()));
        assert!(s.positive() && s.value == 0.0);
        let hot: Vec<usize> = (0..s.policy.len())
            .filter(|&i| s.policy[i] == 1.0)
            .collect();
        assert_eq!(hot.len(), 1, "target not one-hot: {:?}", s.policy);
        assert_eq!(s.policy.iter().sum::<f32>(), 1.0);
    }
    for s in added {
        let parent = &s.modes[..s.modes.len() - 1];
        assert!(
            states.contains(parent),
            "parent of {:?} not a sample",
            s.modes
        );
    }

    // Each added state, completed by following the targets of the added states below it,
    // is the best feasible sequence through it: the ADMM, run again, finds it feasible with
    // the sample's reward.
    let problem = composite_task(&settings(true).scenario, SC_ONLY, 3, 40).unwrap();
    let space = ActionSpace::new(2, 5);
    let by_state: HashMap<&[u8], &Sample> = added.iter().map(|s| (s.modes.as_slice(), s)).collect();
    let target = |s: &Sample| s.legal[s.policy.iter().position(|&p| p == 1.0).unwrap()];
    let mut checked = 0;
    for s in added {
        let mut modes = s.modes.clone();
        while let Some(next) = by_state.get(modes.as_slice()) {
            assert_eq!(
                next.reward, s.reward,
                "the best sequence through {:?} changed",
                s.modes
            );
            modes.push(target(next));
        }
        if modes.len() < depth {
            continue; // reached a state the tree expanded
        }
        let modes = modes
            .iter()
            .map(|&a| space.modes[a as usize].clone())
            .collect();
        let plan = score_sequence(&problem, &ContactSequence { modes }).unwrap();
        assert!(plan.evaluation.feasible, "completion of {:?}", s.modes);
        let r = plan.evaluation.reward;
        assert!(
            (r - f64::from(s.reward)).abs() < 1e-4,
            "{r} vs {}",
            s.reward
        );
        checked += 1;
    }
    assert!(
        checked > added.len() / 2,
        "{checked} of {} completed",
        added.len()
    );
}
