//! The policy-value network and the classifier: output shapes, masking of illegal actions, the
//! classifier gate of the learned guide, and model files (round trip, corrupt, mismatched).

use crate::common;

use dexplan::learn::features::ActionSpace;
use dexplan::learn::net::{Batch, NetKind, StateView};
use dexplan::learn::{Learned, Model};
use dexplan::plan::policy::{PolicyInput, PolicyValue};
use nalgebra::Isometry3;

fn goal(k: f64) -> [f64; 12] {
    std::array::from_fn(|i| (i as f64 * 0.37 + k).sin())
}

#[test]
fn outputs_have_the_right_shapes_and_illegal_actions_get_no_prior() {
    let model = common::fresh_model(5, 1);
    let (g0, g1, g2) = (goal(0.0), goal(1.0), goal(2.0));
    let states = [
        StateView {
            modes: &[],
            goal: &g0,
            legal: &[0, 3, 7],
        },
        StateView {
            modes: &[3, 3, 4],
            goal: &g1,
            legal: &[30],
        },
        StateView {
            modes: &[1],
            goal: &g2,
            legal: &(0..31).collect::<Vec<u8>>(),
        },
    ];
    let batch = Batch::new(&states, 31, &model.info.normalization).unwrap();
    let pv = model.policy_value.forward(&batch, None).unwrap();
    assert_eq!(pv.head.dims(), &[3, 31]);
    let value = pv.value.unwrap();
    assert_eq!(value.dims(), &[3, 1]);
    for v in value.flatten_all().unwrap().to_vec1::<f32>().unwrap() {
        assert!((0.0..=1.0).contains(&v), "value {v}");
    }
    let logp = pv.head.to_vec2::<f32>().unwrap();
    for (row, s) in logp.iter().zip(&states) {
        let p: Vec<f64> = row.iter().map(|&l| (l as f64).exp()).collect();
        let legal_mass: f64 = s.legal.iter().map(|&a| p[a as usize]).sum();
        assert!((legal_mass - 1.0).abs() < 1e-5, "legal mass {legal_mass}");
        for (a, &x) in p.iter().enumerate() {
            if !s.legal.contains(&(a as u8)) {
                assert!(x < 1e-30, "illegal action {a} has prior {x}");
            }
        }
    }
    let cls = model.classifier.forward(&batch, None).unwrap();
    assert_eq!(cls.head.dims(), &[3, 1]);
    assert!(cls.value.is_none());
    assert_eq!(model.classifier.kind, NetKind::Classifier);
}

fn input_modes(space: &ActionSpace, legal: &[usize]) -> Vec<Vec<usize>> {
    legal.iter().map(|&a| space.modes[a].clone()).collect()
}

/// The learned guide on a state: prior over exactly the legal actions, summing to 1.
fn guide_on(model: Model, legal: &[usize]) -> (Vec<f64>, f64) {
    let space = ActionSpace::new(2, 5);
    let chosen = vec![space.modes[3].clone()];
    let legal_modes = input_modes(&space, legal);
    let refs: Vec<&Vec<usize>> = legal_modes.iter().collect();
    let input = PolicyInput {
        chosen: &chosen,
        legal: &refs,
        goal: [
            Isometry3::translation(0.0, 0.0, 0.05),
            Isometry3::translation(0.0, 0.01, 0.05),
        ],
        depth: 6,
    };
    let g = Learned::new(model, "test").unwrap().guide(&input);
    (g.prior, g.value)
}

fn with_classifier_bias(mut model: Model, bias: f32) -> Model {
    let mut stored = model.classifier.store().unwrap();
    stored.get_mut("logit.b").unwrap().data[0] = bias;
    stored
        .get_mut("logit.w")
        .unwrap()
        .data
        .iter_mut()
        .for_each(|w| *w = 0.0);
    model.classifier = dexplan::learn::net::Net::restore(
        NetKind::Classifier,
        &model.info.training.net,
        31,
        &stored,
    )
    .unwrap();
    model
}

#[test]
fn the_classifier_gates_the_policy() {
    let legal = [0, 3, 4, 12];
    // Called positive: the network's prior, masked and renormalised, and its value.
    let (prior, value) = guide_on(
        with_classifier_bias(common::fresh_model(5, 2), 50.0),
        &legal,
    );
    assert_eq!(prior.len(), legal.len());
    assert!((prior.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    assert!(
        prior.iter().any(|&p| (p - 0.25).abs() > 1e-4),
        "{prior:?} is uniform"
    );
    assert!(value > 0.0 && value < 1.0);
    // Called negative: uniform prior, value 0.
    let (prior, value) = guide_on(
        with_classifier_bias(common::fresh_model(5, 2), -50.0),
        &legal,
    );
    assert_eq!(prior, vec![0.25; 4]);
    assert_eq!(value, 0.0);
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = common::temp_dir("model");
    dir.join(name)
}

#[test]
fn a_saved_model_loads_with_identical_outputs() {
    let model = common::fresh_model(5, 3);
    let path = temp("roundtrip.json");
    model.save(&path).unwrap();
    let back = Model::load(&path).unwrap();
    assert_eq!(back.info, model.info);
    let g = goal(0.5);
    let state = StateView {
        modes: &[2, 2, 9],
        goal: &g,
        legal: &[2, 9, 0],
    };
    let a = model.predict(&state).unwrap();
    let b = back.predict(&state).unwrap();
    assert_eq!(a.feasible.to_bits(), b.feasible.to_bits());
    assert_eq!(a.value.to_bits(), b.value.to_bits());
    assert_eq!(a.prior, b.prior);
}

#[test]
fn bad_model_files_are_clear_errors() {
    let path = temp("good.json");
    common::fresh_model(5, 4).save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let err = |name: &str, body: &str| {
        let p = temp(name);
        std::fs::write(&p, body).unwrap();
        let e = Model::load(&p).unwrap_err().to_string();
        assert!(e.contains(name), "{e} does not name the file");
        e
    };
    let e = err("missing.json", "");
    assert!(e.contains("not a model file"), "{e}");
    let e = err(
        "other.json",
        &text.replace("dexplan.model/1", "dexplan.model/9"),
    );
    assert!(
        e.contains("`format`") && e.contains("dexplan.model/9"),
        "{e}"
    );
    let e = err("cut.json", &text[..text.len() / 2]);
    assert!(
        e.contains("not a model file") || e.contains("corrupt"),
        "{e}"
    );
    // Layer sizes that do not fit the weights.
    let e = err(
        "sizes.json",
        &text.replacen("\"recurrent\":32", "\"recurrent\":16", 1),
    );
    assert!(e.contains("`classifier`") && e.contains("shape"), "{e}");
    let e = Model::load(&temp("nowhere.json")).unwrap_err().to_string();
    assert!(e.contains("nowhere.json"), "{e}");
}

#[test]
fn impossible_counts_and_statistics_are_refused_before_anything_is_allocated() {
    // Each of these aborted on allocation, overflowed, or was accepted before.
    let path = temp("good2.json");
    common::fresh_model(5, 4).save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let huge = "9223372036854775807";
    let std_values = format!("\"std\":[{}]", ["1.0"; 12].join(","));
    let cases = [
        (
            "fingers.json",
            "\"fingers\":2".to_string(),
            format!("\"fingers\":{huge}"),
            "info.fingers",
        ),
        (
            "regions.json",
            "\"regions\":5".to_string(),
            format!("\"regions\":{huge}"),
            "info.regions",
        ),
        (
            "modes.json",
            "\"regions\":5".to_string(),
            "\"regions\":60".to_string(),
            "contact modes",
        ),
        (
            "recurrent.json",
            "\"recurrent\":32".to_string(),
            format!("\"recurrent\":{huge}"),
            "recurrent",
        ),
        (
            "std.json",
            std_values.clone(),
            std_values.replacen("1.0", "0.0", 1),
            "info.normalization",
        ),
        (
            "dropout.json",
            "\"dropout\":0.1".to_string(),
            "\"dropout\":1.5".to_string(),
            "dropout",
        ),
    ];
    for (name, from, to, says) in cases {
        assert!(text.contains(&from), "{name}: the model file has {from}");
        let p = temp(name);
        std::fs::write(&p, text.replacen(&from, &to, 1)).unwrap();
        let e = Model::load(&p).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(says), "{name}: {e}");
    }
}

#[test]
fn the_search_path_agrees_with_the_tensor_path() {
    // The guide's plain-loop forward pass against candle's batched one, on random states.
    let model = common::fresh_model(5, 6);
    let learned = Learned::new(model.clone(), "test").unwrap();
    for k in 0..20u8 {
        let g = goal(k as f64 * 0.3);
        let modes: Vec<u8> = (0..k % 13).map(|i| (i * 7 + k) % 31).collect();
        let legal: Vec<u8> = (0..31).filter(|a| (a + k) % 3 != 0).collect();
        let state = StateView {
            modes: &modes,
            goal: &g,
            legal: &legal,
        };
        let tensor = model.predict(&state).unwrap();
        let plain = learned.predict(&state);
        let (p1, p2) = (tensor.feasible, plain.feasible);
        assert!((p1 - p2).abs() < 1e-5, "classifier {p1} vs {p2}");
        let (v1, v2) = (tensor.value, plain.value);
        assert!((v1 - v2).abs() < 1e-5, "value {v1} vs {v2}");
        for (a, b) in tensor.prior.iter().zip(&plain.prior) {
            assert!((a - b).abs() < 1e-5, "prior {a} vs {b}");
        }
    }
}

#[test]
fn a_model_for_another_object_is_refused() {
    let model = common::fresh_model(4, 5);
    let task = common::primitive("S");
    let e = model
        .check_task(&task, std::path::Path::new("m.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("info.regions") && e.contains("4 regions"), "{e}");
    common::fresh_model(5, 5)
        .check_task(&task, std::path::Path::new("m.json"))
        .unwrap();
}

#[test]
fn plan_with_a_missing_model_says_so() {
    let out = common::dexplan(&[
        "plan",
        "scenarios/primitives/S.toml",
        "--model",
        "no/such/model.json",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/model.json"), "{err}");
}
