//! Training (SPEC §5): the value classifier and the policy-value network, seeded, from drawn
//! weights or on from an earlier model's (a later self-play round, [`fine_tune`]).
//!
//! The classifier trains on every sample with positives weighted by the class ratio, the
//! policy-value network on the positive samples only; Adam, mini-batches, a validation split by
//! task, early stopping on the validation loss.

use super::completion::{Label, read_labels};
use super::data::{Dataset, Sample, TaskRecord, unsettled};
use super::error::{DataFault, LearnError, ModelFault};
use super::features::{ActionSpace, recent};
use super::infer::sigmoid;
use super::model::{Model, ModelInfo};
use super::net::{Batch, Net, NetKind, Normalization, StateView};
use super::records::{ClassifierLabels, DataSummary, FitReport, TrainSettings};
use candle_core::{D, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::HashSet;
use std::path::PathBuf;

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

/// Trains both networks on the datasets (each with the file it was read from).
pub fn train(
    data: &[Dataset],
    settings: &TrainSettings,
    log: &mut dyn FnMut(&EpochLog),
) -> Result<Model, LearnError> {
    settings.validate()?;
    let hand = Hand::common(data)?;
    let split = Split::new(data, settings, None);
    let norm = Normalization::of(split.fit.iter().map(|s| &s.goal), settings.goal_encoding);
    fit_both(data, settings, hand, split, norm, None, log)
}

/// Trains both networks further from the weights of `start` (read from `start_file`): a later
/// self-play round. The networks keep its layer sizes, goal encoding, history window and goal
/// normalisation (the settings' own are replaced by its; dropout, step size and the rest are
/// the settings'). The motions it held out stay held out: data files it was trained on are
/// split as it split them (they must be the same data: tasks and samples as it records), the
/// other files' motions by the settings' seed. Its weights are epoch 0 of each network, kept
/// when no epoch of the new training scores better on the validation samples.
pub fn fine_tune(
    data: &[Dataset],
    settings: &TrainSettings,
    start: &Model,
    start_file: &std::path::Path,
    log: &mut dyn FnMut(&EpochLog),
) -> Result<Model, LearnError> {
    let settings = with_start_layers(settings, start);
    settings.validate()?;
    let hand = Hand::common(data)?;
    let bad = |field, reason| LearnError::Model {
        file: start_file.to_path_buf(),
        field,
        reason,
    };
    let theirs = Hand {
        fingers: start.info.fingers,
        regions: start.info.regions,
        goal_horizon: start.info.goal_horizon,
    };
    for (field, what, model, data_value) in [
        ("info.fingers", "fingers", theirs.fingers, hand.fingers),
        ("info.regions", "regions", theirs.regions, hand.regions),
        (
            "info.goal_horizon",
            "goal-horizon steps",
            theirs.goal_horizon,
            hand.goal_horizon,
        ),
    ] {
        if model != data_value {
            let data = data[0].file.display().to_string();
            return Err(bad(
                field,
                ModelFault::OtherData {
                    model,
                    what,
                    data,
                    data_value,
                },
            ));
        }
    }
    let seen = StartSplit::of(data, start).map_err(|reason| bad("info.data", reason))?;
    let split = Split::new(data, &settings, Some(seen));
    let norm = start.info.normalization.clone();
    fit_both(data, &settings, hand, split, norm, Some(start), log)
}

/// `settings` with the layer sizes, goal encoding and history window of `start` (the dropout
/// stays the settings').
fn with_start_layers(settings: &TrainSettings, start: &Model) -> TrainSettings {
    let from = &start.info.training;
    TrainSettings {
        goal_encoding: from.goal_encoding,
        history: from.history,
        net: super::net::NetConfig {
            dropout: settings.net.dropout,
            ..from.net.clone()
        },
        ..settings.clone()
    }
}

/// States whose label is known, each with its task's motion seed, and the files they came from.
#[derive(Debug, Clone, Default)]
pub struct KnownStates {
    /// Motion seed and sample (positive: feasible) of each state.
    pub states: Vec<(u64, Sample)>,
    /// The completion-labels files read (`calibrate --labels-out`), as given.
    pub labels: Vec<String>,
    /// The datasets read (`collect`), as given.
    pub data: Vec<String>,
}

impl KnownStates {
    /// The known states of completion-labels files (the unknown ones left out) and of
    /// datasets: each sample the collecting search settled ([`Sample::label`]), the rest left
    /// out, since the budget, not the state, may be why no feasible completion was found.
    pub fn read(labels: &[PathBuf], data: &[PathBuf]) -> Result<Self, LearnError> {
        let mut known = Self::default();
        for file in labels {
            let read = read_labels(file)?;
            known.states.extend(
                read.iter()
                    .filter_map(|l| l.sample().map(|s| (l.motion, s))),
            );
            known.labels.push(file.display().to_string());
        }
        for file in data {
            let set = Dataset::load(file)?;
            if !set.settled {
                return Err(unsettled(file));
            }
            known.states.extend(
                (set.samples())
                    .filter(|m| m.sample.label() != Label::Unknown)
                    .map(|m| (m.motion, m.sample.clone())),
            );
            known.data.push(file.display().to_string());
        }
        Ok(known)
    }
}

/// The model `start` with its classifier trained on from its weights on the `known` states
/// and its gate set again on the held-out motions' states, the policy-value network and everything else kept. The start's
/// layers, goal reading and normalisation are kept; `settings` gives the seed, epochs, step
/// size, patience, validation share, class weighting and gate precision.
pub fn retrain_classifier(
    start: &Model,
    known: &KnownStates,
    settings: &TrainSettings,
    log: &mut dyn FnMut(&EpochLog),
) -> Result<Model, LearnError> {
    let settings = TrainSettings {
        start: None,
        keep_classifier: false,
        ..with_start_layers(settings, start)
    };
    settings.validate()?;
    let files = || known.labels.iter().chain(&known.data).cloned();
    let known_states = &known.states;
    if known_states.is_empty() {
        return Err(LearnError::NoLabels(files().map(PathBuf::from).collect()));
    }
    let actions = ActionSpace::new(start.info.fingers, start.info.regions).len();
    if let Some((k, _)) = (known_states.iter().enumerate()).find(|(_, (_, s))| {
        s.modes
            .iter()
            .chain(&s.legal)
            .any(|&a| a as usize >= actions)
    }) {
        return Err(LearnError::Data {
            file: PathBuf::from(files().collect::<Vec<_>>().join(",")),
            line: 0,
            reason: DataFault::Field {
                field: format!("state {k}: modes / legal"),
                reason: format!("not one of the model's {actions} modes"),
            },
        });
    }
    let held = held_out(
        known_states.iter().map(|(m, _)| *m).collect(),
        settings.seed,
        settings.validation,
    );
    let (mut fit, mut validation) = (Vec::new(), Vec::new());
    for (motion, s) in known_states {
        match held.contains(motion) {
            true => validation.push(s),
            false => fit.push(s),
        }
    }
    let ctx = Fit {
        settings: &settings,
        norm: &start.info.normalization,
        actions,
    };
    let fitted = ctx.run(
        NetKind::Classifier,
        &fit,
        &validation,
        Some(&start.classifier),
        log,
    )?;
    let gate_on = if validation.is_empty() {
        &fit
    } else {
        &validation
    };
    let gate = ctx.gate(&fitted.net, gate_on)?;
    let info = ModelInfo {
        classifier: fitted.report,
        gate,
        classifier_labels: Some(ClassifierLabels {
            files: known.labels.clone(),
            data: known.data.clone(),
            states: known_states.len(),
            feasible: known_states.iter().filter(|(_, s)| s.positive()).count(),
            validation_tasks: held.len(),
            training: settings,
        }),
        ..start.info.clone()
    };
    Ok(Model {
        info,
        classifier: fitted.net,
        policy_value: start.policy_value.snapshot()?,
    })
}

/// Fits the classifier, sets its gate and fits the policy-value network: from drawn weights,
/// or from `start`'s networks (with `keep_classifier`, its classifier and gate as they are).
fn fit_both(
    data: &[Dataset],
    settings: &TrainSettings,
    hand: Hand,
    split: Split<'_>,
    norm: Normalization,
    start: Option<&Model>,
    log: &mut dyn FnMut(&EpochLog),
) -> Result<Model, LearnError> {
    let ctx = Fit {
        settings,
        norm: &norm,
        actions: ActionSpace::new(hand.fingers, hand.regions).len(),
    };
    let (classifier, gate) = match start.filter(|_| settings.keep_classifier) {
        Some(kept) => {
            let net = kept.classifier.snapshot()?;
            let report = kept.info.classifier.clone();
            (Fitted { net, report }, kept.info.gate)
        }
        None => {
            let from = start.map(|m| &m.classifier);
            let fitted = ctx.run(
                NetKind::Classifier,
                &split.fit,
                &split.validation,
                from,
                log,
            )?;
            let gate_on = if split.validation.is_empty() {
                &split.fit
            } else {
                &split.validation
            };
            let gate = ctx.gate(&fitted.net, gate_on)?;
            (fitted, gate)
        }
    };
    let policy_value = ctx.run(
        NetKind::PolicyValue,
        &positives(&split.fit),
        &positives(&split.validation),
        start.map(|m| &m.policy_value),
        log,
    )?;
    let info = ModelInfo {
        fingers: hand.fingers,
        regions: hand.regions,
        goal_horizon: hand.goal_horizon,
        training: settings.clone(),
        data: summary(data, split.held_tasks),
        classifier: classifier.report,
        gate,
        policy_value: policy_value.report,
        normalization: norm,
        classifier_labels: None,
    };
    Ok(Model {
        info,
        classifier: classifier.net,
        policy_value: policy_value.net,
    })
}

/// What every task of the data must share: the hand, the object's regions, the goal horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Hand {
    fingers: usize,
    regions: usize,
    goal_horizon: usize,
}

impl Hand {
    /// The first task's, refused if another task differs.
    fn common(data: &[Dataset]) -> Result<Self, LearnError> {
        let mut tasks = data
            .iter()
            .flat_map(|d| d.tasks.iter().map(move |t| (&d.file, t)));
        let of = |t: &TaskRecord| Hand {
            fingers: t.fingers,
            regions: t.regions,
            goal_horizon: t.goal_horizon,
        };
        let Some((_, first)) = tasks.next() else {
            return Err(LearnError::NoTasks(
                data.iter().map(|d| d.file.clone()).collect(),
            ));
        };
        let hand = of(first);
        match tasks.find(|(_, t)| of(t) != hand) {
            Some((file, t)) => Err(LearnError::Data {
                file: file.clone(),
                line: 0,
                reason: DataFault::MixedTasks(t.index),
            }),
            None => Ok(hand),
        }
    }
}

/// The samples split by motion: the samples of one tree are alike, and two files may hold the
/// same task, so every motion goes to one side.
struct Split<'a> {
    fit: Vec<&'a Sample>,
    validation: Vec<&'a Sample>,
    held_tasks: usize,
}

impl<'a> Split<'a> {
    /// Holds out the settings' `validation` share of the motions (at least one left to fit),
    /// drawn with its seed; with `start`, the files a start model was trained on keep its split
    /// and only the other files' motions are drawn.
    fn new(data: &'a [Dataset], settings: &TrainSettings, start: Option<StartSplit>) -> Self {
        let (mut held_out, mut held) = (HashSet::new(), 0);
        let drawn: Vec<&Dataset> = match &start {
            Some(seen) => {
                held_out.extend(seen.held_out.iter().copied());
                held += seen.held_out.len();
                (data.iter().enumerate())
                    .filter(|(i, _)| !seen.files.contains(i))
                    .map(|(_, d)| d)
                    .collect()
            }
            None => data.iter().collect(),
        };
        let own = held_out_motions(&drawn, settings.seed, settings.validation);
        held += own.len();
        held_out.extend(own);
        let (mut validation, mut fit) = (Vec::new(), Vec::new());
        for s in data.iter().flat_map(|d| d.samples()) {
            if held_out.contains(&s.motion) {
                validation.push(s.sample);
            } else {
                fit.push(s.sample);
            }
        }
        Self {
            fit,
            validation,
            held_tasks: held,
        }
    }
}

/// The `share` of the motions of `data` held out for validation (at least one left to fit),
/// drawn with `seed`.
fn held_out_motions(data: &[&Dataset], seed: u64, share: f64) -> HashSet<u64> {
    let motions = data.iter().flat_map(|d| d.samples()).map(|s| s.motion);
    held_out(motions.collect(), seed, share)
}

/// The `share` of the distinct `motions` held out (at least one left), drawn with `seed`.
fn held_out(mut order: Vec<u64>, seed: u64, share: f64) -> HashSet<u64> {
    order.sort_unstable();
    order.dedup();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    order.shuffle(&mut rng);
    let held = ((order.len() as f64) * share).round() as usize;
    let held = held.min(order.len().saturating_sub(1));
    order[..held].iter().copied().collect()
}

/// The split a start model made of its own data files, where they are among the data.
struct StartSplit {
    /// Indices of its data files in the data.
    files: Vec<usize>,
    /// The motions it held out.
    held_out: HashSet<u64>,
}

impl StartSplit {
    /// Finds the start model's data files among `data` by the collection settings it records
    /// (the same collection under another path is found); either all of them or none must be
    /// there, with the tasks and samples it records.
    fn of(data: &[Dataset], start: &Model) -> Result<Self, ModelFault> {
        let record = &start.info.data;
        let files: Vec<usize> = (data.iter().enumerate())
            .filter(|(_, d)| record.settings.contains(&d.settings))
            .map(|(i, _)| i)
            .collect();
        let theirs: Vec<&Dataset> = files.iter().map(|&i| &data[i]).collect();
        if files.is_empty() {
            return Ok(Self {
                files,
                held_out: HashSet::new(),
            });
        }
        let tasks: usize = theirs.iter().map(|d| d.tasks.len()).sum();
        let samples: usize = theirs.iter().map(|d| d.samples().count()).sum();
        if files.len() != record.files.len() || tasks != record.tasks || samples != record.samples {
            return Err(ModelFault::OtherStartData {
                files: record.files.join(", "),
                tasks: record.tasks,
                samples: record.samples,
                given_tasks: tasks,
                given_samples: samples,
            });
        }
        let training = &start.info.training;
        Ok(Self {
            files,
            held_out: held_out_motions(&theirs, training.seed, training.validation),
        })
    }
}

/// The data part of the model's record.
fn summary(data: &[Dataset], validation_tasks: usize) -> DataSummary {
    let samples = || data.iter().flat_map(|d| d.samples());
    DataSummary {
        files: data.iter().map(|d| d.file.display().to_string()).collect(),
        settings: data.iter().map(|d| d.settings.clone()).collect(),
        tasks: data.iter().map(|d| d.tasks.len()).sum(),
        samples: samples().count(),
        positives: samples().filter(|s| s.sample.positive()).count(),
        validation_tasks,
    }
}

/// The samples the policy-value network trains on: positive, with a policy target.
fn positives<'a>(v: &[&'a Sample]) -> Vec<&'a Sample> {
    v.iter()
        .copied()
        .filter(|s| s.positive() && !s.policy.is_empty())
        .collect()
}

/// A trained network and how its fit went.
struct Fitted {
    net: Net,
    report: FitReport,
}

/// A mini-batch's loss: the tensor to step on and its value.
struct Loss {
    tensor: Tensor,
    value: f64,
}

/// Loss and accuracy of a network on some samples.
struct Score {
    loss: f64,
    accuracy: f64,
}

/// Batches per window of states sorted by length (`TrainSettings::length_batches`).
const LENGTH_WINDOW: usize = 32;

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
        start: Option<&Net>,
        log: &mut dyn FnMut(&EpochLog),
    ) -> Result<Fitted, LearnError> {
        let s = self.settings;
        let seed = s.seed ^ (kind as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let net = match start {
            Some(from) => from.snapshot()?,
            None => Net::init(kind, &s.net, self.actions, seed)?,
        };
        let best = net.snapshot()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let weight = self.positive_weight(kind, fit_set);
        let mut report = FitReport {
            samples: fit_set.len(),
            validation_samples: val.len(),
            positive_weight: weight,
            ..FitReport::default()
        };
        if fit_set.is_empty() {
            return Ok(Fitted { net: best, report });
        }
        let params = ParamsAdamW {
            lr: s.learning_rate,
            weight_decay: s.weight_decay,
            ..ParamsAdamW::default()
        };
        let mut opt = AdamW::new(net.vars(), params)?;
        let mut order: Vec<usize> = (0..fit_set.len()).collect();
        let (mut best_loss, mut since) = (f64::INFINITY, 0);
        if start.is_some() {
            // Epoch 0: the start model's weights, the score to beat.
            let train_loss = self.score(&net, fit_set, weight)?.loss;
            let score = self.validation_score(&net, fit_set, val, weight, train_loss)?;
            best_loss = score.loss;
            report.validation_loss = score.loss;
            report.validation_accuracy = score.accuracy;
            report.train_loss = train_loss;
            log(&EpochLog {
                net: kind,
                epoch: 0,
                train_loss,
                validation_loss: score.loss,
                validation_accuracy: score.accuracy,
                best: true,
                seconds: 0.0,
            });
        }
        for epoch in 1..=s.epochs {
            order.shuffle(&mut rng);
            let t0 = std::time::Instant::now();
            let train_loss = self.epoch(&net, &mut opt, &order, fit_set, weight, &mut rng)?;
            let seconds = t0.elapsed().as_secs_f64();
            let score = self.validation_score(&net, fit_set, val, weight, train_loss)?;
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
        Ok(Fitted { net: best, report })
    }

    /// Weight of a positive sample in the loss: the class ratio for the classifier (when
    /// weighting is on and there are positives), else 1.
    fn positive_weight(&self, kind: NetKind, fit_set: &[&Sample]) -> f64 {
        let npos = fit_set.iter().filter(|x| x.positive()).count();
        if self.settings.weight_positives && npos > 0 && kind == NetKind::Classifier {
            (fit_set.len() - npos) as f64 / npos as f64
        } else {
            1.0
        }
    }

    /// One pass over the shuffled `order` of `fit_set` in mini-batches; the mean loss.
    fn epoch(
        &self,
        net: &Net,
        opt: &mut AdamW,
        order: &[usize],
        fit_set: &[&Sample],
        weight: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<f64, LearnError> {
        let mut total = 0.0;
        for chunk in self.batches(order, fit_set, rng) {
            let rows: Vec<&Sample> = chunk.iter().map(|&i| fit_set[i]).collect();
            let loss = self.loss(net, &rows, weight, Some(&mut *rng))?;
            opt.backward_step(&loss.tensor)?;
            total += loss.value * rows.len() as f64;
        }
        Ok(total / fit_set.len() as f64)
    }

    /// The mini-batches of one epoch from its shuffled `order`: consecutive runs of it, or with
    /// `length_batches` runs of states of similar length in shuffled order.
    fn batches(
        &self,
        order: &[usize],
        fit_set: &[&Sample],
        rng: &mut ChaCha8Rng,
    ) -> Vec<Vec<usize>> {
        let size = self.settings.batch;
        if !self.settings.length_batches {
            return order.chunks(size).map(<[usize]>::to_vec).collect();
        }
        let mut batches = Vec::new();
        for window in order.chunks(size * LENGTH_WINDOW) {
            let mut w = window.to_vec();
            w.sort_by_key(|&i| recent(&fit_set[i].modes, self.settings.history).len());
            batches.extend(w.chunks(size).map(<[usize]>::to_vec));
        }
        batches.shuffle(rng);
        batches
    }

    /// The score early stopping looks at: on `val`, or with nothing held out the training
    /// loss and the accuracy on `fit_set`.
    fn validation_score(
        &self,
        net: &Net,
        fit_set: &[&Sample],
        val: &[&Sample],
        weight: f64,
        train_loss: f64,
    ) -> Result<Score, LearnError> {
        if val.is_empty() {
            let score = self.score(net, fit_set, weight)?;
            Ok(Score {
                loss: train_loss,
                ..score
            })
        } else {
            self.score(net, val, weight)
        }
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
                scored.push(Called {
                    probability: sigmoid(z as f64),
                    positive: s.positive(),
                });
            }
        }
        // Highest probability first: every prefix is "called positive" at its last threshold.
        scored.sort_by(|a, b| b.probability.total_cmp(&a.probability));
        let (mut hits, mut gate) = (0usize, 1.0);
        for (k, called) in scored.iter().enumerate() {
            hits += called.positive as usize;
            if called.probability < 0.5 {
                break;
            }
            if hits as f64 >= self.settings.gate_precision * (k + 1) as f64 {
                gate = called.probability;
            }
        }
        Ok(gate)
    }

    fn batch(&self, rows: &[&Sample]) -> Result<Batch, LearnError> {
        let views: Vec<StateView> = rows
            .iter()
            .map(|s| StateView {
                modes: recent(&s.modes, self.settings.history),
                goal: &s.goal,
                legal: &s.legal,
            })
            .collect();
        Batch::new(&views, self.actions, self.norm)
    }

    /// The loss of a mini-batch: weighted binary cross-entropy of the classifier, or the
    /// policy's cross-entropy plus the value's squared error.
    fn loss(
        &self,
        net: &Net,
        rows: &[&Sample],
        weight: f64,
        dropout: Option<&mut ChaCha8Rng>,
    ) -> Result<Loss, LearnError> {
        let batch = self.batch(rows)?;
        let out = net.forward(&batch, dropout)?;
        let tensor = match net.kind {
            NetKind::Classifier => classifier_loss(&out.head, rows, weight)?,
            NetKind::PolicyValue => {
                let value = out
                    .value
                    .as_ref()
                    .expect("the policy-value net has a value");
                self.policy_value_loss(&out.head, value, rows)?
            }
        };
        let value = tensor.to_scalar::<f32>()? as f64;
        Ok(Loss { tensor, value })
    }

    /// Cross-entropy of the log-prior against the policy targets plus the value's mean squared
    /// error against Q.
    fn policy_value_loss(
        &self,
        log_prior: &Tensor,
        value: &Tensor,
        rows: &[&Sample],
    ) -> Result<Tensor, LearnError> {
        let dev = log_prior.device();
        let n = rows.len();
        let mut target = vec![0f32; n * self.actions];
        for (i, s) in rows.iter().enumerate() {
            for (&a, &p) in s.legal.iter().zip(&s.policy) {
                target[i * self.actions + a as usize] = p;
            }
        }
        let target = Tensor::from_vec(target, (n, self.actions), dev)?;
        let ce = (target * log_prior)?.sum(D::Minus1)?.neg()?.mean_all()?;
        let q: Vec<f32> = rows.iter().map(|s| s.value).collect();
        let q = Tensor::from_vec(q, (n, 1), dev)?;
        let mse = (value - q)?.sqr()?.mean_all()?;
        Ok((ce + mse)?)
    }

    /// Loss and accuracy over `rows` (no dropout).
    fn score(&self, net: &Net, rows: &[&Sample], weight: f64) -> Result<Score, LearnError> {
        let mut loss = 0.0;
        let mut tally = Tally::default();
        for chunk in rows.chunks(1024) {
            loss += self.loss(net, chunk, weight, None)?.value * chunk.len() as f64;
            let out = net.forward(&self.batch(chunk)?, None)?;
            match net.kind {
                NetKind::Classifier => tally.logits(chunk, &out.head)?,
                NetKind::PolicyValue => tally.priors(chunk, &out.head)?,
            }
        }
        let accuracy = match net.kind {
            NetKind::Classifier => tally.balanced_accuracy(),
            NetKind::PolicyValue => rate(tally.hits, rows.len()),
        };
        Ok(Score {
            loss: loss / rows.len().max(1) as f64,
            accuracy,
        })
    }
}

/// Binary cross-entropy from logits z, positives weighted by `weight`: softplus(z) − y·z,
/// softplus written stably, the weighted mean.
fn classifier_loss(z: &Tensor, rows: &[&Sample], weight: f64) -> Result<Tensor, LearnError> {
    let dev = z.device();
    let n = rows.len();
    let y: Vec<f32> = rows.iter().map(|s| s.positive() as u8 as f32).collect();
    let w: Vec<f32> = y
        .iter()
        .map(|&y| if y > 0.5 { weight as f32 } else { 1.0 })
        .collect();
    let wsum: f32 = w.iter().sum();
    let y = Tensor::from_vec(y, (n, 1), dev)?;
    let w = Tensor::from_vec(w, (n, 1), dev)?;
    let softplus = (z.relu()? + ((z.abs()?.neg()?.exp()? + 1.0)?.log()?))?;
    let bce = (softplus - (z * &y)?)?;
    Ok(((bce * w)?.sum_all()? / wsum as f64)?)
}

/// A sample the classifier scored, for setting the gate.
struct Called {
    probability: f64,
    positive: bool,
}

/// Counts behind the validation accuracy.
#[derive(Default)]
struct Tally {
    /// Policy-value: samples whose likeliest action is the target's.
    hits: usize,
    /// Classifier: positives called positive.
    true_positives: usize,
    /// Classifier: all positives.
    positives: usize,
    /// Classifier: negatives called negative.
    true_negatives: usize,
    /// Classifier: all negatives.
    negatives: usize,
}

impl Tally {
    /// Counts the classifier's calls (logit > 0: positive) on `rows`.
    fn logits(&mut self, rows: &[&Sample], logits: &Tensor) -> Result<(), LearnError> {
        let z: Vec<f32> = logits.flatten_all()?.to_vec1()?;
        for (s, z) in rows.iter().zip(z) {
            if s.positive() {
                self.positives += 1;
                self.true_positives += (z > 0.0) as usize;
            } else {
                self.negatives += 1;
                self.true_negatives += (z <= 0.0) as usize;
            }
        }
        Ok(())
    }

    /// Counts the rows whose likeliest action under `log_prior` is their policy target's.
    fn priors(&mut self, rows: &[&Sample], log_prior: &Tensor) -> Result<(), LearnError> {
        let pred = log_prior.argmax(D::Minus1)?.to_vec1::<u32>()?;
        for (s, p) in rows.iter().zip(pred) {
            let best = s
                .policy
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(k, _)| s.legal[k] as u32);
            self.hits += (best == Some(p)) as usize;
        }
        Ok(())
    }

    /// The mean of the rates of positives and negatives called right.
    fn balanced_accuracy(&self) -> f64 {
        0.5 * (rate(self.true_positives, self.positives)
            + rate(self.true_negatives, self.negatives))
    }
}

/// a / b, or 1 when there is nothing to count.
fn rate(a: usize, b: usize) -> f64 {
    if b > 0 { a as f64 / b as f64 } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::features::GOAL_FEATURES;

    fn sample(length: usize) -> Sample {
        Sample {
            modes: vec![0; length],
            goal: [0.0; GOAL_FEATURES],
            legal: vec![0],
            policy: vec![1.0],
            value: 0.0,
            reward: 0.0,
            exhausted: false,
        }
    }

    #[test]
    fn length_batches_hold_every_sample_once_in_batches_of_similar_length() {
        let samples: Vec<Sample> = (0..5000).map(|i| sample((i * 7919) % 48)).collect();
        let rows: Vec<&Sample> = samples.iter().collect();
        let norm = Normalization {
            encoding: Default::default(),
            mean: vec![0.0; GOAL_FEATURES],
            std: vec![1.0; GOAL_FEATURES],
        };
        let settings = TrainSettings {
            batch: 16,
            length_batches: true,
            ..TrainSettings::default()
        };
        let fit = Fit {
            settings: &settings,
            norm: &norm,
            actions: 1,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.shuffle(&mut rng);
        let batches = fit.batches(&order, &rows, &mut rng);
        let mut seen: Vec<usize> = batches.iter().flatten().copied().collect();
        seen.sort();
        assert_eq!(seen, (0..rows.len()).collect::<Vec<_>>());
        assert!(batches.iter().all(|b| !b.is_empty() && b.len() <= 16));
        // The recurrent steps a batch runs: its longest state. Lengths uniform on 0..48: a
        // plain batch of 16 runs E[max] = 47·16/17 ≈ 44 steps; a sorted window of 32 batches
        // splits the lengths into 32 bands, each batch ≈ the mean 23.5 plus its band, ≈ 24.3:
        // a ratio of ≈ 0.55.
        let steps = |bs: &[Vec<usize>]| -> usize {
            bs.iter()
                .map(|b| b.iter().map(|&i| rows[i].modes.len()).max().unwrap())
                .sum()
        };
        let plain: Vec<Vec<usize>> = order.chunks(16).map(<[usize]>::to_vec).collect();
        assert!(
            (steps(&batches) as f64) < 0.6 * steps(&plain) as f64,
            "{} against {}",
            steps(&batches),
            steps(&plain)
        );
    }
}
