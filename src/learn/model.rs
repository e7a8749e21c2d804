//! Model files (`dexplan.model/1`: format, the training settings and data it came from, both
//! networks' weights) and the learned [`PolicyValue`]: the classifier gates the policy-value
//! network (a state it calls negative, probability at or below the model's gate, gets value 0
//! and a uniform prior), and the prior is masked to the legal actions and renormalised.

use super::LearnError;
use super::data::CollectSettings;
use super::features::{ActionSpace, goal_features};
use super::infer::Compiled;
use super::net::{Batch, Net, NetKind, Normalization, StateView, StoredTensor};
use super::train::TrainSettings;
use crate::plan::Problem;
use crate::plan::policy::{Guidance, PolicyInput, PolicyValue, Uniform};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The model format this version writes and reads.
pub const MODEL_FORMAT: &str = "dexplan.model/1";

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

/// Everything in a model file but the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelInfo {
    /// Fingers of the hand it was trained for.
    pub fingers: usize,
    /// Regions of the object.
    pub regions: usize,
    /// Steps h of the goal λ_n it was trained with.
    pub goal_horizon: usize,
    /// Training settings.
    pub training: TrainSettings,
    /// The data.
    pub data: DataSummary,
    /// The classifier's fit.
    pub classifier: FitReport,
    /// The gate: a state goes to the policy-value network when the classifier's probability is
    /// above this, else it gets the uniform prior and value 0 (set on the validation samples,
    /// see [`TrainSettings::gate_precision`]).
    pub gate: f64,
    /// The policy-value network's fit.
    pub policy_value: FitReport,
    /// Goal feature statistics of the training data.
    pub normalization: Normalization,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    format: String,
    info: ModelInfo,
    classifier: BTreeMap<String, StoredTensor>,
    policy_value: BTreeMap<String, StoredTensor>,
}

/// A trained model: both networks and where they came from.
#[derive(Debug, Clone)]
pub struct Model {
    /// Settings, data and fit.
    pub info: ModelInfo,
    /// The value classifier.
    pub classifier: Net,
    /// The policy-value network.
    pub policy_value: Net,
}

impl Model {
    /// Writes the model file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let file = ModelFile {
            format: MODEL_FORMAT.into(),
            info: self.info.clone(),
            classifier: self.classifier.store()?,
            policy_value: self.policy_value.store()?,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
        }
        let text = serde_json::to_string(&file).expect("a model serialises");
        std::fs::write(path, text).map_err(|e| LearnError::io(path, e))
    }

    /// Reads a model file; a corrupt file, another format or weights that do not fit the
    /// layer sizes are errors naming the field.
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let bad = |field: &str, reason: String| LearnError::Model {
            file: path.to_path_buf(),
            field: field.into(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
        #[derive(Deserialize)]
        struct Format {
            format: Option<String>,
        }
        let format = serde_json::from_str::<Format>(&text)
            .map_err(|e| bad("format", format!("not a model file: {e}")))?
            .format
            .ok_or_else(|| bad("format", "missing: not a model file".into()))?;
        if format != MODEL_FORMAT {
            return Err(bad(
                "format",
                format!("`{format}`, this dexplan reads `{MODEL_FORMAT}`"),
            ));
        }
        let file: ModelFile =
            serde_json::from_str(&text).map_err(|e| bad("(file)", format!("corrupt: {e}")))?;
        let info = file.info;
        let actions = ActionSpace::new(info.fingers, info.regions).len();
        if info.normalization.mean.len() != super::features::GOAL_FEATURES
            || info.normalization.std.len() != super::features::GOAL_FEATURES
        {
            return Err(bad(
                "info.normalization",
                "needs one mean and one deviation per goal feature".into(),
            ));
        }
        let net = |kind, stored: &BTreeMap<String, StoredTensor>, field: &str| {
            Net::restore(kind, &info.training.net, actions, stored).map_err(|r| bad(field, r))
        };
        let classifier = net(NetKind::Classifier, &file.classifier, "classifier")?;
        let policy_value = net(NetKind::PolicyValue, &file.policy_value, "policy_value")?;
        Ok(Self {
            info,
            classifier,
            policy_value,
        })
    }

    /// Refuses a task the model was not trained for (another hand, object regions or goal
    /// horizon).
    pub fn check_task(&self, problem: &Problem, path: &Path) -> Result<(), LearnError> {
        let task = &problem.task;
        let bad = |field: &str, model: usize, task_value: usize, what: &str| LearnError::Model {
            file: path.to_path_buf(),
            field: field.into(),
            reason: format!(
                "the model was trained for {model} {what}, task `{}` has {task_value}",
                task.name
            ),
        };
        let i = &self.info;
        if i.fingers != task.fingers.len() {
            return Err(bad(
                "info.fingers",
                i.fingers,
                task.fingers.len(),
                "fingers",
            ));
        }
        if i.regions != task.regions.len() {
            return Err(bad(
                "info.regions",
                i.regions,
                task.regions.len(),
                "regions",
            ));
        }
        let h = problem.settings().mcts.goal_horizon;
        if i.goal_horizon != h {
            return Err(bad(
                "info.goal_horizon",
                i.goal_horizon,
                h,
                "goal-horizon steps",
            ));
        }
        Ok(())
    }

    /// The classifier's probability that the state has a feasible completion, the prior over
    /// the whole action space (illegal actions 0) and the value.
    pub fn predict(&self, state: &StateView) -> Result<(f64, Vec<f64>, f64), LearnError> {
        let actions = self.policy_value.actions;
        let batch = Batch::new(
            std::slice::from_ref(state),
            actions,
            &self.info.normalization,
        )?;
        let z = self.classifier.forward(&batch, None)?.head.flatten_all()?;
        let p = 1.0 / (1.0 + (-(z.to_vec1::<f32>()?[0] as f64)).exp());
        let out = self.policy_value.forward(&batch, None)?;
        let logp: Vec<f32> = out.head.flatten_all()?.to_vec1()?;
        let mut prior: Vec<f64> = logp.iter().map(|&l| (l as f64).exp()).collect();
        for (a, x) in prior.iter_mut().enumerate() {
            if !state.legal.contains(&(a as u8)) {
                *x = 0.0;
            }
        }
        let total: f64 = prior.iter().sum();
        if total > 0.0 {
            prior.iter_mut().for_each(|x| *x /= total);
        }
        let v = out.value.expect("the policy-value net has a value");
        let value = v.flatten_all()?.to_vec1::<f32>()?[0] as f64;
        Ok((p, prior, value))
    }
}

/// The learned guide of the search (single-state queries through [`Compiled`] networks).
#[derive(Debug, Clone)]
pub struct Learned {
    model: Model,
    classifier: Compiled,
    policy_value: Compiled,
    space: ActionSpace,
    name: String,
}

impl Learned {
    /// The guide of a loaded model, named for reports.
    pub fn new(model: Model, name: impl Into<String>) -> Result<Self, LearnError> {
        Ok(Self {
            classifier: Compiled::new(&model.classifier)?,
            policy_value: Compiled::new(&model.policy_value)?,
            space: ActionSpace::new(model.info.fingers, model.info.regions),
            model,
            name: name.into(),
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// As [`Model::predict`]: the classifier's probability, the prior over the whole action
    /// space (illegal actions 0) and the value.
    pub fn predict(&self, state: &StateView) -> (f64, Vec<f64>, f64) {
        let norm = &self.model.info.normalization;
        let (z, _) = self.classifier.forward(state, norm);
        let p = 1.0 / (1.0 + (-z[0]).exp());
        let (logp, value) = self.policy_value.forward(state, norm);
        let prior = logp.iter().map(|l| l.exp()).collect();
        (p, prior, value.unwrap_or(0.0))
    }
}

impl PolicyValue for Learned {
    fn guide(&self, input: &PolicyInput) -> Guidance {
        let uniform = || Uniform.guide(input);
        let (Some(modes), Some(legal)) = (
            self.space.indices(input.chosen),
            self.space.indices(input.legal.iter().copied()),
        ) else {
            return uniform();
        };
        let modes: Vec<u8> = modes.iter().map(|&m| m as u8).collect();
        let legal: Vec<u8> = legal.iter().map(|&a| a as u8).collect();
        let goal = goal_features(&input.goal);
        let state = StateView {
            modes: &modes,
            goal: &goal,
            legal: &legal,
        };
        let (p, prior, value) = self.predict(&state);
        if p <= self.model.info.gate {
            return uniform();
        }
        let prior: Vec<f64> = legal.iter().map(|&a| prior[a as usize]).collect();
        let total: f64 = prior.iter().sum();
        if total.is_finite() && total > 0.0 {
            Guidance {
                prior: prior.iter().map(|x| x / total).collect(),
                value,
            }
        } else {
            uniform()
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}

/// Loads a model file as the learned guide of a search (named "trained"), refusing a model
/// made for another hand, object or goal horizon than any of `problems`.
pub fn load_guide(path: &Path, problems: &[&Problem]) -> Result<Learned, LearnError> {
    let model = Model::load(path)?;
    for p in problems {
        model.check_task(p, path)?;
    }
    Learned::new(model, "trained")
}
