//! Model files (`dexplan.model/1`) and the learned [`PolicyValue`] that guides the search.
//!
//! A model file holds the format, the training settings and data it came from, both networks'
//! weights. In the guide the classifier gates the policy-value network (a state it calls
//! negative, probability at or below the model's gate, gets value 0 and a uniform prior), and the
//! prior is masked to the legal actions and renormalised.

use super::error::{LearnError, ModelFault};
use super::features::{ActionSpace, GOAL_FEATURES, goal_features, recent};
use super::infer::{Compiled, sigmoid};
use super::net::{Batch, Net, NetKind, Normalization, StateView, StoredTensor};
use super::records::{ClassifierLabels, DataSummary, FitReport, TrainSettings};
use crate::plan::Problem;
use crate::plan::policy::{Guidance, PolicyInput, PolicyValue, Uniform};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The model format this version writes and reads.
pub const MODEL_FORMAT: &str = "dexplan.model/1";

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
    /// Where the classifier and gate come from when they were trained again on completion
    /// labels (absent: trained with the policy-value network on `data`, or kept from `start`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub classifier_labels: Option<ClassifierLabels>,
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
        crate::atomic::write(path, text).map_err(|e| LearnError::io(path, e))
    }

    /// Reads a model file; a corrupt file, another format or weights that do not fit the
    /// layer sizes are errors naming the field.
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let bad = |field: &'static str, reason: ModelFault| LearnError::Model {
            file: path.to_path_buf(),
            field,
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
        check_format(&text).map_err(|reason| bad("format", reason))?;
        let file: ModelFile =
            serde_json::from_str(&text).map_err(|e| bad("(file)", ModelFault::Corrupt(e)))?;
        let info = file.info;
        check_info(&info).map_err(|(field, reason)| bad(field, reason))?;
        let actions = ActionSpace::new(info.fingers, info.regions).len();
        let net = |kind, stored: &BTreeMap<String, StoredTensor>, field| {
            Net::restore(kind, &info.training.net, actions, stored)
                .map_err(|fault| bad(field, ModelFault::Parameters(Box::new(fault))))
        };
        let classifier = net(NetKind::Classifier, &file.classifier, "classifier")?;
        let policy_value = net(NetKind::PolicyValue, &file.policy_value, "policy_value")?;
        Ok(Self {
            info,
            classifier,
            policy_value,
        })
    }

    /// Refuses a problem the model was not trained for (another hand, object regions or goal
    /// horizon).
    pub fn check_task(&self, problem: &Problem, path: &Path) -> Result<(), LearnError> {
        let task = &problem.task;
        let require_same = |field, model: usize, task_value: usize, what| {
            if model == task_value {
                return Ok(());
            }
            Err(LearnError::Model {
                file: path.to_path_buf(),
                field,
                reason: ModelFault::OtherTask {
                    model,
                    what,
                    task: task.name.clone(),
                    task_value,
                },
            })
        };
        let i = &self.info;
        require_same("info.fingers", i.fingers, task.fingers.len(), "fingers")?;
        require_same("info.regions", i.regions, task.regions.len(), "regions")?;
        let h = problem.settings().mcts.goal_horizon;
        require_same("info.goal_horizon", i.goal_horizon, h, "goal-horizon steps")
    }

    /// What the networks say of `state`, through candle (a batch of one).
    pub fn predict(&self, state: &StateView) -> Result<Prediction, LearnError> {
        let actions = self.policy_value.actions;
        let batch = Batch::new(
            std::slice::from_ref(state),
            actions,
            &self.info.normalization,
        )?;
        let z = self.classifier.forward(&batch, None)?.head.flatten_all()?;
        let feasible = sigmoid(z.to_vec1::<f32>()?[0] as f64);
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
        Ok(Prediction {
            feasible,
            prior,
            value,
        })
    }
}

/// Most fingers a model may be for.
const MAX_FINGERS: u64 = 8;
/// Most regions a model may be for.
const MAX_REGIONS: u64 = 64;
/// Most contact modes (samples store a mode index in one byte).
const MAX_MODES: u64 = 256;
/// Widest layer a model file may ask for.
const MAX_WIDTH: u64 = 4096;
/// Most hidden layers per network.
const MAX_LAYERS: u64 = 16;

/// A hand of `fingers` on `regions` regions that a model or a dataset can be for: each count
/// in range and their modes few enough for one-byte mode indices; on failure the count
/// (`fingers` or `regions`) and why.
pub(crate) fn check_hand(fingers: usize, regions: usize) -> Result<(), (&'static str, ModelFault)> {
    let range = |field, value: usize, max| {
        let value = value as u64;
        match (1..=max).contains(&value) {
            true => Ok(()),
            false => Err((field, ModelFault::OutOfRange { value, min: 1, max })),
        }
    };
    range("fingers", fingers, MAX_FINGERS)?;
    range("regions", regions, MAX_REGIONS)?;
    let modes = mode_count(fingers as u64, regions as u64);
    if modes > MAX_MODES {
        let fault = ModelFault::TooManyModes {
            fingers,
            regions,
            modes,
            max: MAX_MODES,
        };
        return Err(("regions", fault));
    }
    Ok(())
}

/// The counts, sizes and statistics of a model file's record, checked before anything is
/// allocated from them; on failure the field and why.
fn check_info(info: &ModelInfo) -> Result<(), (&'static str, ModelFault)> {
    let range = |field, value: usize, min, max| {
        let value = value as u64;
        match (min..=max).contains(&value) {
            true => Ok(()),
            false => Err((field, ModelFault::OutOfRange { value, min, max })),
        }
    };
    check_hand(info.fingers, info.regions).map_err(|(field, fault)| match field {
        "fingers" => ("info.fingers", fault),
        _ => ("info.regions", fault),
    })?;
    let net = &info.training.net;
    range("info.training.net.recurrent", net.recurrent, 1, MAX_WIDTH)?;
    for (field, layers) in [
        ("info.training.net.trunk", &net.trunk),
        ("info.training.net.classifier", &net.classifier),
    ] {
        range(field, layers.len(), 1, MAX_LAYERS)?;
        for &width in layers {
            range(field, width, 1, MAX_WIDTH)?;
        }
    }
    if !(0.0..1.0).contains(&net.dropout) {
        return Err((
            "info.training.net.dropout",
            ModelFault::NotAProbability(net.dropout),
        ));
    }
    if !(0.0..=1.0).contains(&info.gate) {
        return Err(("info.gate", ModelFault::NotAProbability(info.gate)));
    }
    check_normalization(&info.normalization).map_err(|fault| ("info.normalization", fault))
}

/// One finite mean and one finite deviation of at least 1e-6 per goal feature.
fn check_normalization(norm: &Normalization) -> Result<(), ModelFault> {
    if norm.mean.len() != GOAL_FEATURES || norm.std.len() != GOAL_FEATURES {
        return Err(ModelFault::Normalization);
    }
    for (feature, (&mean, &std)) in norm.mean.iter().zip(&norm.std).enumerate() {
        if !mean.is_finite() || !std.is_finite() || std < 1e-6 {
            return Err(ModelFault::NormalizationValue { feature, mean, std });
        }
    }
    Ok(())
}

/// The number of modes of `fingers` fingers on `regions` regions (each finger free or on a
/// region no other finger holds): Σₖ C(F, k)·R!/(R − k)!, saturating.
fn mode_count(fingers: u64, regions: u64) -> u64 {
    let mut total: u64 = 0;
    let (mut choose, mut arrange) = (1u64, 1u64);
    for k in 0..=fingers.min(regions) {
        total = total.saturating_add(choose.saturating_mul(arrange));
        choose = choose.saturating_mul(fingers - k) / (k + 1);
        arrange = arrange.saturating_mul(regions - k);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mode_count_is_the_number_of_enumerated_modes() {
        for fingers in 1..=3 {
            for regions in 1..=6 {
                let listed = crate::plan::modes::all_modes(fingers, regions).len() as u64;
                assert_eq!(mode_count(fingers as u64, regions as u64), listed);
            }
        }
        assert!(mode_count(8, 64) > MAX_MODES);
    }
}

/// The format of a model file's text must be this version's.
fn check_format(text: &str) -> Result<(), ModelFault> {
    #[derive(Deserialize)]
    struct Format {
        format: Option<String>,
    }
    let format = serde_json::from_str::<Format>(text)
        .map_err(ModelFault::NotAModel)?
        .format
        .ok_or(ModelFault::NoFormat)?;
    if format != MODEL_FORMAT {
        return Err(ModelFault::OtherFormat {
            found: format,
            reads: MODEL_FORMAT,
        });
    }
    Ok(())
}

/// What the networks say of one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The classifier's probability that the state has a feasible completion.
    pub feasible: f64,
    /// The prior over the whole action space (illegal actions 0).
    pub prior: Vec<f64>,
    /// The policy-value network's value in [0, 1].
    pub value: f64,
}

/// The guide of the model file at `path`, refused unless it was trained for every one of
/// `problems` (its hand, object regions and goal horizon); named `trained` in reports.
pub fn load_guide(path: &Path, problems: &[&Problem]) -> Result<Learned, LearnError> {
    let model = Model::load(path)?;
    for problem in problems {
        model.check_task(problem, path)?;
    }
    Learned::new(model, "trained")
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

    /// The classifier's probability that a state (the modes chosen so far, the raw goal
    /// features, the legal actions) has a feasible completion, read as the guide reads it.
    pub fn feasibility(&self, modes: &[u8], goal: &[f64; GOAL_FEATURES], legal: &[u8]) -> f64 {
        sigmoid(self.feasibility_logit(modes, goal, legal))
    }

    /// The classifier's logit of a state, as [`Self::feasibility`] reads it.
    pub fn feasibility_logit(
        &self,
        modes: &[u8],
        goal: &[f64; GOAL_FEATURES],
        legal: &[u8],
    ) -> f64 {
        let state = StateView {
            modes: recent(modes, self.model.info.training.history),
            goal,
            legal,
        };
        self.classifier
            .forward(&state, &self.model.info.normalization)
            .head[0]
    }

    /// As [`Model::predict`], through the plain-loop networks; the prior is the softmax over the
    /// legal actions.
    pub fn predict(&self, state: &StateView) -> Prediction {
        let norm = &self.model.info.normalization;
        let logit = self.classifier.forward(state, norm).head[0];
        let out = self.policy_value.forward(state, norm);
        Prediction {
            feasible: sigmoid(logit),
            prior: out.head.iter().map(|l| l.exp()).collect(),
            value: out.value.unwrap_or(0.0),
        }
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
            modes: recent(&modes, self.model.info.training.history),
            goal: &goal,
            legal: &legal,
        };
        let prediction = self.predict(&state);
        if prediction.feasible <= self.model.info.gate {
            return uniform();
        }
        let prior: Vec<f64> = legal
            .iter()
            .map(|&a| prediction.prior[a as usize])
            .collect();
        let total: f64 = prior.iter().sum();
        if total.is_finite() && total > 0.0 {
            Guidance {
                prior: prior.iter().map(|x| x / total).collect(),
                value: prediction.value,
            }
        } else {
            uniform()
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}
