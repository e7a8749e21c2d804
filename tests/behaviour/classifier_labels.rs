//! `train-classifier`: a model's classifier trained on from its weights on completion labels
//! (written by `calibrate --labels-out`). The policy-value network, goal reading and
//! normalisation are the start's to the bit; the model records the labels it was trained on
//! (the known ones, counted here from the file) and its gate is a probability from 0.5 on; it
//! loads as a guide. A labels file with a line that is not a state, or a state out of range, is
//! refused, naming the file, the line and the field.

use crate::common;

use dexplan::commands::learning::{
    CalibrateCommand, TrainClassifierCommand, calibrate, train_classifier,
};
use dexplan::learn::completion::{CompletionSettings, Label, read_labels};
use dexplan::learn::{Model, TrainSettings};

#[test]
fn a_classifier_trained_on_completion_labels_keeps_the_rest_of_its_model() {
    let dir = common::temp_dir("classifier-labels");
    // Two tasks (T = 96, 144) collected with 4 evaluations: labels of both kinds.
    let data = common::collected(&dir, [2, 2, 3, 4], 9100);
    let start_file = common::repo("assets/models/sc96.json");
    let labels = dir.join("labels.jsonl");
    calibrate(&CalibrateCommand {
        model: start_file.clone(),
        data: vec![data],
        completion: Some(CompletionSettings {
            states_per_task: 12,
            budget: 8,
            seed: 0,
            workers: 2,
        }),
        out: None,
        labels_out: Some(labels.clone()),
        command: "test".into(),
    })
    .unwrap();
    let read = read_labels(&labels).unwrap();
    let known = read.iter().filter(|l| l.label != Label::Unknown).count();
    let feasible = read.iter().filter(|l| l.label == Label::Feasible).count();
    assert!(feasible > 0 && feasible < known, "{feasible} of {known}");

    let out = dir.join("relabelled.json");
    let settings = TrainSettings {
        epochs: 3,
        patience: 3,
        validation: 0.5,
        ..TrainSettings::default()
    };
    let report = train_classifier(
        &TrainClassifierCommand {
            start: start_file.clone(),
            labels: vec![labels.clone()],
            data: Vec::new(),
            out: out.clone(),
            settings,
        },
        &mut |_| {},
    )
    .unwrap();
    let start = Model::load(&start_file).unwrap();
    let model = Model::load(&out).unwrap();
    assert_eq!(model.info, report.model.info);
    assert_eq!(
        model.policy_value.store().unwrap(),
        start.policy_value.store().unwrap()
    );
    let (i, s) = (&model.info, &start.info);
    assert_eq!(
        (&i.training, &i.data, &i.policy_value, &i.normalization),
        (&s.training, &s.data, &s.policy_value, &s.normalization)
    );
    let record = i.classifier_labels.as_ref().unwrap();
    assert_eq!((record.states, record.feasible), (known, feasible));
    assert_eq!(record.files, vec![labels.display().to_string()]);
    assert_eq!(
        i.classifier.samples + i.classifier.validation_samples,
        known
    );
    assert_eq!(record.validation_tasks, 1);
    assert!((0.5..=1.0).contains(&i.gate), "{}", i.gate);
    let problem = dexplan::learn::tasks::composite_task(
        &common::repo(dexplan::learn::tasks::BASE_SCENARIO),
        dexplan::learn::tasks::SC_ONLY,
        2,
        9100,
    )
    .unwrap();
    dexplan::learn::load_guide(&out, &[&problem]).unwrap();

    // A labels file whose second line is cut: refused, naming the file and the line.
    let bad = dir.join("bad.jsonl");
    let text = std::fs::read_to_string(&labels).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let cut = &lines[1][..lines[1].len() / 2];
    lines[1] = cut;
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let refused = train_classifier(
        &TrainClassifierCommand {
            start: start_file,
            labels: vec![bad.clone()],
            data: Vec::new(),
            out: dir.join("never.json"),
            settings: TrainSettings::default(),
        },
        &mut |_| {},
    );
    let message = refused.unwrap_err().to_string();
    assert!(
        message.contains("bad.jsonl") && message.contains('2'),
        "{message}"
    );
    assert!(!dir.join("never.json").exists());
    // A third line whose goal is out of range: refused, naming the line and the field.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut far: serde_json::Value = serde_json::from_str(&lines[2]).unwrap();
    far["goal"][4] = serde_json::json!(1e9);
    lines[2] = far.to_string();
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let message = read_labels(&bad).unwrap_err().to_string();
    assert!(
        message.contains("bad.jsonl") && message.contains('3') && message.contains("goal[4]"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
