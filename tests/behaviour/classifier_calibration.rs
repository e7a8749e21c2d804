//! `calibrate` measures the shipped model's classifier on freshly collected tasks of two
//! lengths: one group per length, whose sample counts and positive shares match the data file
//! counted here, and whose scores match those recomputed here from the classifier's
//! probabilities (Brier score, gate accuracy); a dataset of another hand is refused, naming
//! the file and the field. With completion labels, each label agrees with what is known
//! independently of the completion search: a state the data call positive is feasible, a
//! completion found is feasible when the ADMM scores it again and begins with the state, a
//! state called infeasible has no positive sample below it in the data; and the report's
//! counts are those labels.

use crate::common;

use dexplan::commands::learning::{CalibrateCommand, calibrate};
use dexplan::learn::completion::{CompletionSettings, Label, label_states};
use dexplan::learn::features::ActionSpace;
use dexplan::learn::tasks::composite_task;
use dexplan::learn::{Dataset, Learned, Model};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

#[test]
fn calibration_counts_and_scores_each_length() {
    let dir = common::temp_dir("calibration");
    let data = common::collected(&dir, [2, 1, 2, 6], 9100);
    let model_file = common::repo("assets/models/sc96.json");
    let report = dir.join("calibration.md");
    let measured = calibrate(&CalibrateCommand {
        model: model_file.clone(),
        data: vec![data.clone()],
        completion: None,
        out: Some(report.clone()),
        labels_out: None,
        command: "test".into(),
    })
    .unwrap()
    .tree;
    let dataset = Dataset::load(&data).unwrap();
    let model = Learned::new(Model::load(&model_file).unwrap(), "m").unwrap();
    let gate = model.model().info.gate;
    let steps: Vec<usize> = measured.groups.iter().map(|g| g.steps).collect();
    assert_eq!(steps, vec![48, 96]);
    for g in &measured.groups {
        let samples: Vec<_> = (dataset.tasks.iter())
            .filter(|t| t.steps == g.steps)
            .flat_map(|t| &t.samples)
            .collect();
        assert_eq!(g.scores.samples, samples.len());
        let positives = samples.iter().filter(|s| s.reward > 0.0).count();
        let share = positives as f64 / samples.len() as f64;
        assert!((g.scores.positive_share - share).abs() < 1e-12);
        let probability =
            |s: &&dexplan::learn::Sample| model.feasibility(&s.modes, &s.goal, &s.legal);
        let brier = samples
            .iter()
            .map(|s| (probability(s) - f64::from(u8::from(s.reward > 0.0))).powi(2))
            .sum::<f64>()
            / samples.len() as f64;
        assert!(
            (g.scores.brier - brier).abs() < 1e-9,
            "{} vs {brier}",
            g.scores.brier
        );
        let (mut tp, mut tn) = (0, 0);
        for s in &samples {
            let called = probability(s) > gate;
            tp += usize::from(called && s.reward > 0.0);
            tn += usize::from(!called && s.reward <= 0.0);
        }
        let negatives = samples.len() - positives;
        let rate = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        let balanced = 0.5 * (rate(tp, positives) + rate(tn, negatives));
        assert!((g.scores.gate_balanced_accuracy - balanced).abs() < 1e-12);
    }
    let binned: usize = measured.bins.iter().map(|b| b.samples).sum();
    assert_eq!(binned, measured.all.samples);
    let text = std::fs::read_to_string(&report).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.contains("held.jsonl |")).count(),
        2
    );

    // The same data claiming a three-finger hand: refused, naming the file and the field.
    let other = dir.join("other.jsonl");
    let edited: Vec<String> = std::fs::read_to_string(&data)
        .unwrap()
        .lines()
        .enumerate()
        .map(|(i, l)| match i {
            0 => l.to_string(),
            _ => l.replacen("\"fingers\":2", "\"fingers\":3", 1),
        })
        .collect();
    std::fs::write(&other, edited.join("\n") + "\n").unwrap();
    let refused = calibrate(&CalibrateCommand {
        model: model_file,
        data: vec![other],
        completion: None,
        out: None,
        labels_out: None,
        command: "test".into(),
    });
    let message = refused.unwrap_err().to_string();
    assert!(
        message.contains("other.jsonl") && message.contains("fingers"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn completion_labels_agree_with_what_is_known_without_them() {
    let dir = common::temp_dir("completion-labels");
    // One T = 192 task and 3 evaluations: of the states its tree expands, some have a
    // feasible completion that no evaluation went through.
    let data = common::collected(&dir, [1, 4, 4, 3], 7002);
    let model_file = common::repo("assets/models/sc96.json");
    let model = Learned::new(Model::load(&model_file).unwrap(), "m").unwrap();
    let dataset = Dataset::load(&data).unwrap();
    let settings = CompletionSettings {
        states_per_task: 8,
        budget: 12,
        seed: 1,
        workers: 2,
    };
    let labelled = label_states(
        &model,
        std::slice::from_ref(&dataset),
        &settings,
        &mut |_| {},
    )
    .unwrap();
    let drawn: usize = (dataset.tasks.iter()).map(|t| t.samples.len().min(8)).sum();
    assert_eq!(labelled.len(), drawn);
    let space = ActionSpace::new(2, 5);
    let collected = &dataset.settings;
    let mut checked = [0; 3];
    for l in &labelled {
        let task = (dataset.tasks.iter())
            .find(|t| collected.seed + t.index as u64 == l.motion)
            .unwrap();
        let sample = (task.samples.iter()).find(|s| s.modes == l.modes).unwrap();
        assert_eq!(l.tree_positive, sample.positive());
        let logit = model.feasibility_logit(&sample.modes, &sample.goal, &sample.legal);
        assert_eq!(l.logit, logit);
        match l.label {
            Label::Feasible if l.tree_positive => {
                assert_eq!((l.evaluations, &l.completion), (0, &None));
                checked[0] += 1;
            }
            Label::Feasible => {
                let found = l.completion.as_ref().expect("a found completion");
                assert_eq!(&found[..l.modes.len()], l.modes.as_slice());
                let problem = composite_task(
                    &collected.scenario,
                    collected.mix(),
                    collected.segments_of(task.index),
                    l.motion,
                )
                .unwrap();
                assert_eq!(found.len(), problem.task.trajectory.modes());
                let modes = found.iter().map(|&a| space.modes[a as usize].clone());
                let sequence = ContactSequence {
                    modes: modes.collect(),
                };
                let plan = score_sequence(&problem, &sequence).unwrap();
                assert!(plan.evaluation.feasible, "{found:?}");
                checked[1] += 1;
            }
            Label::Infeasible => {
                let below = (task.samples.iter())
                    .filter(|s| s.positive() && s.modes.starts_with(&l.modes))
                    .count();
                assert_eq!(below, 0, "{:?} has positive samples below it", l.modes);
                assert!(l.evaluations <= settings.budget);
                checked[2] += 1;
            }
            Label::Unknown => assert_eq!(l.evaluations, settings.budget),
        }
    }
    assert!(checked[0] > 0 && checked[1] > 0, "{checked:?}");

    // Through `calibrate`: the groups count those labels (the same draw and searches).
    let report = dir.join("calibration.md");
    let measured = calibrate(&CalibrateCommand {
        model: model_file,
        data: vec![data],
        completion: Some(settings),
        out: Some(report.clone()),
        labels_out: Some(dir.join("labels.jsonl")),
        command: "test".into(),
    })
    .unwrap();
    let c = measured.completion.unwrap();
    let steps: Vec<usize> = c.groups.iter().map(|g| g.steps).collect();
    assert_eq!(steps, vec![192, 0]);
    for g in &c.groups {
        let of = |label: Label| {
            (labelled.iter())
                .filter(|l| l.label == label && (g.steps == 0 || l.steps == g.steps))
                .count()
        };
        assert_eq!(
            g.labels,
            [
                of(Label::Feasible),
                of(Label::Infeasible),
                of(Label::Unknown)
            ]
        );
        assert_eq!(g.raw.samples, g.labels[0] + g.labels[1]);
    }
    assert_eq!(c.labelled, labelled);
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("## Against completion labels"), "{text}");
    let lines = std::fs::read_to_string(dir.join("labels.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), labelled.len());
    std::fs::remove_dir_all(&dir).ok();
}
