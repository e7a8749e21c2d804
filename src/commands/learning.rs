//! `collect`, `train` and `calibrate`: self-play data from the search, the networks trained
//! on it, and how well the classifier's probabilities match held-out searches.

use super::CommandError;
use crate::learn::calibration::{Calibration, calibrate as measure};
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
    /// Where the Markdown report goes (none: only the returned measurements).
    pub out: Option<PathBuf>,
    /// The command line, for the report.
    pub command: String,
}

/// Measures the model's classifier on every sample of the datasets and writes the report.
pub fn calibrate(c: &CalibrateCommand) -> Result<Calibration, CommandError> {
    let model = Learned::new(Model::load(&c.model)?, "trained")?;
    let datasets = c
        .data
        .iter()
        .map(|p| Dataset::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let measured = measure(&model, &datasets)?;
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

impl fmt::Display for Calibration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&crate::report::calibration::table(self))
    }
}
