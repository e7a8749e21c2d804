//! The goal-conditioned policy-value network and the value classifier (SPEC §5), on candle.
//!
//! Both read a state the same way: a recurrent layer h_k = tanh(E[m_k] + h_{k−1} W + b) over the
//! modes chosen so far (E an embedding of the 31 modes plus a start token), concatenated with the
//! normalised goal features and a one-hot of the last mode. Then ReLU layers (with dropout while
//! training). The policy-value network ends in a prior over the modes (illegal ones masked out
//! before the softmax) and a value σ(·) ∈ [0, 1]; the classifier in one logit, "this state has a
//! feasible completion".
//!
//! The layers ask a [`VarBuilder`] for their parameters by name and shape; its backend draws
//! them from the project's seeded generator (a new network) or reads them from a model file,
//! and keeps each as a [`Var`] in the network's [`VarMap`] (what the optimiser trains).

use super::error::{LearnError, ParameterFault};
use super::features::{GOAL_FEATURES, GoalEncoding};
use candle_core::{D, DType, Device, Shape, Tensor, Var};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, Linear, Module, VarBuilder, VarMap};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Layer sizes, shared by both networks' files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    /// Width of the recurrent state over the modes chosen so far (default 32).
    pub recurrent: usize,
    /// Hidden layers of the policy-value network (default [256, 256]).
    pub trunk: Vec<usize>,
    /// Hidden layers of the classifier (default [128, 128]).
    pub classifier: Vec<usize>,
    /// Dropout probability of hidden units while training (default 0.1).
    pub dropout: f64,
}

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            recurrent: 32,
            trunk: vec![256, 256],
            classifier: vec![128, 128],
            dropout: 0.1,
        }
    }
}

/// Which of the two networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetKind {
    /// Prior over the modes and a value.
    PolicyValue,
    /// One logit: does the state have a feasible completion.
    Classifier,
}

/// One state as the networks read it.
#[derive(Debug, Clone, Copy)]
pub struct StateView<'a> {
    /// Indices of the modes chosen so far.
    pub modes: &'a [u8],
    /// The raw goal features ([`super::features::goal_features`]).
    pub goal: &'a [f64; GOAL_FEATURES],
    /// Indices of the legal actions.
    pub legal: &'a [u8],
}

/// A batch of states as tensors.
pub struct Batch {
    rows: usize,
    goal: Tensor,
    steps: Vec<Step>,
    last: Tensor,
    legal: Tensor,
}

/// Step k of the recurrent layer over a batch.
struct Step {
    /// The k-th mode of each row (the start token past a row's last mode).
    modes: Tensor,
    /// 1 where the row has a k-th mode, 0 where its state stays as it is (rows × 1).
    mask: Tensor,
}

/// How the goal features are read: their encoding, then the mean and standard deviation of
/// each encoded feature over the training data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// The encoding (default, and in models made before it: the world's).
    #[serde(default, skip_serializing_if = "GoalEncoding::is_world")]
    pub encoding: GoalEncoding,
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (at least 1e-6).
    pub std: Vec<f64>,
}

impl Normalization {
    /// The statistics of `goals` read in `encoding`.
    pub fn of<'a>(
        goals: impl Iterator<Item = &'a [f64; GOAL_FEATURES]> + Clone,
        encoding: GoalEncoding,
    ) -> Self {
        let goals = goals.map(move |g| encoding.encode(g));
        let n = goals.clone().count().max(1) as f64;
        let mut mean = vec![0.0; GOAL_FEATURES];
        for g in goals.clone() {
            for (m, x) in mean.iter_mut().zip(g) {
                *m += x / n;
            }
        }
        let mut var = [0.0; GOAL_FEATURES];
        for g in goals {
            for ((v, x), m) in var.iter_mut().zip(g).zip(&mean) {
                *v += (x - m) * (x - m) / n;
            }
        }
        let std = var.iter().map(|v: &f64| v.sqrt().max(STD_FLOOR)).collect();
        Self {
            encoding,
            mean,
            std,
        }
    }

    /// The goal features as the network reads them: encoded, then (x − mean) / std, or 0 for
    /// a feature that did not vary in the training data (std at its floor). The network never
    /// learnt weights for such an input, so a task where it varies (a lift after training on
    /// slides: height std 1e-6, 5 cm of it reading 5·10⁴) must not feed it.
    pub fn apply(&self, goal: &[f64; GOAL_FEATURES]) -> [f32; GOAL_FEATURES] {
        let g = self.encoding.encode(goal);
        std::array::from_fn(|k| {
            if self.std[k] <= STD_FLOOR {
                0.0
            } else {
                ((g[k] - self.mean[k]) / self.std[k]) as f32
            }
        })
    }
}

/// The smallest standard deviation a goal feature is given (a constant feature's).
const STD_FLOOR: f64 = 1e-6;

impl Batch {
    /// Tensors for `states` over an action space of `actions` modes.
    pub fn new(
        states: &[StateView],
        actions: usize,
        norm: &Normalization,
    ) -> Result<Self, LearnError> {
        let dev = &Device::Cpu;
        let rows = states.len();
        let start = actions as u32;
        let len = states.iter().map(|s| s.modes.len()).max().unwrap_or(0);
        let mut goal = Vec::with_capacity(rows * GOAL_FEATURES);
        let mut last = vec![0f32; rows * (actions + 1)];
        let mut legal = vec![0f32; rows * actions];
        for (i, s) in states.iter().enumerate() {
            goal.extend(norm.apply(s.goal));
            let l = s.modes.last().map_or(start, |&m| m as u32) as usize;
            last[i * (actions + 1) + l] = 1.0;
            for &a in s.legal {
                legal[i * actions + a as usize] = 1.0;
            }
        }
        let mut steps = Vec::with_capacity(len);
        for k in 0..len {
            let idx: Vec<u32> = states
                .iter()
                .map(|s| s.modes.get(k).map_or(start, |&m| m as u32))
                .collect();
            let mask: Vec<f32> = states
                .iter()
                .map(|s| if k < s.modes.len() { 1.0 } else { 0.0 })
                .collect();
            steps.push(Step {
                modes: Tensor::from_vec(idx, rows, dev)?,
                mask: Tensor::from_vec(mask, (rows, 1), dev)?,
            });
        }
        Ok(Self {
            rows,
            goal: Tensor::from_vec(goal, (rows, GOAL_FEATURES), dev)?,
            steps,
            last: Tensor::from_vec(last, (rows, actions + 1), dev)?,
            legal: Tensor::from_vec(legal, (rows, actions), dev)?,
        })
    }
}

/// What a network returns for a batch.
pub struct Outputs {
    /// Policy-value: log-prior over the actions, illegal ones at about −10⁴ (rows × actions);
    /// classifier: the logit (rows × 1).
    pub head: Tensor,
    /// Policy-value only: the value σ(·) (rows × 1).
    pub value: Option<Tensor>,
}

/// A parameter as stored in a model file: shape and row-major values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredTensor {
    /// Shape.
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<f32>,
}

/// The recurrent layer h_k = tanh(E[m_k] + h_{k−1} W + b), its parameters as the model file
/// stores them (`rnn.embed`, `rnn.w`, `rnn.b`).
///
/// Not a [`Linear`]: that would add the bias to h W before E[m_k], and the trained models'
/// rounding comes from the sum in the order above.
#[derive(Debug, Clone)]
pub struct Recurrent {
    /// E: one row per mode plus the start token ((actions + 1) × width).
    pub embed: Tensor,
    /// W (width × width, inputs × outputs).
    pub w: Tensor,
    /// b (width).
    pub b: Tensor,
}

impl Recurrent {
    fn new(actions: usize, width: usize, vb: &VarBuilder) -> candle_core::Result<Self> {
        Ok(Self {
            embed: vb.get_with_hints((actions + 1, width), "embed", uniform(actions + 1))?,
            w: vb.get_with_hints((width, width), "w", uniform(width))?,
            // A bias takes the fan-in of its layer's weight.
            b: vb.get_with_hints(width, "b", uniform(width))?,
        })
    }

    /// The state after each row's modes (rows × width).
    fn forward(&self, batch: &Batch) -> candle_core::Result<Tensor> {
        let width = self.w.dim(0)?;
        let mut h = Tensor::zeros((batch.rows, width), DType::F32, &Device::Cpu)?;
        for step in &batch.steps {
            let x = self.embed.index_select(&step.modes, 0)?;
            let next = (x + h.matmul(&self.w)?)?.broadcast_add(&self.b)?.tanh()?;
            h = (&h + (next - &h)?.broadcast_mul(&step.mask)?)?;
        }
        Ok(h)
    }
}

/// The output layers of a network.
#[derive(Debug, Clone)]
pub enum Heads {
    /// The policy-value network's: logits over the actions (`policy`) and the value's logit
    /// (`value`).
    PolicyValue {
        /// Logits over the actions.
        policy: Linear,
        /// The value's logit.
        value: Linear,
    },
    /// The classifier's logit (`logit`).
    Classifier {
        /// The logit.
        logit: Linear,
    },
}

impl Heads {
    fn new(
        kind: NetKind,
        inputs: usize,
        actions: usize,
        vb: &VarBuilder,
    ) -> candle_core::Result<Self> {
        Ok(match kind {
            NetKind::PolicyValue => Self::PolicyValue {
                policy: linear(inputs, actions, &vb.pp("policy"))?,
                value: linear(inputs, 1, &vb.pp("value"))?,
            },
            NetKind::Classifier => Self::Classifier {
                logit: linear(inputs, 1, &vb.pp("logit"))?,
            },
        })
    }

    /// The outputs from the last hidden layer's `x`; the prior masked to `batch`'s legal actions.
    fn forward(&self, x: &Tensor, batch: &Batch) -> candle_core::Result<Outputs> {
        Ok(match self {
            Self::PolicyValue { policy, value } => {
                let logits = policy.forward(x)?;
                let masked = (logits + batch.legal.affine(1e4, -1e4)?)?;
                Outputs {
                    head: candle_nn::ops::log_softmax(&masked, D::Minus1)?,
                    value: Some(candle_nn::ops::sigmoid(&value.forward(x)?)?),
                }
            }
            Self::Classifier { logit } => Outputs {
                head: logit.forward(x)?,
                value: None,
            },
        })
    }
}

/// The layers of a network, over the parameters in its [`VarMap`].
#[derive(Debug, Clone)]
pub struct Layers {
    /// The recurrent layer over the modes chosen so far.
    pub recurrent: Recurrent,
    /// The ReLU layers (`hidden0`, `hidden1`, …).
    pub hidden: Vec<Linear>,
    /// The output layers.
    pub heads: Heads,
}

impl Layers {
    /// Asks `vb` for every parameter, in the order the seeded initialisation draws them.
    fn new(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        vb: &VarBuilder,
    ) -> candle_core::Result<Self> {
        let recurrent = Recurrent::new(actions, config.recurrent, &vb.pp("rnn"))?;
        let mut inputs = GOAL_FEATURES + config.recurrent + actions + 1;
        let mut hidden = Vec::new();
        for (i, &outputs) in kind.hidden(config).iter().enumerate() {
            hidden.push(linear(inputs, outputs, &vb.pp(format!("hidden{i}")))?);
            inputs = outputs;
        }
        let heads = Heads::new(kind, inputs, actions, vb)?;
        Ok(Self {
            recurrent,
            hidden,
            heads,
        })
    }
}

impl NetKind {
    /// The widths of this network's hidden layers.
    pub fn hidden(self, config: &NetConfig) -> &[usize] {
        match self {
            NetKind::PolicyValue => &config.trunk,
            NetKind::Classifier => &config.classifier,
        }
    }
}

/// The initialisation hint of a parameter of a layer with `fan_in` inputs: uniform on
/// ±1/√fan-in (PyTorch's default), the bound rounded to `f32`.
fn uniform(fan_in: usize) -> Init {
    let bound = 1.0 / (fan_in as f32).sqrt();
    Init::Uniform {
        lo: -bound as f64,
        up: bound as f64,
    }
}

/// A dense layer y = x W + b with W stored as the model file has it (`{prefix}.w`, inputs ×
/// outputs) and b (`{prefix}.b`). [`Linear`] holds the transpose (outputs × inputs) and
/// transposes it back in its forward pass, so the product is the one over W as stored.
fn linear(inputs: usize, outputs: usize, vb: &VarBuilder) -> candle_core::Result<Linear> {
    let w = vb.get_with_hints((inputs, outputs), "w", uniform(inputs))?;
    let b = vb.get_with_hints(outputs, "b", uniform(inputs))?;
    Ok(Linear::new(w.t()?, Some(b)))
}

/// Where the values of a network's parameters come from as its layers ask for them.
enum Values<'a> {
    /// Drawn from the hint's uniform range with this generator, in the order asked.
    Seeded(&'a Mutex<ChaCha8Rng>),
    /// A model file's; the first parameter that does not fit leaves its fault in `fault` (a
    /// candle error carries only a message).
    Stored {
        tensors: &'a BTreeMap<String, StoredTensor>,
        fault: &'a Mutex<Option<ParameterFault>>,
    },
}

/// The [`VarBuilder`] backend of a [`Net`]: every parameter a layer asks for becomes a [`Var`]
/// in the network's [`VarMap`], its values taken from [`Values`].
struct Parameters<'a> {
    values: Values<'a>,
    vars: VarMap,
}

impl SimpleBackend for Parameters<'_> {
    fn get(
        &self,
        shape: Shape,
        name: &str,
        init: Init,
        _: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let data = match &self.values {
            Values::Seeded(rng) => {
                let Init::Uniform { lo, up } = init else {
                    candle_core::bail!("parameter `{name}` has no uniform initialisation");
                };
                let (lo, up) = (lo as f32, up as f32);
                let mut rng = lock(rng);
                (0..shape.elem_count())
                    .map(|_| rng.gen_range(lo..=up))
                    .collect()
            }
            Values::Stored { tensors, fault } => match stored_values(tensors, name, shape.dims()) {
                Ok(data) => data,
                Err(f) => {
                    candle_core::bail!("{}", lock(fault).insert(f));
                }
            },
        };
        let var = Var::from_vec(data, shape, dev)?;
        let tensor = var.as_tensor().clone();
        lock(self.vars.data()).insert(name.into(), var);
        Ok(tensor)
    }

    fn get_unchecked(&self, name: &str, _: DType, _: &Device) -> candle_core::Result<Tensor> {
        candle_core::bail!("parameter `{name}` asked for without its shape")
    }

    fn contains_tensor(&self, name: &str) -> bool {
        match &self.values {
            Values::Seeded(_) => true,
            Values::Stored { tensors, .. } => tensors.contains_key(name),
        }
    }
}

/// The stored values of parameter `name`, which must have the shape `expected`.
fn stored_values(
    stored: &BTreeMap<String, StoredTensor>,
    name: &str,
    expected: &[usize],
) -> Result<Vec<f32>, ParameterFault> {
    let t = stored
        .get(name)
        .ok_or_else(|| ParameterFault::Missing(name.into()))?;
    if t.shape != expected || t.data.len() != expected.iter().product::<usize>() {
        return Err(ParameterFault::Shape {
            name: name.into(),
            shape: t.shape.clone(),
            values: t.data.len(),
            expected: expected.to_vec(),
        });
    }
    if t.data.iter().any(|x| !x.is_finite()) {
        return Err(ParameterFault::NonFinite(name.into()));
    }
    Ok(t.data.clone())
}

/// The guarded value; a panic elsewhere while it was held does not make it unusable.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// One of the two networks with its parameters.
#[derive(Clone)]
pub struct Net {
    /// Which network.
    pub kind: NetKind,
    /// Layer sizes.
    pub config: NetConfig,
    /// Size of the action space.
    pub actions: usize,
    vars: VarMap,
    layers: Layers,
}

impl std::fmt::Debug for Net {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Net")
            .field("kind", &self.kind)
            .field("config", &self.config)
            .field("actions", &self.actions)
            .field("layers", &self.layers)
            .finish()
    }
}

impl Net {
    /// The network whose layers take their parameters from `values`.
    fn build(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        values: Values<'_>,
    ) -> candle_core::Result<Self> {
        let vars = VarMap::new();
        let backend = Parameters {
            values,
            vars: vars.clone(),
        };
        let vb = VarBuilder::from_backend(Box::new(backend), DType::F32, Device::Cpu);
        let layers = Layers::new(kind, config, actions, &vb)?;
        Ok(Self {
            kind,
            config: config.clone(),
            actions,
            vars,
            layers,
        })
    }

    /// A network with weights drawn uniformly from ±1/√fan-in (PyTorch's default), seeded; a
    /// bias takes the fan-in of its layer's weight.
    pub fn init(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let rng = Mutex::new(ChaCha8Rng::seed_from_u64(seed));
        Ok(Self::build(kind, config, actions, Values::Seeded(&rng))?)
    }

    /// A network from stored parameters; every name and shape must be the ones `config`
    /// gives, or the fault says which is not.
    pub fn restore(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        stored: &BTreeMap<String, StoredTensor>,
    ) -> Result<Self, ParameterFault> {
        let fault = Mutex::new(None);
        let values = Values::Stored {
            tensors: stored,
            fault: &fault,
        };
        let net = Self::build(kind, config, actions, values)
            .map_err(|e| lock(&fault).take().unwrap_or(ParameterFault::Tensor(e)))?;
        let expected = net.named().len();
        if stored.len() != expected {
            return Err(ParameterFault::Count {
                stored: stored.len(),
                expected,
            });
        }
        Ok(net)
    }

    /// The layers.
    pub fn layers(&self) -> &Layers {
        &self.layers
    }

    /// The parameters by name.
    fn named(&self) -> BTreeMap<String, Var> {
        lock(self.vars.data())
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// The trainable parameters, in name order.
    pub fn vars(&self) -> Vec<Var> {
        self.named().into_values().collect()
    }

    /// Runs the network; with `dropout` (training) hidden units are dropped with the
    /// configured probability, the mask drawn from that generator.
    pub fn forward(
        &self,
        batch: &Batch,
        dropout: Option<&mut ChaCha8Rng>,
    ) -> Result<Outputs, LearnError> {
        let h = self.layers.recurrent.forward(batch)?;
        let mut x = Tensor::cat(&[&batch.goal, &h, &batch.last], 1)?;
        let mut rng = dropout;
        for layer in &self.layers.hidden {
            x = layer.forward(&x)?.relu()?;
            if let Some(rng) = rng.as_deref_mut() {
                x = drop_units(&x, self.config.dropout, rng)?;
            }
        }
        Ok(self.layers.heads.forward(&x, batch)?)
    }

    /// The parameters as stored in a model file.
    pub fn store(&self) -> Result<BTreeMap<String, StoredTensor>, LearnError> {
        let mut out = BTreeMap::new();
        for (name, v) in self.named() {
            let t = v.as_tensor();
            let stored = StoredTensor {
                shape: t.dims().to_vec(),
                data: t.flatten_all()?.to_vec1::<f32>()?,
            };
            out.insert(name, stored);
        }
        Ok(out)
    }

    /// Copies the values of `other` (same kind and sizes) into this network.
    pub fn copy_from(&self, other: &Net) -> Result<(), LearnError> {
        let mine = self.named();
        for (name, v) in other.named() {
            mine[&name].set(v.as_tensor())?;
        }
        Ok(())
    }

    /// A deep copy (its own storage): a network of the same sizes given this one's values.
    pub fn snapshot(&self) -> Result<Self, LearnError> {
        let copy = Self::init(self.kind, &self.config, self.actions, 0)?;
        copy.copy_from(self)?;
        Ok(copy)
    }
}

/// Inverted dropout: each unit kept with probability 1 − p and scaled by 1/(1 − p).
fn drop_units(x: &Tensor, p: f64, rng: &mut ChaCha8Rng) -> Result<Tensor, LearnError> {
    if p <= 0.0 {
        return Ok(x.clone());
    }
    let keep = 1.0 - p;
    let n = x.elem_count();
    let mask: Vec<f32> = (0..n)
        .map(|_| {
            if rng.gen_bool(keep) {
                (1.0 / keep) as f32
            } else {
                0.0
            }
        })
        .collect();
    Ok((x * Tensor::from_vec(mask, x.dims(), &Device::Cpu)?)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_feature_constant_in_training_is_not_fed_and_the_others_are_standardised() {
        // Feature 2 (the height) is 0.05 in every sample, as in the SC-only data.
        let goals: Vec<[f64; GOAL_FEATURES]> = (0..4)
            .map(|i| {
                let mut g = [0.0; GOAL_FEATURES];
                g[0] = i as f64; // 0, 1, 2, 3: mean 1.5, std √1.25
                g[2] = 0.05;
                g
            })
            .collect();
        let norm = Normalization::of(goals.iter(), GoalEncoding::World);
        let mut lifted = goals[3];
        lifted[2] = 0.15;
        let x = norm.apply(&lifted);
        assert!((x[0] as f64 - 1.5 / 1.25f64.sqrt()).abs() < 1e-6);
        assert_eq!(norm.apply(&goals[0])[2], 0.0);
        assert_eq!(x[2], 0.0, "a lift must not read 10⁵");
    }
}
