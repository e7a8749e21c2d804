//! How far the value classifier's probabilities are from what the searches found: a model's
//! reliability on a dataset of tasks it was not trained on, by data file and task length.
//!
//! Every sample is a state the search expanded, labelled positive when an evaluated sequence
//! through it was feasible (the label the classifier is trained on). Per group: the share of
//! positives, the mean predicted probability, the Brier score (mean squared error of the
//! probability), the expected calibration error over ten equal-width bins of probability
//! (Σ_b n_b/n · |mean probability_b − positive share_b|), the log loss, and the balanced
//! accuracy of the model's gate (probability above it: the guide trusts the state).
//!
//! The same scores against completion labels ([`super::completion`]), which mean the same at
//! every length, and after a recalibration ([`Recalibration`]) fitted out of fold.

use super::completion::{CompletionSettings, Label, Labelled};
use super::data::Dataset;
use super::error::{DataFault, LearnError};
use super::infer::sigmoid;
use super::model::Learned;
use super::recalibration::{Recalibration, features};

/// Bins of probability of the reliability table and of the calibration error.
pub const BINS: usize = 10;

/// The measurements of one model on some datasets.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The model's gate.
    pub gate: f64,
    /// One group per data file and task length, in file order, shortest first.
    pub groups: Vec<Group>,
    /// The reliability table over every sample.
    pub bins: Vec<Bin>,
    /// Every sample together.
    pub all: Scores,
}

/// The samples of one data file's tasks of one length.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The data file, as given.
    pub data: String,
    /// Steps T of its tasks.
    pub steps: usize,
    /// Tasks of that length.
    pub tasks: usize,
    /// The scores of their samples.
    pub scores: Scores,
}

/// Calibration scores of a set of samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    /// Samples.
    pub samples: usize,
    /// Share of positive samples.
    pub positive_share: f64,
    /// Mean predicted probability.
    pub mean_probability: f64,
    /// Mean (p − y)².
    pub brier: f64,
    /// Expected calibration error over [`BINS`] bins.
    pub ece: f64,
    /// Mean −y ln p − (1 − y) ln(1 − p), p clamped to [1e-12, 1 − 1e-12].
    pub log_loss: f64,
    /// Mean of the rates of positives above the gate and negatives at or below it.
    pub gate_balanced_accuracy: f64,
}

/// One bin of the reliability table: probabilities in [lower, upper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bin {
    /// Lower end.
    pub lower: f64,
    /// Upper end (the last bin includes 1).
    pub upper: f64,
    /// Samples in it.
    pub samples: usize,
    /// Their mean predicted probability (0 when empty).
    pub mean_probability: f64,
    /// Their share of positives (0 when empty).
    pub positive_share: f64,
}

/// Measures `model`'s classifier on every sample of `datasets`; a task of another hand,
/// object regions or goal horizon than the model's is an error naming its file and field.
pub fn calibrate(model: &Learned, datasets: &[Dataset]) -> Result<Calibration, LearnError> {
    let info = &model.model().info;
    for d in datasets {
        for t in &d.tasks {
            let fields = [
                ("fingers", t.fingers, info.fingers),
                ("regions", t.regions, info.regions),
                ("goal_horizon", t.goal_horizon, info.goal_horizon),
            ];
            if let Some((field, data, trained)) = fields.into_iter().find(|f| f.1 != f.2) {
                return Err(LearnError::Data {
                    file: d.file.clone(),
                    line: 0,
                    reason: DataFault::Field {
                        field: format!("task {}: {field}", t.index),
                        reason: format!("{data}, the model was trained for {trained}"),
                    },
                });
            }
        }
    }
    let gate = info.gate;
    let mut groups = Vec::new();
    let mut every = Vec::new();
    for d in datasets {
        let mut lengths: Vec<usize> = d.tasks.iter().map(|t| t.steps).collect();
        lengths.sort_unstable();
        lengths.dedup();
        for steps in lengths {
            let tasks: Vec<_> = d.tasks.iter().filter(|t| t.steps == steps).collect();
            let pairs: Vec<(f64, bool)> = (tasks.iter())
                .flat_map(|t| &t.samples)
                .map(|s| (model.feasibility(&s.modes, &s.goal, &s.legal), s.positive()))
                .collect();
            groups.push(Group {
                data: d.file.display().to_string(),
                steps,
                tasks: tasks.len(),
                scores: scores(&pairs, gate),
            });
            every.extend(pairs);
        }
    }
    Ok(Calibration {
        gate,
        groups,
        bins: bins(&every),
        all: scores(&every, gate),
    })
}

/// What `calibrate` measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// Against the datasets' own labels.
    pub tree: Calibration,
    /// Against completion labels, when asked for.
    pub completion: Option<CompletionCalibration>,
}

/// The classifier against completion labels ([`super::completion`]), as it is and recalibrated
/// ([`Recalibration`]) out of fold: the tasks are split in two folds (alternately, in dataset
/// and motion order), and each fold's states get the map fitted on the other fold's.
#[derive(Debug, Clone, PartialEq)]
pub struct CompletionCalibration {
    /// How the states were drawn and searched.
    pub settings: CompletionSettings,
    /// Every labelled state, in draw order.
    pub labelled: Vec<Labelled>,
    /// One group per data file and task length, then every state (data "all", steps 0).
    pub groups: Vec<CompletionGroup>,
    /// The map fitted on every state with a known label (what a model would keep).
    pub map: Option<Recalibration>,
    /// The ridge of the fits.
    pub ridge: f64,
}

/// The labelled states of one data file's tasks of one length.
#[derive(Debug, Clone, PartialEq)]
pub struct CompletionGroup {
    /// The data file, as given ("all" for every state).
    pub data: String,
    /// Steps T of its tasks (0 for every state).
    pub steps: usize,
    /// Tasks.
    pub tasks: usize,
    /// States labelled feasible, infeasible and unknown.
    pub labels: [usize; 3],
    /// Evaluations the completion searches spent.
    pub evaluations: usize,
    /// Share of the states with a known label that the dataset's own label calls positive.
    pub tree_positive_share: f64,
    /// The classifier's scores on the states with a known label.
    pub raw: Scores,
    /// The out-of-fold recalibrated scores on them (none when a fold had nothing to fit).
    pub recalibrated: Option<Scores>,
}

/// Scores `labelled` (drawn and searched with `settings` from datasets named `files`) against their completion labels, before and
/// after an out-of-fold recalibration with `ridge`; the gate is `gate` for both.
pub fn calibrate_completions(
    settings: &CompletionSettings,
    labelled: &[Labelled],
    files: &[String],
    gate: f64,
    ridge: f64,
) -> CompletionCalibration {
    let row = |l: &Labelled| {
        let x = features(l.logit, l.progress(), l.steps);
        (x, l.label == Label::Feasible)
    };
    let known: Vec<&Labelled> = labelled
        .iter()
        .filter(|l| l.label != Label::Unknown)
        .collect();
    let mut tasks: Vec<(usize, u64)> = labelled.iter().map(|l| (l.dataset, l.motion)).collect();
    tasks.sort_unstable();
    tasks.dedup();
    let fold = |l: &Labelled| tasks.binary_search(&(l.dataset, l.motion)).unwrap_or(0) % 2;
    let maps: Vec<Option<Recalibration>> = (0..2)
        .map(|f| {
            let rows: Vec<_> = known
                .iter()
                .filter(|l| fold(l) != f)
                .map(|l| row(l))
                .collect();
            Recalibration::fit(&rows, ridge)
        })
        .collect();
    let group = |data: String, steps: usize, members: Vec<&Labelled>| {
        let count = |label| members.iter().filter(|l| l.label == label).count();
        let known: Vec<&&Labelled> = members
            .iter()
            .filter(|l| l.label != Label::Unknown)
            .collect();
        let mut motions: Vec<_> = members.iter().map(|l| (l.dataset, l.motion)).collect();
        motions.sort_unstable();
        motions.dedup();
        let raw: Vec<(f64, bool)> = (known.iter())
            .map(|l| (sigmoid(l.logit), l.label == Label::Feasible))
            .collect();
        let recalibrated: Option<Vec<(f64, bool)>> = (known.iter())
            .map(|l| {
                let (x, y) = row(l);
                maps[fold(l)].map(|m| (m.probability(&x), y))
            })
            .collect();
        let tree = known.iter().filter(|l| l.tree_positive).count();
        CompletionGroup {
            data,
            steps,
            tasks: motions.len(),
            labels: [
                count(Label::Feasible),
                count(Label::Infeasible),
                count(Label::Unknown),
            ],
            evaluations: members.iter().map(|l| l.evaluations).sum(),
            tree_positive_share: tree as f64 / known.len().max(1) as f64,
            raw: scores(&raw, gate),
            recalibrated: recalibrated.map(|pairs| scores(&pairs, gate)),
        }
    };
    let mut keys: Vec<(usize, usize)> = labelled.iter().map(|l| (l.dataset, l.steps)).collect();
    keys.sort_unstable();
    keys.dedup();
    let mut groups: Vec<CompletionGroup> = keys
        .into_iter()
        .map(|(d, steps)| {
            let members = (labelled.iter())
                .filter(|l| l.dataset == d && l.steps == steps)
                .collect();
            let name = files.get(d).cloned().unwrap_or_else(|| d.to_string());
            group(name, steps, members)
        })
        .collect();
    groups.push(group("all".into(), 0, labelled.iter().collect()));
    let every: Vec<_> = known.iter().map(|l| row(l)).collect();
    CompletionCalibration {
        settings: *settings,
        labelled: labelled.to_vec(),
        groups,
        map: Recalibration::fit(&every, ridge),
        ridge,
    }
}

/// The scores of (probability, positive) pairs.
pub fn scores(pairs: &[(f64, bool)], gate: f64) -> Scores {
    let n = pairs.len().max(1) as f64;
    let y = |b: bool| f64::from(u8::from(b));
    let mean = |f: &dyn Fn(f64, bool) -> f64| pairs.iter().map(|&(p, b)| f(p, b)).sum::<f64>() / n;
    let (mut hits, mut counts) = ([0usize; 2], [0usize; 2]);
    for &(p, b) in pairs {
        let k = usize::from(b);
        counts[k] += 1;
        hits[k] += usize::from((p > gate) == b);
    }
    let rate = |k: usize| match counts[k] {
        0 => 1.0,
        c => hits[k] as f64 / c as f64,
    };
    let ece = bins(pairs)
        .iter()
        .map(|b| b.samples as f64 / n * (b.mean_probability - b.positive_share).abs())
        .sum();
    Scores {
        samples: pairs.len(),
        positive_share: mean(&|_, b| y(b)),
        mean_probability: mean(&|p, _| p),
        brier: mean(&|p, b| (p - y(b)).powi(2)),
        ece,
        log_loss: mean(&|p, b| {
            let p = p.clamp(1e-12, 1.0 - 1e-12);
            -(y(b) * p.ln() + (1.0 - y(b)) * (1.0 - p).ln())
        }),
        gate_balanced_accuracy: 0.5 * (rate(0) + rate(1)),
    }
}

/// The reliability table of (probability, positive) pairs over [`BINS`] equal-width bins.
pub fn bins(pairs: &[(f64, bool)]) -> Vec<Bin> {
    let mut sums = [(0usize, 0.0, 0usize); BINS];
    for &(p, b) in pairs {
        let k = ((p * BINS as f64) as usize).min(BINS - 1);
        sums[k].0 += 1;
        sums[k].1 += p;
        sums[k].2 += usize::from(b);
    }
    (sums.iter().enumerate())
        .map(|(k, &(count, total, positives))| {
            let m = count.max(1) as f64;
            Bin {
                lower: k as f64 / BINS as f64,
                upper: (k + 1) as f64 / BINS as f64,
                samples: count,
                mean_probability: total / m,
                positive_share: positives as f64 / m,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_of_a_hand_counted_set() {
        // Four samples: p = 0.9 (positive), 0.8 (negative), 0.2 (negative), 0.1 (positive).
        let pairs = [(0.9, true), (0.8, false), (0.2, false), (0.1, true)];
        let s = scores(&pairs, 0.5);
        assert_eq!(s.samples, 4);
        assert!((s.positive_share - 0.5).abs() < 1e-12);
        assert!((s.mean_probability - 0.5).abs() < 1e-12);
        // Brier: (0.01 + 0.64 + 0.04 + 0.81) / 4 = 0.375.
        assert!((s.brier - 0.375).abs() < 1e-12, "{}", s.brier);
        // Bins 9, 8, 2, 1 each hold one sample: ECE = (0.1 + 0.8 + 0.2 + 0.9) / 4 = 0.5.
        assert!((s.ece - 0.5).abs() < 1e-12, "{}", s.ece);
        // Log loss: −(ln 0.9 + ln 0.2 + ln 0.8 + ln 0.1) / 4.
        let expected = -(0.9f64.ln() + 0.2f64.ln() + 0.8f64.ln() + 0.1f64.ln()) / 4.0;
        assert!((s.log_loss - expected).abs() < 1e-12);
        // One of two positives above the gate, one of two negatives at or below: 0.5.
        assert!((s.gate_balanced_accuracy - 0.5).abs() < 1e-12);
    }

    #[test]
    fn an_overconfident_classifier_is_recalibrated_out_of_fold() {
        // 40 tasks of T = 96 (dataset 0) and 384 (dataset 1), 20 states each; the classifier
        // says logit 2 (p = 0.881) everywhere; on the short tasks 9 of 10 states are feasible,
        // on the long ones 3 of 10; the last state of each task is unknown.
        let mut labelled = Vec::new();
        for task in 0..40u64 {
            let (dataset, steps, feasible) = if task % 2 == 0 {
                (0, 96, 9)
            } else {
                (1, 384, 3)
            };
            for i in 0..20 {
                let label = match i {
                    19 => Label::Unknown,
                    _ if i % 10 < feasible => Label::Feasible,
                    _ => Label::Infeasible,
                };
                labelled.push(Labelled {
                    dataset,
                    motion: task,
                    steps,
                    modes: vec![0; i % 4],
                    goal: [0.0; 12],
                    legal: vec![0],
                    planning_steps: steps / 8,
                    logit: 2.0,
                    tree_positive: false,
                    label,
                    evaluations: 1,
                    completion: None,
                });
            }
        }
        let settings = CompletionSettings {
            states_per_task: 20,
            budget: 1,
            seed: 0,
            workers: 1,
        };
        let files = ["short".to_string(), "long".to_string()];
        let c = calibrate_completions(&settings, &labelled, &files, 0.5, 1.0);
        let names: Vec<_> = c
            .groups
            .iter()
            .map(|g| (g.data.as_str(), g.steps))
            .collect();
        assert_eq!(names, [("short", 96), ("long", 384), ("all", 0)]);
        let p = sigmoid(2.0);
        for (g, share) in c.groups.iter().zip([0.9, 0.3]) {
            assert_eq!(g.tasks, 20);
            // Per task 19 known states: 18 feasible (short) or 6 (long), near 0.9 and 0.3.
            assert_eq!(g.labels[2], 20);
            assert_eq!(g.raw.samples, 20 * 19);
            let positives = g.labels[0] as f64 / g.raw.samples as f64;
            assert!((positives - share).abs() < 0.06, "{positives}");
            // One probability: ECE is |p − share|.
            assert!((g.raw.ece - (p - positives).abs()).abs() < 1e-12);
            // The map fitted on the other fold (the other half of the same lengths) knows the
            // length: close to the share.
            let r = g.recalibrated.unwrap();
            assert!((r.mean_probability - positives).abs() < 0.03, "{r:?}");
            assert!(r.ece < 0.05 && r.ece < g.raw.ece / 5.0, "{r:?}");
        }
        assert_eq!(
            c.groups[2].labels,
            [
                c.groups[0].labels[0] + c.groups[1].labels[0],
                c.groups[0].labels[1] + c.groups[1].labels[1],
                40
            ]
        );
        let map = c.map.unwrap();
        let long = map.probability(&features(2.0, 0.0, 384));
        let short = map.probability(&features(2.0, 0.0, 96));
        assert!(long < 0.4 && short > 0.8, "{long} {short}");
    }

    #[test]
    fn a_calibrated_set_has_no_calibration_error() {
        // In each bin the positive share equals the probability: 0.25 with 1 of 4, 0.75 with
        // 3 of 4.
        let mut pairs = vec![(0.25, true), (0.25, false), (0.25, false), (0.25, false)];
        pairs.extend([(0.75, true), (0.75, true), (0.75, true), (0.75, false)]);
        let s = scores(&pairs, 0.5);
        assert!(s.ece.abs() < 1e-12, "{}", s.ece);
        let b = bins(&pairs);
        assert_eq!((b[2].samples, b[7].samples), (4, 4));
        assert!((b[7].positive_share - 0.75).abs() < 1e-12);
        assert_eq!(bins(&[(1.0, true)])[BINS - 1].samples, 1);
    }
}
