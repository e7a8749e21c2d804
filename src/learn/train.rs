//! Training (SPEC §5): the value classifier on every sample with positives weighted by the class
//! ratio, the policy-value network on the positive samples only; Adam, mini-batches, a
//! validation split by task, early stopping on the validation loss, all seeded.

use super::LearnError;
use super::data::{Dataset, Sample};
use super::features::ActionSpace;
use super::model::{DataSummary, FitReport, Model, ModelInfo};
use super::net::{Batch, Net, NetConfig, NetKind, Normalization, StateView};
use crate::settings::{Invalid, at_least_one, non_negative, positive, require};
use candle_core::{D, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Training settings (stored in the model file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSettings {
    /// Seed of the initial weights, the split, the shuffling and dropout (default 0).
    pub seed: u64,
    /// Most epochs per network (default 300, SPEC §5).
    pub epochs: usize,
    /// Mini-batch size (default 128).
    pub batch: usize,
    /// Adam step size (default 1e-3).
    pub learning_rate: f64,
    /// Fraction of the tasks held out for validation (default 0.1).
    pub validation: f64,
    /// Stop after this many epochs without a better validation loss (default 20).
    pub patience: usize,
    /// Weight positive samples by the class ratio in the classifier loss (default true).
    pub weight_positives: bool,
    /// Precision the classifier's gate must reach on the validation samples (default 0.9): the
    /// gate is the lowest probability threshold that reaches it (never below 0.5). A state
    /// wrongly called positive sends the search into a subtree that the network's value keeps
    /// alive; one wrongly called negative only falls back to the uniform guide.
    pub gate_precision: f64,
    /// Layer sizes.
    pub net: NetConfig,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            epochs: 300,
            batch: 128,
            learning_rate: 1e-3,
            validation: 0.1,
            patience: 20,
            weight_positives: true,
            gate_precision: 0.9,
            net: NetConfig::default(),
        }
    }
}

impl TrainSettings {
    /// Checks every value; on failure the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        at_least_one("epochs", self.epochs)?;
        at_least_one("batch", self.batch)?;
        positive("learning_rate", self.learning_rate)?;
        require(
            "validation",
            self.validation,
            (0.0..1.0).contains(&self.validation),
            "must be in [0, 1)",
        )?;
        at_least_one("patience", self.patience)?;
        require(
            "gate_precision",
            self.gate_precision,
            (0.0..=1.0).contains(&self.gate_precision),
            "must be in [0, 1]",
        )?;
        at_least_one("net.recurrent", self.net.recurrent)?;
        non_negative("net.dropout", self.net.dropout)?;
        require(
            "net.dropout",
            self.net.dropout,
            self.net.dropout < 1.0,
            "must be below 1",
        )
    }
}

/// One epoch of one network, as printed by `dexplan train`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpochLog {
    /// Which network.
    pub net: NetKind,
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss (the training loss when nothing is held out).
    pub validation_loss: f64,
    /// Validation accuracy: balanced accuracy of the classifier, top-1 agreement of the prior
    /// with the policy target for the policy-value network.
    pub validation_accuracy: f64,
    /// Whether this epoch is the best so far (the one kept).
    pub best: bool,
    /// Wall time of the epoch's training steps [s].
    pub seconds: f64,
}

/// Loss and accuracy of a network on some samples.
struct Score {
    loss: f64,
    accuracy: f64,
}

/// Trains both networks on the datasets (each with the file it was read from).
pub fn train(
    data: &[(PathBuf, Dataset)],
    settings: &TrainSettings,
    log: &mut dyn FnMut(&EpochLog),
) -> Result<Model, LearnError> {
    settings
        .validate()
        .map_err(|Invalid { field, reason }| LearnError::Settings { field, reason })?;
    let tasks = || {
        data.iter()
            .flat_map(|(f, d)| d.tasks.iter().map(move |t| (f, t)))
    };
    let Some((_, first)) = tasks().next() else {
        return Err(LearnError::Settings {
            field: "data".into(),
            reason: "no tasks collected yet".into(),
        });
    };
    let (fingers, regions, horizon) = (first.fingers, first.regions, first.goal_horizon);
    if let Some((file, t)) =
        tasks().find(|(_, t)| (t.fingers, t.regions, t.goal_horizon) != (fingers, regions, horizon))
    {
        return Err(LearnError::Data {
            file: file.clone(),
            line: 0,
            reason: format!(
                "task {} has another hand, regions or goal horizon than the first task",
                t.index
            ),
        });
    }
    let actions = ActionSpace::new(fingers, regions).len();
    // Split by motion: the samples of one tree are alike, and two files may hold the same task.
    let samples = || data.iter().flat_map(|(_, d)| d.samples());
    let mut order: Vec<u64> = samples().map(|(motion, _)| motion).collect();
    order.sort_unstable();
    order.dedup();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    order.shuffle(&mut rng);
    let held = ((order.len() as f64) * settings.validation).round() as usize;
    let held = held.min(order.len().saturating_sub(1));
    let val_tasks: std::collections::HashSet<u64> = order[..held].iter().copied().collect();
    let (mut val, mut fit_set) = (Vec::new(), Vec::new());
    for (motion, sample) in samples() {
        if val_tasks.contains(&motion) {
            val.push(sample);
        } else {
            fit_set.push(sample);
        }
    }
    let norm = Normalization::of(fit_set.iter().map(|s| &s.goal));
    let ctx = Fit {
        settings,
        norm: &norm,
        actions,
    };
    let (classifier, classifier_report) = ctx.run(NetKind::Classifier, &fit_set, &val, log)?;
    let gate_on = if val.is_empty() { &fit_set } else { &val };
    let gate = ctx.gate(&classifier, gate_on)?;
    let (policy_value, policy_value_report) = ctx.run(
        NetKind::PolicyValue,
        &positives(&fit_set),
        &positives(&val),
        log,
    )?;
    let info = ModelInfo {
        fingers,
        regions,
        goal_horizon: horizon,
        training: settings.clone(),
        data: DataSummary {
            files: data.iter().map(|(f, _)| f.display().to_string()).collect(),
            settings: data.iter().map(|(_, d)| d.settings.clone()).collect(),
            tasks: tasks().count(),
            samples: samples().count(),
            positives: samples().filter(|(_, s)| s.positive()).count(),
            validation_tasks: held,
        },
        classifier: classifier_report,
        gate,
        policy_value: policy_value_report,
        normalization: norm,
    };
    Ok(Model {
        info,
        classifier,
        policy_value,
    })
}

/// The samples the policy-value network trains on: positive, with a policy target.
fn positives<'a>(v: &[&'a Sample]) -> Vec<&'a Sample> {
    v.iter()
        .copied()
        .filter(|s| s.positive() && !s.policy.is_empty())
        .collect()
}

/// What fitting one network needs.
struct Fit<'a> {
    settings: &'a TrainSettings,
    norm: &'a Normalization,
    actions: usize,
}

impl Fit<'_> {
    /// Trains one network with early stopping; returns the best epoch's weights.
    fn run(
        &self,
        kind: NetKind,
        fit_set: &[&Sample],
        val: &[&Sample],
        log: &mut dyn FnMut(&EpochLog),
    ) -> Result<(Net, FitReport), LearnError> {
        let s = self.settings;
        let seed = s.seed ^ (kind as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let net = Net::init(kind, &s.net, self.actions, seed)?;
        let best = net.snapshot()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let npos = fit_set.iter().filter(|x| x.positive()).count();
        let weight = if s.weight_positives && npos > 0 && kind == NetKind::Classifier {
            (fit_set.len() - npos) as f64 / npos as f64
        } else {
            1.0
        };
        let mut report = FitReport {
            samples: fit_set.len(),
            validation_samples: val.len(),
            positive_weight: weight,
            ..FitReport::default()
        };
        if fit_set.is_empty() {
            return Ok((best, report));
        }
        let mut opt = AdamW::new(
            net.vars(),
            ParamsAdamW {
                lr: s.learning_rate,
                weight_decay: 0.0,
                ..ParamsAdamW::default()
            },
        )?;
        let mut order: Vec<usize> = (0..fit_set.len()).collect();
        let mut best_loss = f64::INFINITY;
        let mut since = 0;
        for epoch in 1..=s.epochs {
            order.shuffle(&mut rng);
            let t0 = std::time::Instant::now();
            let mut total = 0.0;
            for chunk in order.chunks(s.batch) {
                let rows: Vec<&Sample> = chunk.iter().map(|&i| fit_set[i]).collect();
                let loss = self.loss(&net, &rows, weight, Some(&mut rng))?;
                opt.backward_step(&loss.0)?;
                total += loss.1 * rows.len() as f64;
            }
            let seconds = t0.elapsed().as_secs_f64();
            let train_loss = total / fit_set.len() as f64;
            let score = if val.is_empty() {
                let mut sc = self.score(&net, fit_set, weight)?;
                sc.loss = train_loss;
                sc
            } else {
                self.score(&net, val, weight)?
            };
            let improved = score.loss < best_loss - 1e-9;
            if improved {
                best_loss = score.loss;
                best.copy_from(&net)?;
                since = 0;
                report.best_epoch = epoch;
                report.validation_loss = score.loss;
                report.validation_accuracy = score.accuracy;
                report.train_loss = train_loss;
            } else {
                since += 1;
            }
            report.epochs = epoch;
            log(&EpochLog {
                net: kind,
                epoch,
                train_loss,
                validation_loss: score.loss,
                validation_accuracy: score.accuracy,
                best: improved,
                seconds,
            });
            if since >= s.patience {
                break;
            }
        }
        Ok((best, report))
    }

    /// The lowest threshold ≥ 0.5 on the classifier's probability at which the samples called
    /// positive are positive at least `gate_precision` of the time (1.0 if none is).
    fn gate(&self, net: &Net, rows: &[&Sample]) -> Result<f64, LearnError> {
        let mut scored = Vec::with_capacity(rows.len());
        for chunk in rows.chunks(1024) {
            let z: Vec<f32> = net
                .forward(&self.batch(chunk)?, None)?
                .head
                .flatten_all()?
                .to_vec1()?;
            for (s, z) in chunk.iter().zip(z) {
                scored.push((1.0 / (1.0 + (-(z as f64)).exp()), s.positive()));
            }
        }
        // Highest probability first: every prefix is "called positive" at its last threshold.
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (mut hits, mut gate) = (0usize, 1.0);
        for (k, &(p, positive)) in scored.iter().enumerate() {
            hits += positive as usize;
            if p < 0.5 {
                break;
            }
            if hits as f64 >= self.settings.gate_precision * (k + 1) as f64 {
                gate = p;
            }
        }
        Ok(gate)
    }

    fn batch(&self, rows: &[&Sample]) -> Result<Batch, LearnError> {
        let views: Vec<StateView> = rows
            .iter()
            .map(|s| StateView {
                modes: &s.modes,
                goal: &s.goal,
                legal: &s.legal,
            })
            .collect();
        Batch::new(&views, self.actions, self.norm)
    }

    /// The loss tensor of a mini-batch and its value.
    fn loss(
        &self,
        net: &Net,
        rows: &[&Sample],
        weight: f64,
        dropout: Option<&mut ChaCha8Rng>,
    ) -> Result<(Tensor, f64), LearnError> {
        let batch = self.batch(rows)?;
        let out = net.forward(&batch, dropout)?;
        let dev = out.head.device().clone();
        let n = rows.len();
        let loss = match net.kind {
            NetKind::Classifier => {
                let y: Vec<f32> = rows.iter().map(|s| s.positive() as u8 as f32).collect();
                let w: Vec<f32> = y
                    .iter()
                    .map(|&y| if y > 0.5 { weight as f32 } else { 1.0 })
                    .collect();
                let wsum: f32 = w.iter().sum();
                let y = Tensor::from_vec(y, (n, 1), &dev)?;
                let w = Tensor::from_vec(w, (n, 1), &dev)?;
                let z = &out.head;
                // Binary cross-entropy from logits: softplus(z) − y·z, softplus written stably.
                let softplus = (z.relu()? + ((z.abs()?.neg()?.exp()? + 1.0)?.log()?))?;
                let bce = (softplus - (z * &y)?)?;
                ((bce * w)?.sum_all()? / wsum as f64)?
            }
            NetKind::PolicyValue => {
                let mut target = vec![0f32; n * self.actions];
                for (i, s) in rows.iter().enumerate() {
                    for (&a, &p) in s.legal.iter().zip(&s.policy) {
                        target[i * self.actions + a as usize] = p;
                    }
                }
                let target = Tensor::from_vec(target, (n, self.actions), &dev)?;
                let ce = (target * &out.head)?.sum(D::Minus1)?.neg()?.mean_all()?;
                let q: Vec<f32> = rows.iter().map(|s| s.value).collect();
                let q = Tensor::from_vec(q, (n, 1), &dev)?;
                let v = out
                    .value
                    .as_ref()
                    .expect("the policy-value net has a value");
                let mse = (v - q)?.sqr()?.mean_all()?;
                (ce + mse)?
            }
        };
        let value = loss.to_scalar::<f32>()? as f64;
        Ok((loss, value))
    }

    /// Loss and accuracy over `rows` (no dropout).
    fn score(&self, net: &Net, rows: &[&Sample], weight: f64) -> Result<Score, LearnError> {
        let mut loss = 0.0;
        let (mut hits, mut tp, mut pos, mut tn, mut neg) = (0usize, 0usize, 0usize, 0usize, 0usize);
        for chunk in rows.chunks(1024) {
            loss += self.loss(net, chunk, weight, None)?.1 * chunk.len() as f64;
            let out = net.forward(&self.batch(chunk)?, None)?;
            match net.kind {
                NetKind::Classifier => {
                    let z: Vec<f32> = out.head.flatten_all()?.to_vec1()?;
                    for (s, z) in chunk.iter().zip(z) {
                        if s.positive() {
                            pos += 1;
                            tp += (z > 0.0) as usize;
                        } else {
                            neg += 1;
                            tn += (z <= 0.0) as usize;
                        }
                    }
                }
                NetKind::PolicyValue => {
                    let pred = out.head.argmax(D::Minus1)?.to_vec1::<u32>()?;
                    for (s, p) in chunk.iter().zip(pred) {
                        let best = s
                            .policy
                            .iter()
                            .enumerate()
                            .max_by(|a, b| a.1.total_cmp(b.1))
                            .map(|(k, _)| s.legal[k] as u32);
                        hits += (best == Some(p)) as usize;
                    }
                }
            }
        }
        let rate = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { 1.0 };
        let accuracy = match net.kind {
            NetKind::Classifier => 0.5 * (rate(tp, pos) + rate(tn, neg)),
            NetKind::PolicyValue => rate(hits, rows.len()),
        };
        Ok(Score {
            loss: loss / rows.len().max(1) as f64,
            accuracy,
        })
    }
}
