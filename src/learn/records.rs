//! What a model file records of how it was made: the collection and training settings, a summary
//! of the data and each network's fit.
//!
//! Data collection, training and model files all read these, so they sit below all three.

use super::features::GoalEncoding;
use super::net::NetConfig;
use super::tasks::{COLLECT_SCENARIO, SC_ONLY, TEST_SEED_BASE};
use crate::motion::Primitive;
use crate::settings::{Invalid, at_least_one, non_negative, positive, require};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What a collection does; stored in the dataset's first line (a resumed collection must match).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectSettings {
    /// The base scenario (only its motion is replaced).
    pub scenario: PathBuf,
    /// Number of tasks; task i uses the motion seed `seed + i` (wrapping past 2⁶⁴ − 1).
    pub tasks: usize,
    /// Segments per task (2 gives the paper's T = 96); the fewest, with `max_segments`.
    pub segments: usize,
    /// A curriculum of lengths: task i has `segments + i mod (max_segments − segments + 1)`
    /// segments. 0 (the default): every task has `segments`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub max_segments: usize,
    /// The primitives segments are drawn from (SPEC §1 ranges, uniformly per segment); empty
    /// (the default): SC only, the paper's composites.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub primitives: Vec<Primitive>,
    /// Evaluations per search (SPEC: 200).
    pub budget: usize,
    /// First motion seed; also the search seed of task i is `seed + i`.
    pub seed: u64,
    /// Temperature τ of the softmax(U/τ) selection (the authors' 0.1).
    pub temperature: f64,
    /// The model guiding the searches (a later self-play round); none: the untrained guide.
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// Also a sample of every state on a feasible evaluated sequence that the tree did not
    /// expand (default false: the tree's nodes only, as the shipped model's data). A long
    /// task's tree stays a few modes deep within the budget while its rollouts complete the
    /// rest, so its deep states (contacts held longer than any short task holds them) are
    /// otherwise never a sample. Each such state is positive, with the policy target the mode
    /// the best feasible sequence through it takes next (as for a positive node whose
    /// children were never visited) and value 0 (it was never visited).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub paths: bool,
}

impl Default for CollectSettings {
    fn default() -> Self {
        Self {
            scenario: PathBuf::from(COLLECT_SCENARIO),
            tasks: 300,
            segments: 2,
            max_segments: 0,
            primitives: Vec::new(),
            budget: 200,
            seed: 0,
            temperature: 0.1,
            model: None,
            paths: false,
        }
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

impl CollectSettings {
    /// The primitives of the tasks' composites.
    pub fn mix(&self) -> &[Primitive] {
        if self.primitives.is_empty() {
            SC_ONLY
        } else {
            &self.primitives
        }
    }

    /// Segments of task `index`.
    pub fn segments_of(&self, index: usize) -> usize {
        let spread = self.max_segments.saturating_sub(self.segments);
        self.segments + index % (spread + 1)
    }

    /// Checks every value; on failure the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        at_least_one("tasks", self.tasks)?;
        at_least_one("segments", self.segments)?;
        if self.max_segments != 0 && self.max_segments < self.segments {
            return Err(Invalid::new(
                "max_segments",
                format!(
                    "{} is fewer than segments = {} (0: every task has `segments`)",
                    self.max_segments, self.segments
                ),
            ));
        }
        at_least_one("budget", self.budget)?;
        positive("temperature", self.temperature)?;
        if self.seed.saturating_add(self.tasks as u64) > TEST_SEED_BASE {
            return Err(Invalid::new(
                "seed",
                format!("seeds from {TEST_SEED_BASE} on are kept for test tasks"),
            ));
        }
        Ok(())
    }
}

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
    /// Mini-batches of states of similar length (default false): each epoch's shuffled order
    /// is cut into windows of 32 batches, each window sorted by the number of modes chosen
    /// so far, cut into batches, and the batches shuffled. The recurrent layer runs as many
    /// steps as a batch's longest state, so on data of mixed horizons this costs a fraction;
    /// off, the shipped `sc96.json` is reproduced as it was trained.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub length_batches: bool,
    /// How the networks read the goal (default: in the world, as the paper).
    #[serde(skip_serializing_if = "GoalEncoding::is_world")]
    pub goal_encoding: GoalEncoding,
    /// The recurrent layer reads only the last this many modes chosen (default 0: every one).
    /// A model trained on short motions then reads a state deep in a long one as it read the
    /// states it was trained on, not as a history longer than any it has seen.
    #[serde(skip_serializing_if = "is_zero")]
    pub history: usize,
    /// Adam step size (default 1e-3).
    pub learning_rate: f64,
    /// AdamW's decoupled weight decay λ (default 0: plain Adam): every step shrinks each
    /// weight by learning_rate · λ of itself.
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub weight_decay: f64,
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
    /// With a start model, keep its classifier and gate as they are and train the
    /// policy-value network only (default false). The classifier labels a state positive only
    /// when an evaluation found a feasible completion through it, so on long tasks, whose
    /// trees the budget leaves shallow, it learns "negative" for want of budget and shuts its
    /// gate (`reports/learning.md`, *A second self-play round*).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub keep_classifier: bool,
    /// The model whose weights this training went on from (a later self-play round); none:
    /// weights drawn from the seed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<StartModel>,
}

/// The model a training went on from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartModel {
    /// The model file, as given to `dexplan train --start`.
    pub file: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
}

impl Default for TrainSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            epochs: 300,
            batch: 128,
            length_batches: false,
            goal_encoding: GoalEncoding::World,
            history: 0,
            learning_rate: 1e-3,
            weight_decay: 0.0,
            validation: 0.1,
            patience: 20,
            weight_positives: true,
            gate_precision: 0.9,
            net: NetConfig::default(),
            keep_classifier: false,
            start: None,
        }
    }
}

impl TrainSettings {
    /// Checks every value; on failure the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        at_least_one("epochs", self.epochs)?;
        at_least_one("batch", self.batch)?;
        positive("learning_rate", self.learning_rate)?;
        non_negative("weight_decay", self.weight_decay)?;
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
        if self.keep_classifier && self.start.is_none() {
            return Err(Invalid::new(
                "keep_classifier",
                "keeps a start model's classifier: give the model to start from",
            ));
        }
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

/// Where the training data came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSummary {
    /// The dataset files, as given to `dexplan train`.
    pub files: Vec<String>,
    /// How each was collected.
    pub settings: Vec<CollectSettings>,
    /// Tasks in it.
    pub tasks: usize,
    /// Samples in it.
    pub samples: usize,
    /// Positive samples (a feasible completion known).
    pub positives: usize,
    /// Tasks held out for validation.
    pub validation_tasks: usize,
}

/// A classifier trained again on states whose label is known (`dexplan train-classifier`):
/// completion labels and the settled states of datasets, and how it was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassifierLabels {
    /// The labels files, as given.
    pub files: Vec<String>,
    /// The dataset files whose settled states were used: each positive sample (feasible) and
    /// each exhausted one with none feasible (infeasible); absent in models trained before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub data: Vec<String>,
    /// States with a known label in them (unknown ones are not used).
    pub states: usize,
    /// Of those, feasible.
    pub feasible: usize,
    /// Motions held out for validation (and the gate).
    pub validation_tasks: usize,
    /// The settings of that training (seed, epochs, step size, patience, validation share,
    /// gate precision; the layers and goal reading are the start model's).
    pub training: TrainSettings,
}

/// How fitting one network went.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitReport {
    /// Training samples.
    pub samples: usize,
    /// Validation samples.
    pub validation_samples: usize,
    /// Weight of a positive sample in the loss (classifier: the class ratio).
    pub positive_weight: f64,
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Its training loss.
    pub train_loss: f64,
    /// Its validation loss.
    pub validation_loss: f64,
    /// Its validation accuracy (balanced for the classifier, top-1 for the policy).
    pub validation_accuracy: f64,
}
