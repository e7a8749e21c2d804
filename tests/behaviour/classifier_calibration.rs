//! `calibrate` measures the shipped model's classifier on freshly collected tasks of two
//! lengths: one group per length, whose sample counts and positive shares match the data file
//! counted here, and whose scores match those recomputed here from the classifier's
//! probabilities (Brier score, gate accuracy); a dataset of another hand is refused, naming
//! the file and the field.

use crate::common;

use dexplan::commands::learning::{CalibrateCommand, CollectCommand, calibrate, collect};
use dexplan::learn::{CollectSettings, Dataset, Learned, Model};

fn small_data(dir: &std::path::Path) -> std::path::PathBuf {
    let out = dir.join("held.jsonl");
    let settings = CollectSettings {
        scenario: common::repo(dexplan::learn::tasks::BASE_SCENARIO),
        tasks: 2,
        segments: 1,
        max_segments: 2,
        primitives: Vec::new(),
        budget: 6,
        seed: 9100,
        temperature: 0.1,
        model: None,
        paths: false,
    };
    let c = CollectCommand {
        settings,
        out: out.clone(),
        workers: 1,
        fresh: true,
    };
    collect(&c, &mut |_| {}).unwrap();
    out
}

#[test]
fn calibration_counts_and_scores_each_length() {
    let dir = common::temp_dir("calibration");
    let data = small_data(&dir);
    let model_file = common::repo("assets/models/sc96.json");
    let report = dir.join("calibration.md");
    let measured = calibrate(&CalibrateCommand {
        model: model_file.clone(),
        data: vec![data.clone()],
        out: Some(report.clone()),
        command: "test".into(),
    })
    .unwrap();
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
        out: None,
        command: "test".into(),
    });
    let message = refused.unwrap_err().to_string();
    assert!(
        message.contains("other.jsonl") && message.contains("fingers"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
