//! What a search settles is a proof, and datasets keep it. A sample a collection marks
//! exhausted and not positive has no feasible completion: every legal completion of it,
//! enumerated here by the mode rules and scored one by one by the ADMM, is infeasible.
//! `train-classifier --data` trains
//! on exactly the settled states of a dataset (the positives and the exhausted ones), counted
//! here from the file; a dataset written before samples were marked is refused by it and by a
//! resumed collection, each naming the file and the field.

use crate::common;

use dexplan::commands::learning::{
    CollectCommand, TrainClassifierCommand, collect, train_classifier,
};
use dexplan::learn::completion::Label;
use dexplan::learn::features::ActionSpace;
use dexplan::learn::tasks::composite_task;
use dexplan::learn::{Dataset, TrainSettings};
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

/// Every complete legal sequence that begins with `prefix`, depth first; `None` when there
/// are more than `cap`.
fn completions(
    rules: &ModeRules,
    prefix: Vec<Mode>,
    depth: usize,
    cap: usize,
) -> Option<Vec<Vec<Mode>>> {
    let mut out = Vec::new();
    let mut stack = vec![prefix];
    while let Some(chosen) = stack.pop() {
        if chosen.len() == depth {
            out.push(chosen);
            if out.len() > cap {
                return None;
            }
            continue;
        }
        for a in rules.legal(&chosen) {
            let mut next = chosen.clone();
            next.push(rules.modes[a].clone());
            stack.push(next);
        }
    }
    Some(out)
}

#[test]
fn a_settled_state_without_a_feasible_sequence_has_no_feasible_completion() {
    let dir = common::temp_dir("settled-states");
    // Three SC tasks of 1–2 segments searched to 30 evaluations: deep states get settled.
    let data = common::collected(&dir, [3, 1, 2, 30], 9300);
    let set = Dataset::load(&data).unwrap();
    assert!(set.settled);
    let mut checked = 0;
    for task in &set.tasks {
        let s = &set.settings;
        let problem = composite_task(
            &s.scenario,
            s.mix(),
            s.segments_of(task.index),
            s.seed + task.index as u64,
        )
        .unwrap();
        let rules = ModeRules::new(&problem.task, problem.reachability());
        let space = ActionSpace::new(task.fingers, task.regions);
        let depth = problem.task.trajectory.modes();
        for sample in task
            .samples
            .iter()
            .filter(|s| s.label() == Label::Infeasible)
        {
            let prefix: Vec<Mode> = (sample.modes.iter())
                .map(|&m| space.modes[m as usize].clone())
                .collect();
            let Some(all) = completions(&rules, prefix, depth, 24) else {
                continue;
            };
            for modes in all {
                let plan = score_sequence(&problem, &ContactSequence { modes }).unwrap();
                assert!(!plan.evaluation.feasible, "{:?}", plan.sequence);
            }
            checked += 1;
        }
    }
    assert!(checked >= 3, "{checked} settled infeasible states checked");

    // train-classifier on the dataset: exactly its settled states.
    let settled = set
        .samples()
        .filter(|m| m.sample.label() != Label::Unknown)
        .count();
    let positives = set.samples().filter(|m| m.sample.positive()).count();
    assert!(
        positives > 0 && positives < settled,
        "{positives} of {settled}"
    );
    let command = |data: &std::path::Path, out: &str| TrainClassifierCommand {
        start: common::repo("assets/models/sc96.json"),
        labels: Vec::new(),
        data: vec![data.to_path_buf()],
        out: dir.join(out),
        settings: TrainSettings {
            epochs: 2,
            patience: 2,
            validation: 0.34,
            ..TrainSettings::default()
        },
    };
    let report = train_classifier(&command(&data, "m.json"), &mut |_| {}).unwrap();
    let record = report.model.info.classifier_labels.unwrap();
    assert_eq!((record.states, record.feasible), (settled, positives));
    assert_eq!(record.data, vec![data.display().to_string()]);
    assert!(record.files.is_empty());

    // The same file as an earlier version wrote it: no `settled` in its header.
    let text = std::fs::read_to_string(&data).unwrap();
    let (header, tasks) = text.split_once('\n').unwrap();
    let mut header: serde_json::Value = serde_json::from_str(header).unwrap();
    header.as_object_mut().unwrap().remove("settled");
    let old = dir.join("old.jsonl");
    std::fs::write(&old, format!("{header}\n{tasks}")).unwrap();
    let message = train_classifier(&command(&old, "never.json"), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("old.jsonl") && message.contains("settled"),
        "{message}"
    );
    assert!(!dir.join("never.json").exists());
    let resumed = collect(
        &CollectCommand {
            settings: set.settings.clone(),
            out: old.clone(),
            workers: 1,
            fresh: false,
        },
        &mut |_| {},
    );
    let message = resumed.unwrap_err().to_string();
    assert!(
        message.contains("old.jsonl") && message.contains("settled"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
