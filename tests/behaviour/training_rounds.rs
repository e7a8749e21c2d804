//! A later training round goes on from a model's weights: the motions that model held out stay
//! held out (its validation loss is the new training's epoch 0, whatever the new seed and the
//! data file's name), new files' motions are split
//! by the new seed, the model file records where it started, a round may keep the start's
//! classifier and gate and train the policy-value network alone (which then trains as it does
//! beside the classifier), and a start model of another hand or with its own data given in part
//! is refused naming the field.

use crate::common;

use dexplan::commands::learning::{CollectCommand, TrainCommand, collect, train as train_command};
use dexplan::learn::net::{NetConfig, NetKind};
use dexplan::learn::{
    CollectSettings, Dataset, EpochLog, LearnError, Model, Sample, StartModel, TaskRecord,
    TrainSettings, fine_tune, train,
};
use dexplan::scenario::file_digest;
use std::path::{Path, PathBuf};

/// Ten tasks of twelve states from motion seed `seed` on, about a third positive; every state
/// differs in goal, history and target.
fn toy(file: &str, seed: u64, fingers: usize) -> Dataset {
    let tasks = (0..10)
        .map(|t| TaskRecord {
            index: t,
            steps: 48,
            fingers,
            regions: 5,
            goal_horizon: 48,
            evaluations: 0,
            feasible: 0,
            time_s: 0.0,
            samples: (0..12)
                .map(|i| {
                    let k = (seed as usize + t * 12 + i) as f64;
                    let positive = (t + i) % 3 == 0;
                    Sample {
                        modes: (0..i % 4).map(|m| ((m + t) % 7) as u8).collect(),
                        goal: std::array::from_fn(|f| (k * 0.37 + f as f64).sin()),
                        legal: vec![0, 1, 2],
                        policy: vec![0.6, 0.3, 0.1],
                        value: if positive { 0.7 } else { 0.0 },
                        reward: if positive { 0.8 } else { 0.0 },
                        exhausted: false,
                    }
                })
                .collect(),
        })
        .collect();
    Dataset {
        file: PathBuf::from(file),
        settings: CollectSettings {
            seed,
            ..CollectSettings::default()
        },
        settled: true,
        tasks,
    }
}

fn settings(seed: u64) -> TrainSettings {
    TrainSettings {
        seed,
        epochs: 4,
        patience: 4,
        batch: 16,
        validation: 0.3,
        net: NetConfig {
            recurrent: 4,
            trunk: vec![16],
            classifier: vec![8],
            dropout: 0.0,
        },
        ..TrainSettings::default()
    }
}

/// Fine-tunes `start` on `data`; the epoch logs with it.
fn go_on(data: &[Dataset], seed: u64, start: &Model) -> Result<(Model, Vec<EpochLog>), LearnError> {
    let mut logs = Vec::new();
    let model = fine_tune(
        data,
        &settings(seed),
        start,
        Path::new("start.json"),
        &mut |e| logs.push(e.clone()),
    )?;
    Ok((model, logs))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * a.abs().max(1.0)
}

#[test]
fn the_start_models_validation_loss_is_epoch_zero_whatever_the_new_seed() {
    let first = toy("first.jsonl", 0, 2);
    let start = train(std::slice::from_ref(&first), &settings(0), &mut |_| {}).unwrap();
    // The same collection under another name is found by its settings.
    let mut moved = first.clone();
    moved.file = PathBuf::from("elsewhere/first.jsonl");
    for (seed, data) in [(0, &first), (7, &first), (7, &moved)] {
        let (model, logs) = go_on(std::slice::from_ref(data), seed, &start).unwrap();
        let zero: Vec<&EpochLog> = logs.iter().filter(|e| e.epoch == 0).collect();
        assert_eq!(zero.len(), 2, "each network logs its start as epoch 0");
        // Only the same held-out motions and the same weights give the loss it recorded.
        assert!(
            close(
                zero[0].validation_loss,
                start.info.classifier.validation_loss
            ),
            "classifier at seed {seed}: {} against {}",
            zero[0].validation_loss,
            start.info.classifier.validation_loss
        );
        assert!(
            close(
                zero[1].validation_loss,
                start.info.policy_value.validation_loss
            ),
            "policy-value at seed {seed}: {} against {}",
            zero[1].validation_loss,
            start.info.policy_value.validation_loss
        );
        let best = model.info.classifier.validation_loss;
        assert!(
            best <= zero[0].validation_loss,
            "the kept epoch scores no worse"
        );
        assert_eq!(
            model.info.data.validation_tasks,
            start.info.data.validation_tasks
        );
    }
}

#[test]
fn new_files_add_their_own_share_of_held_out_motions_and_the_start_keeps_its_encoding() {
    let first = toy("first.jsonl", 0, 2);
    let start = train(std::slice::from_ref(&first), &settings(0), &mut |_| {}).unwrap();
    let data = [first, toy("second.jsonl", 1000, 2)];
    let mut other = settings(3);
    other.history = 2;
    other.net.trunk = vec![32];
    let model = fine_tune(&data, &other, &start, Path::new("start.json"), &mut |_| {}).unwrap();
    // 3 of the first file's 10 motions as the start held them, and 3 of the second's 10.
    assert_eq!(start.info.data.validation_tasks, 3);
    assert_eq!(model.info.data.validation_tasks, 6);
    assert_eq!(model.info.training.history, 0, "the start's history window");
    assert_eq!(
        model.info.training.net.trunk,
        vec![16],
        "the start's layers"
    );
    assert_eq!(model.info.normalization, start.info.normalization);
}

#[test]
fn a_start_of_another_hand_or_with_its_data_in_part_is_refused_naming_the_field() {
    let first = toy("first.jsonl", 0, 2);
    let start = train(std::slice::from_ref(&first), &settings(0), &mut |_| {}).unwrap();
    let field_of = |r: Result<(Model, Vec<EpochLog>), LearnError>| match r {
        Err(LearnError::Model { field, .. }) => field,
        other => panic!("expected a model error, got {:?}", other.map(|_| ())),
    };
    assert_eq!(
        field_of(go_on(&[toy("hand.jsonl", 0, 3)], 0, &start)),
        "info.fingers"
    );
    let mut part = first.clone();
    part.tasks.truncate(6);
    let err = go_on(&[part, toy("second.jsonl", 1000, 2)], 0, &start);
    let text = err
        .as_ref()
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert_eq!(field_of(err), "info.data");
    assert!(
        text.contains("first.jsonl") && text.contains("6 tasks"),
        "{text}"
    );
}

#[test]
fn the_model_file_records_the_start_file_and_its_digest() {
    let dir = common::temp_dir("training-rounds");
    let data_file = dir.join("small.jsonl");
    let collecting = CollectCommand {
        settings: CollectSettings {
            scenario: common::repo(dexplan::learn::tasks::BASE_SCENARIO),
            tasks: 2,
            segments: 1,
            budget: 4,
            seed: 9200,
            ..CollectSettings::default()
        },
        out: data_file.clone(),
        workers: 1,
        fresh: true,
    };
    collect(&collecting, &mut |_| {}).unwrap();
    let command = |out: &Path, start: Option<PathBuf>| TrainCommand {
        data: vec![data_file.clone()],
        out: out.to_path_buf(),
        settings: settings(0),
        start,
    };
    let first = dir.join("first.json");
    train_command(&command(&first, None), &mut |_| {}).unwrap();
    let second = dir.join("second.json");
    train_command(&command(&second, Some(first.clone())), &mut |_| {}).unwrap();
    let model = Model::load(&second).unwrap();
    let start = model.info.training.start.expect("a recorded start");
    assert_eq!(start.file, first.display().to_string());
    assert_eq!(start.sha256, file_digest(&first).unwrap());
    assert!(Model::load(&first).unwrap().info.training.start.is_none());
}

#[test]
fn keep_classifier_keeps_the_starts_classifier_and_gate_and_trains_the_same_policy() {
    let first = toy("first.jsonl", 0, 2);
    let start = train(std::slice::from_ref(&first), &settings(0), &mut |_| {}).unwrap();
    let data = [first, toy("second.jsonl", 1000, 2)];
    let file = Path::new("start.json");
    let both = fine_tune(&data, &settings(3), &start, file, &mut |_| {}).unwrap();
    let keeping = TrainSettings {
        keep_classifier: true,
        start: Some(StartModel {
            file: "start.json".into(),
            sha256: "0".repeat(64),
        }),
        ..settings(3)
    };
    let mut logs = Vec::new();
    let kept = fine_tune(&data, &keeping, &start, file, &mut |e| logs.push(e.net)).unwrap();
    assert!(logs.iter().all(|&n| n == NetKind::PolicyValue), "{logs:?}");
    let dir = common::temp_dir("keep-classifier");
    let json = |m: &Model, name: &str| {
        let path = dir.join(name);
        m.save(&path).unwrap();
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let (start_j, both_j, kept_j) = (json(&start, "s"), json(&both, "b"), json(&kept, "k"));
    assert_eq!(kept_j["classifier"], start_j["classifier"]);
    assert_ne!(
        both_j["classifier"], start_j["classifier"],
        "both networks trained"
    );
    assert_eq!(kept_j["info"]["gate"], start_j["info"]["gate"]);
    assert_eq!(kept_j["info"]["classifier"], start_j["info"]["classifier"]);
    // The policy-value network trains as it does beside a classifier that trains.
    assert_eq!(kept_j["policy_value"], both_j["policy_value"]);
    assert_eq!(kept_j["info"]["training"]["keep_classifier"], true);

    // Without a start model there is no classifier to keep.
    let fresh = TrainSettings {
        keep_classifier: true,
        ..settings(0)
    };
    let e = train(&data, &fresh, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("keep_classifier"), "{e}");
}
