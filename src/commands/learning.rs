//! `collect`, `train` and `calibrate`: self-play data from the search, the networks trained
//! on it, and how well the classifier's probabilities match held-out searches.

use super::CommandError;
use crate::learn::calibration::{Calibrated, calibrate as measure, calibrate_completions};
use crate::learn::completion::{CompletionSettings, label_states};
use crate::learn::train::KnownStates;
use crate::learn::{
    self, CollectSettings, Dataset, EpochLog, LearnError, Learned, Model, StartModel, TaskRecord,
    TrainSettings,
};
use crate::scenario::file_digest;
use std::fmt;
use std::path::PathBuf;
use std::time::Instant;

/// What `collect` does.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectCommand {
    /// Tasks, budget, temperature, base scenario, model.
    pub settings: CollectSettings,
    /// The dataset file (resumed when it exists with the same settings).
    pub out: PathBuf,
    /// Searches run at once.
    pub workers: usize,
    /// Start afresh instead of resuming.
    pub fresh: bool,
}

/// Counts over the tasks collected so far by this call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CollectProgress {
    /// Tasks collected.
    pub tasks: usize,
    /// Samples of those tasks.
    pub samples: usize,
    /// Positive samples of those tasks.
    pub positives: usize,
    /// Tasks with a feasible sequence.
    pub feasible: usize,
}

impl CollectProgress {
    /// The counts with one more task.
    fn add(&mut self, r: &TaskRecord) {
        self.tasks += 1;
        self.samples += r.samples.len();
        self.positives += r.samples.iter().filter(|s| s.positive()).count();
        self.feasible += (r.feasible > 0) as usize;
    }
}

/// A finished collection.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectReport {
    /// What this call collected.
    pub new: CollectProgress,
    /// Tasks in the file now.
    pub in_file: usize,
    /// Wall time [s].
    pub wall_s: f64,
    /// The dataset file.
    pub out: PathBuf,
}

/// Runs the training-mode searches and appends a line per task; `each` sees the counts after
/// every task.
pub fn collect(
    c: &CollectCommand,
    each: &mut dyn FnMut(&CollectProgress),
) -> Result<CollectReport, CommandError> {
    let started = Instant::now();
    let mut new = CollectProgress::default();
    learn::collect(&c.settings, &c.out, c.workers, c.fresh, &mut |r| {
        new.add(r);
        each(&new);
    })?;
    Ok(CollectReport {
        new,
        in_file: Dataset::load(&c.out)?.tasks.len(),
        wall_s: started.elapsed().as_secs_f64(),
        out: c.out.clone(),
    })
}

impl fmt::Display for CollectReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = &self.new;
        writeln!(
            f,
            "{} tasks collected in {:.1} s ({} in the file, {} of the new ones with a feasible sequence); {} new samples, {} positive; written to {}",
            n.tasks,
            self.wall_s,
            self.in_file,
            n.feasible,
            n.samples,
            n.positives,
            self.out.display()
        )
    }
}

/// What `train` does.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainCommand {
    /// The dataset files.
    pub data: Vec<PathBuf>,
    /// The model file to write.
    pub out: PathBuf,
    /// Seed, epochs, patience, batch, step size, gate precision.
    pub settings: TrainSettings,
    /// A model to go on training from (a later self-play round; [`learn::fine_tune`]).
    pub start: Option<PathBuf>,
}

/// A trained and written model.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// The model.
    pub model: Model,
    /// Wall time [s].
    pub wall_s: f64,
    /// The model file.
    pub out: PathBuf,
}

/// Trains both networks on the datasets and writes the model; `each` sees every epoch.
pub fn train(
    c: &TrainCommand,
    each: &mut dyn FnMut(&EpochLog),
) -> Result<TrainReport, CommandError> {
    let started = Instant::now();
    let datasets = c
        .data
        .iter()
        .map(|p| Dataset::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let model = match &c.start {
        None => learn::train(&datasets, &c.settings, each)?,
        Some(file) => {
            let start = Model::load(file)?;
            let settings = TrainSettings {
                start: Some(StartModel {
                    file: file.display().to_string(),
                    sha256: file_digest(file).map_err(|e| LearnError::Io {
                        file: file.clone(),
                        source: e,
                    })?,
                }),
                ..c.settings.clone()
            };
            learn::fine_tune(&datasets, &settings, &start, file, each)?
        }
    };
    model.save(&c.out)?;
    Ok(TrainReport {
        model,
        wall_s: started.elapsed().as_secs_f64(),
        out: c.out.clone(),
    })
}

/// What `train-classifier` does.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainClassifierCommand {
    /// The model whose classifier is trained on (its policy-value network is kept).
    pub start: PathBuf,
    /// The labels files (`calibrate --labels-out`).
    pub labels: Vec<PathBuf>,
    /// Datasets (`collect`) whose settled states are labels too.
    pub data: Vec<PathBuf>,
    /// The model file to write.
    pub out: PathBuf,
    /// Seed, epochs, patience, step size, validation share, gate precision.
    pub settings: TrainSettings,
}

/// Trains the start model's classifier on from its weights on the known labels of labels files
/// and datasets, sets its gate again and writes the model; `each` sees every epoch.
pub fn train_classifier(
    c: &TrainClassifierCommand,
    each: &mut dyn FnMut(&EpochLog),
) -> Result<TrainReport, CommandError> {
    let started = Instant::now();
    let start = Model::load(&c.start)?;
    let known = KnownStates::read(&c.labels, &c.data)?;
    let model = learn::train::retrain_classifier(&start, &known, &c.settings, each)?;
    model.save(&c.out)?;
    Ok(TrainReport {
        model,
        wall_s: started.elapsed().as_secs_f64(),
        out: c.out.clone(),
    })
}

impl fmt::Display for EpochLog {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:?} epoch {:>3}: train loss {:.4}, validation loss {:.4}, accuracy {:.3} ({:.1} s){}",
            self.net,
            self.epoch,
            self.train_loss,
            self.validation_loss,
            self.validation_accuracy,
            self.seconds,
            if self.best { " *" } else { "" }
        )
    }
}

impl fmt::Display for TrainReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = &self.model.info;
        writeln!(
            f,
            "classifier: best epoch {} of {}, validation balanced accuracy {:.3} (positives weighted {:.2}), gate {:.3}; policy-value: best epoch {} of {}, validation top-1 {:.3}",
            i.classifier.best_epoch,
            i.classifier.epochs,
            i.classifier.validation_accuracy,
            i.classifier.positive_weight,
            i.gate,
            i.policy_value.best_epoch,
            i.policy_value.epochs,
            i.policy_value.validation_accuracy
        )?;
        writeln!(
            f,
            "trained on {} samples ({} positive) of {} tasks in {:.1} s; model written to {}",
            i.data.samples,
            i.data.positives,
            i.data.tasks,
            self.wall_s,
            self.out.display()
        )?;
        if i.gate >= 1.0 {
            writeln!(
                f,
                "warning: the classifier is at precision {} at no threshold from 0.5 on, so its gate is 1 and this model guides as the untrained search (uniform prior, value 0)",
                i.training.gate_precision
            )?;
        }
        Ok(())
    }
}

/// What `calibrate` does.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateCommand {
    /// The model file.
    pub model: PathBuf,
    /// The dataset files (tasks the model was not trained on).
    pub data: Vec<PathBuf>,
    /// Also label drawn states by searches of their completions and score the classifier
    /// against those labels, as it is and recalibrated (none: the datasets' labels only).
    pub completion: Option<CompletionSettings>,
    /// Where the Markdown report goes (none: only the returned measurements).
    pub out: Option<PathBuf>,
    /// Where the completion labels go, one JSON line per state (none: not written).
    pub labels_out: Option<PathBuf>,
    /// The command line, for the report.
    pub command: String,
}

/// Ridge of the recalibration fits: weak beside a few hundred states' log loss.
pub const RECALIBRATION_RIDGE: f64 = 1.0;

/// Measures the model's classifier on every sample of the datasets (and, when asked, against
/// completion labels, each printed to stderr as it comes in) and writes the report.
pub fn calibrate(c: &CalibrateCommand) -> Result<Calibrated, CommandError> {
    let model = Learned::new(Model::load(&c.model)?, "trained")?;
    let datasets = c
        .data
        .iter()
        .map(|p| Dataset::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let tree = measure(&model, &datasets)?;
    let completion = match &c.completion {
        None => None,
        Some(settings) => {
            let total: usize = (datasets.iter().flat_map(|d| &d.tasks))
                .map(|t| t.samples.len().min(settings.states_per_task))
                .sum();
            let mut n = 0;
            let labelled = label_states(&model, &datasets, settings, &mut |l| {
                n += 1;
                eprintln!(
                    "state {n}/{total}: T = {} motion {} after {} of {} modes: {:?} ({} evaluations)",
                    l.steps,
                    l.motion,
                    l.modes.len(),
                    l.planning_steps,
                    l.label,
                    l.evaluations
                );
            })?;
            let files: Vec<String> = c.data.iter().map(|p| p.display().to_string()).collect();
            let gate = model.model().info.gate;
            Some(calibrate_completions(
                settings,
                &labelled,
                &files,
                gate,
                RECALIBRATION_RIDGE,
            ))
        }
    };
    if let (Some(path), Some(completion)) = (&c.labels_out, &completion) {
        let lines: Vec<String> = (completion.labelled.iter())
            .map(|l| serde_json::to_string(l).expect("a label serialises"))
            .collect();
        super::write_file(path, &(lines.join("\n") + "\n"))?;
    }
    let measured = Calibrated { tree, completion };
    if let Some(out) = &c.out {
        let text = crate::report::calibration::markdown(
            &measured,
            &c.model.display().to_string(),
            &c.command,
        );
        super::write_file(out, &text)?;
    }
    Ok(measured)
}

impl fmt::Display for Calibrated {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&crate::report::calibration::table(&self.tree))?;
        match &self.completion {
            Some(c) => f.write_str(&crate::report::calibration::completion_table(c)),
            None => Ok(()),
        }
    }
}
