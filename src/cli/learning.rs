//! `collect`, `train` and `calibrate`.

use super::progress_bar;
use dexplan::commands::learning::{
    CalibrateCommand, CollectCommand, TrainClassifierCommand, TrainCommand, calibrate, collect,
    train, train_classifier,
};
use dexplan::learn::completion::CompletionSettings;
use dexplan::learn::features::GoalEncoding;
use dexplan::learn::{self, CollectSettings, NetConfig, TrainSettings};
use dexplan::motion::Primitive;
use std::path::PathBuf;
use std::process::ExitCode;

/// `dexplan collect`.
#[derive(clap::Args)]
pub struct CollectArgs {
    /// Dataset file to write.
    #[arg(long, default_value = "data/sc96.jsonl")]
    out: PathBuf,
    /// Tasks (task i uses motion seed SEED + i).
    #[arg(long, default_value_t = CollectSettings::default().tasks)]
    tasks: usize,
    /// Evaluations per search.
    #[arg(long, default_value_t = CollectSettings::default().budget)]
    budget: usize,
    /// Segments per task (T = 48 per segment); the fewest, with --max-segments.
    #[arg(long, default_value_t = CollectSettings::default().segments)]
    segments: usize,
    /// A curriculum of lengths: task i has SEGMENTS + i mod (MAX_SEGMENTS − SEGMENTS + 1)
    /// segments (0: every task SEGMENTS).
    #[arg(long, default_value_t = 0)]
    max_segments: usize,
    /// Primitives each segment is drawn from, comma-separated, e.g. S,SC,R,L,P (default: SC).
    #[arg(long, value_enum, value_delimiter = ',')]
    primitives: Vec<Primitive>,
    /// First motion seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Temperature τ of the selection.
    #[arg(long, default_value_t = CollectSettings::default().temperature)]
    temperature: f64,
    /// Searches run in parallel.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Base scenario (only its motion is replaced).
    #[arg(long, default_value = learn::tasks::COLLECT_SCENARIO)]
    scenario: PathBuf,
    /// Start afresh instead of resuming.
    #[arg(long)]
    fresh: bool,
    /// Guide the searches with this model (a second self-play round).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Also a sample of every state on a feasible sequence that the tree did not expand (a
    /// long task's deep states; positive, the target the mode taken next).
    #[arg(long)]
    paths: bool,
}

impl CollectArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = CollectCommand {
            settings: CollectSettings {
                scenario: self.scenario,
                tasks: self.tasks,
                segments: self.segments,
                max_segments: self.max_segments,
                primitives: self.primitives,
                budget: self.budget,
                seed: self.seed,
                temperature: self.temperature,
                model: self.model,
                paths: self.paths,
            },
            out: self.out,
            workers: self.workers,
            fresh: self.fresh,
        };
        let bar = progress_bar(self.tasks, "tasks {elapsed} (ETA {eta}) {msg}");
        let report = collect(&command, &mut |p| {
            bar.inc(1);
            bar.set_message(format!("{} samples, {} positive", p.samples, p.positives));
        })?;
        bar.finish_and_clear();
        print!("{report}");
        Ok(ExitCode::SUCCESS)
    }
}

/// The training settings `train` and `train-classifier` share.
#[derive(clap::Args)]
struct FitArgs {
    /// Seed of the initial weights, the validation split, the shuffling and dropout.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Most epochs per network.
    #[arg(long, default_value_t = TrainSettings::default().epochs)]
    epochs: usize,
    /// Epochs without a better validation loss before stopping.
    #[arg(long, default_value_t = TrainSettings::default().patience)]
    patience: usize,
    /// Adam step size.
    #[arg(long, default_value_t = TrainSettings::default().learning_rate)]
    learning_rate: f64,
    /// Precision the classifier's gate must reach on the validation samples.
    #[arg(long, default_value_t = TrainSettings::default().gate_precision)]
    gate_precision: f64,
}

impl FitArgs {
    /// The default training settings with these.
    fn settings(&self) -> TrainSettings {
        TrainSettings {
            seed: self.seed,
            epochs: self.epochs,
            patience: self.patience,
            learning_rate: self.learning_rate,
            gate_precision: self.gate_precision,
            ..TrainSettings::default()
        }
    }
}

/// `dexplan train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// Dataset files from `collect` (repeat or comma-separate for several).
    #[arg(long, default_value = "data/sc96.jsonl", value_delimiter = ',', num_args = 1..)]
    data: Vec<PathBuf>,
    /// Model file to write.
    #[arg(long, default_value = "assets/models/sc96.json")]
    out: PathBuf,
    #[command(flatten)]
    fit: FitArgs,
    /// Mini-batch size.
    #[arg(long, default_value_t = TrainSettings::default().batch)]
    batch: usize,
    /// Batches of states of similar length (the recurrent layer runs as long as a batch's
    /// longest state; pays on data of mixed horizons).
    #[arg(long)]
    length_batches: bool,
    /// How the networks read the goal: `world` (the paper's) or `local` (without the planar
    /// position and heading).
    #[arg(long, value_enum, default_value_t = GoalEncoding::World)]
    goal_encoding: GoalEncoding,
    /// The recurrent layer reads only the last this many modes chosen (0: every one).
    #[arg(long, default_value_t = 0)]
    history: usize,
    /// Go on training from this model's weights (a later self-play round): its layer sizes,
    /// goal encoding, history and goal normalisation are kept, and of its own data files (give
    /// all or none) it keeps the motions it held out for validation.
    #[arg(long, conflicts_with_all = ["goal_encoding", "history"])]
    start: Option<PathBuf>,
    /// With --start: keep its classifier and gate and train the policy-value network only.
    #[arg(long, requires = "start")]
    keep_classifier: bool,
    /// AdamW's decoupled weight decay (0: plain Adam).
    #[arg(long, default_value_t = TrainSettings::default().weight_decay)]
    weight_decay: f64,
    /// Dropout probability of the hidden units while training.
    #[arg(long, default_value_t = TrainSettings::default().net.dropout)]
    dropout: f64,
    /// Print every epoch (default: only the improving ones and the first).
    #[arg(long)]
    verbose: bool,
}

impl TrainArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = TrainCommand {
            data: self.data,
            out: self.out,
            settings: TrainSettings {
                batch: self.batch,
                length_batches: self.length_batches,
                goal_encoding: self.goal_encoding,
                history: self.history,
                weight_decay: self.weight_decay,
                keep_classifier: self.keep_classifier,
                net: NetConfig {
                    dropout: self.dropout,
                    ..NetConfig::default()
                },
                ..self.fit.settings()
            },
            start: self.start,
        };
        let verbose = self.verbose;
        let report = train(&command, &mut |e| {
            if verbose || e.best || e.epoch == 1 {
                println!("{e}");
            }
        })?;
        print!("{report}");
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan train-classifier`.
#[derive(clap::Args)]
pub struct TrainClassifierArgs {
    /// The model whose classifier is trained on; its policy-value network is kept.
    #[arg(long, default_value = "assets/models/sc_long.json")]
    start: PathBuf,
    /// Labels files from `calibrate --labels-out` on tasks for training (repeat or
    /// comma-separate for several).
    #[arg(long, value_delimiter = ',', num_args = 1.., required_unless_present = "data")]
    labels: Vec<PathBuf>,
    /// Datasets from `collect` whose settled states are labels too: each positive sample
    /// (feasible) and each one whose search settled every completion, none feasible
    /// (infeasible); the rest are left out (repeat or comma-separate for several).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    data: Vec<PathBuf>,
    /// Where the model goes.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    fit: FitArgs,
    /// Share of the motions held out for validation and the gate.
    #[arg(long, default_value_t = TrainSettings::default().validation)]
    validation: f64,
    /// Weigh every state alike in the loss, instead of positives by the class ratio: the
    /// probabilities then estimate the share of feasible states, not a balanced one.
    #[arg(long)]
    unweighted: bool,
}

impl TrainClassifierArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = TrainClassifierCommand {
            start: self.start,
            labels: self.labels,
            data: self.data,
            out: self.out,
            settings: TrainSettings {
                validation: self.validation,
                weight_positives: !self.unweighted,
                ..self.fit.settings()
            },
        };
        let report = train_classifier(&command, &mut |e| println!("{e}"))?;
        let i = &report.model.info;
        println!(
            "classifier: best epoch {} of {}, validation balanced accuracy {:.3} (positives weighted {:.2}), gate {:.3}; trained on {} labelled states in {:.1} s; model written to {}",
            i.classifier.best_epoch,
            i.classifier.epochs,
            i.classifier.validation_accuracy,
            i.classifier.positive_weight,
            i.gate,
            i.classifier.samples,
            report.wall_s,
            report.out.display()
        );
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan calibrate`.
#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Model file.
    #[arg(long, default_value = "assets/models/sc_long.json")]
    model: PathBuf,
    /// Dataset files from `collect` on tasks the model was not trained on (repeat or
    /// comma-separate for several).
    #[arg(long, value_delimiter = ',', num_args = 1.., required = true)]
    data: Vec<PathBuf>,
    /// Write the Markdown report here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also label states by searches of their completions with this many evaluations each,
    /// and score the classifier against those labels, as it is and recalibrated.
    #[arg(long)]
    complete_budget: Option<usize>,
    /// States drawn from each task for `--complete-budget`.
    #[arg(long, default_value_t = 10)]
    states_per_task: usize,
    /// Seed of the draw and of the completion searches.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Completion searches run at once.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// With `--complete-budget`, also write every labelled state here, one JSON line each.
    #[arg(long, requires = "complete_budget")]
    labels_out: Option<PathBuf>,
}

impl CalibrateArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let files: Vec<String> = self.data.iter().map(|p| p.display().to_string()).collect();
        let mut command = format!(
            "dexplan calibrate --model {} --data {}",
            self.model.display(),
            files.join(",")
        );
        if let Some(out) = &self.out {
            command += &format!(" --out {}", out.display());
        }
        let completion = self.complete_budget.map(|budget| CompletionSettings {
            states_per_task: self.states_per_task,
            budget,
            seed: self.seed,
            workers: self.workers,
        });
        if let Some(k) = &completion {
            command += &format!(
                " --complete-budget {} --states-per-task {} --seed {} --workers {}",
                k.budget, k.states_per_task, k.seed, k.workers
            );
        }
        if let Some(path) = &self.labels_out {
            command += &format!(" --labels-out {}", path.display());
        }
        let measured = calibrate(&CalibrateCommand {
            model: self.model,
            data: self.data,
            completion,
            out: self.out.clone(),
            labels_out: self.labels_out,
            command,
        })?;
        print!("{measured}");
        if let Some(out) = &self.out {
            println!("report written to {}", out.display());
        }
        Ok(ExitCode::SUCCESS)
    }
}
