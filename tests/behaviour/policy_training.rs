//! Training: the policy-value network overfits a tiny synthetic set, and the classifier's
//! positive weighting moves its decision on an imbalanced set, and a classifier whose gate shuts
//! every state out is reported as guiding like the untrained search.

use dexplan::learn::net::{NetConfig, StateView};
use dexplan::learn::{CollectSettings, Dataset, Sample, TaskRecord, TrainSettings, train};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

fn dataset(samples: Vec<Sample>) -> Dataset {
    Dataset {
        file: PathBuf::from("toy"),
        settings: CollectSettings::default(),
        settled: true,
        tasks: vec![TaskRecord {
            index: 0,
            steps: 48,
            fingers: 2,
            regions: 5,
            goal_horizon: 48,
            evaluations: 0,
            feasible: 0,
            time_s: 0.0,
            samples,
        }],
    }
}

fn settings(epochs: usize, weight_positives: bool) -> TrainSettings {
    TrainSettings {
        epochs,
        patience: epochs,
        batch: 32,
        learning_rate: 3e-3,
        validation: 0.0,
        weight_positives,
        net: NetConfig {
            recurrent: 8,
            trunk: vec![64],
            classifier: vec![16],
            dropout: 0.0,
        },
        ..TrainSettings::default()
    }
}

#[test]
fn the_policy_value_network_overfits_a_tiny_set() {
    // Eight states, each with its own goal, history and legal set; the target puts all
    // probability on one legal action and asks for its own value.
    let samples: Vec<Sample> = (0..8)
        .map(|i| {
            let legal: Vec<u8> = (0..5).map(|k| (i * 3 + k * 2) as u8 % 31).collect();
            let mut policy = vec![0.0; 5];
            policy[i % 5] = 1.0;
            Sample {
                modes: (0..i % 4).map(|k| (k + i) as u8).collect(),
                goal: std::array::from_fn(|k| ((i * 12 + k) as f64 * 0.7).sin()),
                legal,
                policy,
                value: 0.1 * i as f32,
                reward: 0.5,
                exhausted: false,
            }
        })
        .collect();
    let data = dataset(samples.clone());
    let mut last = f64::INFINITY;
    let model = train(&[data], &settings(400, true), &mut |e| last = e.train_loss).unwrap();
    // Cross-entropy of a one-hot target plus the squared value error: below 0.02 means every
    // target action gets more than 98 % of the prior.
    assert!(last < 0.02, "policy-value loss {last}");
    assert_eq!(model.info.policy_value.validation_accuracy, 1.0);
    for s in &samples {
        let view = StateView {
            modes: &s.modes,
            goal: &s.goal,
            legal: &s.legal,
        };
        let prediction = model.predict(&view).unwrap();
        let (prior, value) = (prediction.prior, prediction.value);
        let target = s.legal[s.policy.iter().position(|&p| p == 1.0).unwrap()] as usize;
        assert!(
            prior[target] > 0.95,
            "prior {} on the target",
            prior[target]
        );
        assert!(
            (value - s.value as f64).abs() < 0.05,
            "value {value} for {}",
            s.value
        );
    }
}

/// One feature tells the classes apart only partly: positives around +1, negatives around
/// −1 (unit spread), one positive in twenty.
fn imbalanced(n: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let positive = i % 20 == 0;
            let centre = if positive { 1.0 } else { -1.0 };
            // Box–Muller.
            let (u, v): (f64, f64) = (rng.gen_range(1e-12..1.0), rng.gen_range(0.0..1.0));
            let x = centre + (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
            let mut goal = [0.0; 12];
            goal[0] = x;
            Sample {
                modes: vec![],
                goal,
                legal: vec![0, 1],
                policy: vec![0.5, 0.5],
                value: if positive { 0.5 } else { 0.0 },
                reward: if positive { 0.9 } else { 0.0 },
                exhausted: false,
            }
        })
        .collect()
}

/// Both networks trained on one toy dataset.
fn fit(samples: Vec<Sample>, settings: &TrainSettings) -> dexplan::learn::Model {
    train(&[dataset(samples)], settings, &mut |_| {}).unwrap()
}

/// The classifier's probability that a sample is positive.
fn probability(model: &dexplan::learn::Model, s: &Sample) -> f64 {
    let view = StateView {
        modes: &s.modes,
        goal: &s.goal,
        legal: &s.legal,
    };
    model.predict(&view).unwrap().feasible
}

/// Share of fresh positives the trained classifier calls positive.
fn recall(weight_positives: bool) -> f64 {
    let model = fit(imbalanced(2000, 1), &settings(40, weight_positives));
    let test: Vec<Sample> = imbalanced(4000, 2)
        .into_iter()
        .filter(|s| s.positive())
        .collect();
    let called = test.iter().filter(|s| probability(&model, s) > 0.5).count();
    called as f64 / test.len() as f64
}

#[test]
fn weighting_positives_by_the_class_ratio_finds_them() {
    // Closed form: weighted by 19 the classes are balanced and the boundary sits at x = 0, so
    // P(x > 0 | positive) = Φ(1) = 0.84; unweighted the boundary moves to x = ln(19)/2 = 1.47,
    // recall Φ(−0.47) = 0.32. Asserted with margins for a finite sample and training.
    let weighted = recall(true);
    let plain = recall(false);
    assert!(weighted > 0.7, "weighted recall {weighted}");
    assert!(plain < 0.45, "unweighted recall {plain}");
}

#[test]
fn the_gate_reaches_its_precision_on_fresh_data() {
    // On the imbalanced set precision 0.9 needs a threshold well above 0.5 (closed form: x ≈ 2.2
    // for the weighted classifier's boundary at 0); on fresh samples the gate keeps most of it.
    let model = fit(imbalanced(4000, 3), &settings(40, true));
    let gate = model.info.gate;
    assert!(gate > 0.6 && gate < 1.0, "gate {gate}");
    let fresh = imbalanced(20000, 4);
    let called: Vec<&Sample> = fresh
        .iter()
        .filter(|s| probability(&model, s) > gate)
        .collect();
    let precision = called.iter().filter(|s| s.positive()).count() as f64 / called.len() as f64;
    assert!(
        called.len() >= 20 && precision > 0.75,
        "{} called, precision {precision}",
        called.len()
    );
}

/// Σ w² over every weight of the classifier.
fn squared_norm(model: &dexplan::learn::Model) -> f64 {
    model
        .classifier
        .vars()
        .iter()
        .map(|v| {
            v.as_tensor()
                .sqr()
                .and_then(|t| t.sum_all())
                .and_then(|t| t.to_scalar::<f32>())
                .unwrap() as f64
        })
        .sum()
}

#[test]
fn weight_decay_shrinks_the_weights() {
    // AdamW's decoupled decay takes learning_rate · λ of every weight each step, on top of the
    // same Adam step: with λ = 3 (2 520 steps of 0.9 % each over 40 epochs) the trained
    // weights must be clearly smaller than without.
    let plain = fit(imbalanced(2000, 1), &settings(40, true));
    let decayed = fit(
        imbalanced(2000, 1),
        &TrainSettings {
            weight_decay: 3.0,
            ..settings(40, true)
        },
    );
    let (a, b) = (squared_norm(&plain), squared_norm(&decayed));
    assert!(b < 0.5 * a, "Σw² {b} with decay against {a} without");
    assert_eq!(decayed.info.training.weight_decay, 3.0);
}

#[test]
fn a_classifier_that_never_reaches_the_gate_precision_is_reported() {
    use dexplan::commands::learning::TrainReport;
    let report = |gate: f64| {
        let mut model = crate::common::fresh_model(5, 7);
        model.info.gate = gate;
        TrainReport {
            model,
            wall_s: 1.0,
            out: "m.json".into(),
        }
        .to_string()
    };
    let shut = report(1.0);
    assert!(
        shut.contains("warning") && shut.contains("guides as the untrained search"),
        "{shut}"
    );
    assert!(!report(0.6).contains("warning"), "{}", report(0.6));
}
