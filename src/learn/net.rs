//! The goal-conditioned policy-value network and the value classifier (SPEC §5), on candle.
//!
//! Both read a state the same way: a recurrent layer h_k = tanh(E[m_k] + h_{k−1} W + b) over the
//! modes chosen so far (E an embedding of the 31 modes plus a start token), concatenated with the
//! normalised goal features and a one-hot of the last mode. Then ReLU layers (with dropout while
//! training). The policy-value network ends in a prior over the modes (illegal ones masked out
//! before the softmax) and a value σ(·) ∈ [0, 1]; the classifier in one logit, "this state has a
//! feasible completion".

use super::LearnError;
use super::features::GOAL_FEATURES;
use candle_core::{D, DType, Device, Tensor, Var};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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
    steps: Vec<(Tensor, Tensor)>,
    last: Tensor,
    legal: Tensor,
}

/// Mean and standard deviation of each goal feature over the training data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (at least 1e-6).
    pub std: Vec<f64>,
}

impl Normalization {
    /// The statistics of `goals`.
    pub fn of<'a>(goals: impl Iterator<Item = &'a [f64; GOAL_FEATURES]> + Clone) -> Self {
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
        let std = var.iter().map(|v: &f64| v.sqrt().max(1e-6)).collect();
        Self { mean, std }
    }
}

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
            for k in 0..GOAL_FEATURES {
                goal.push(((s.goal[k] - norm.mean[k]) / norm.std[k]) as f32);
            }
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
            steps.push((
                Tensor::from_vec(idx, rows, dev)?,
                Tensor::from_vec(mask, (rows, 1), dev)?,
            ));
        }
        Ok(Self {
            rows,
            goal: Tensor::from_vec(goal, (rows, GOAL_FEATURES), dev)?,
            steps,
            last: Tensor::from_vec(last, (rows, actions + 1), dev)?,
            legal: Tensor::from_vec(legal, (rows, actions), dev)?,
        })
    }

    /// The legal-action mask (rows × actions, 1 = legal).
    pub fn legal(&self) -> &Tensor {
        &self.legal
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

/// One of the two networks with its parameters.
#[derive(Debug, Clone)]
pub struct Net {
    /// Which network.
    pub kind: NetKind,
    /// Layer sizes.
    pub config: NetConfig,
    /// Size of the action space.
    pub actions: usize,
    params: BTreeMap<String, Var>,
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

impl Net {
    /// The parameter names and shapes of a network.
    fn shapes(kind: NetKind, config: &NetConfig, actions: usize) -> Vec<(String, Vec<usize>)> {
        let h = config.recurrent;
        let mut out = vec![
            ("rnn.embed".to_string(), vec![actions + 1, h]),
            ("rnn.w".to_string(), vec![h, h]),
            ("rnn.b".to_string(), vec![h]),
        ];
        let mut width = GOAL_FEATURES + h + actions + 1;
        let hidden = match kind {
            NetKind::PolicyValue => &config.trunk,
            NetKind::Classifier => &config.classifier,
        };
        for (i, &w) in hidden.iter().enumerate() {
            out.push((format!("hidden{i}.w"), vec![width, w]));
            out.push((format!("hidden{i}.b"), vec![w]));
            width = w;
        }
        match kind {
            NetKind::PolicyValue => {
                out.push(("policy.w".into(), vec![width, actions]));
                out.push(("policy.b".into(), vec![actions]));
                out.push(("value.w".into(), vec![width, 1]));
                out.push(("value.b".into(), vec![1]));
            }
            NetKind::Classifier => {
                out.push(("logit.w".into(), vec![width, 1]));
                out.push(("logit.b".into(), vec![1]));
            }
        }
        out
    }

    /// A network with weights drawn uniformly from ±1/√fan-in (PyTorch's default), seeded.
    pub fn init(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = BTreeMap::new();
        // A bias takes the fan-in of its layer's weight, which comes just before it.
        let mut fan_in = 1;
        for (name, shape) in Self::shapes(kind, config, actions) {
            if !name.ends_with(".b") {
                fan_in = shape[0];
            }
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|_| rng.gen_range(-bound..=bound)).collect();
            let t = Tensor::from_vec(data, shape.as_slice(), &Device::Cpu)?;
            params.insert(name, Var::from_tensor(&t)?);
        }
        Ok(Self {
            kind,
            config: config.clone(),
            actions,
            params,
        })
    }

    /// The trainable parameters.
    pub fn vars(&self) -> Vec<Var> {
        self.params.values().cloned().collect()
    }

    fn p(&self, name: &str) -> &Tensor {
        self.params[name].as_tensor()
    }

    /// Runs the network; with `dropout` (training) hidden units are dropped with the
    /// configured probability, the mask drawn from that generator.
    pub fn forward(
        &self,
        batch: &Batch,
        dropout: Option<&mut ChaCha8Rng>,
    ) -> Result<Outputs, LearnError> {
        let dev = &Device::Cpu;
        let mut h = Tensor::zeros((batch.rows, self.config.recurrent), DType::F32, dev)?;
        let (embed, w, b) = (self.p("rnn.embed"), self.p("rnn.w"), self.p("rnn.b"));
        for (idx, mask) in &batch.steps {
            let x = embed.index_select(idx, 0)?;
            let next = (x + h.matmul(w)?)?.broadcast_add(b)?.tanh()?;
            h = (&h + (next - &h)?.broadcast_mul(mask)?)?;
        }
        let mut x = Tensor::cat(&[&batch.goal, &h, &batch.last], 1)?;
        let hidden = match self.kind {
            NetKind::PolicyValue => self.config.trunk.len(),
            NetKind::Classifier => self.config.classifier.len(),
        };
        let mut rng = dropout;
        for i in 0..hidden {
            let (w, b) = (
                self.p(&format!("hidden{i}.w")),
                self.p(&format!("hidden{i}.b")),
            );
            x = x.matmul(w)?.broadcast_add(b)?.relu()?;
            if let Some(rng) = rng.as_deref_mut() {
                x = drop_units(&x, self.config.dropout, rng)?;
            }
        }
        Ok(match self.kind {
            NetKind::PolicyValue => {
                let logits = x
                    .matmul(self.p("policy.w"))?
                    .broadcast_add(self.p("policy.b"))?;
                let masked = (logits + batch.legal.affine(1e4, -1e4)?)?;
                let head = candle_nn::ops::log_softmax(&masked, D::Minus1)?;
                let v = x
                    .matmul(self.p("value.w"))?
                    .broadcast_add(self.p("value.b"))?;
                Outputs {
                    head,
                    value: Some(candle_nn::ops::sigmoid(&v)?),
                }
            }
            NetKind::Classifier => Outputs {
                head: x
                    .matmul(self.p("logit.w"))?
                    .broadcast_add(self.p("logit.b"))?,
                value: None,
            },
        })
    }

    /// The parameters as stored in a model file.
    pub fn store(&self) -> Result<BTreeMap<String, StoredTensor>, LearnError> {
        let mut out = BTreeMap::new();
        for (name, v) in &self.params {
            let t = v.as_tensor();
            out.insert(
                name.clone(),
                StoredTensor {
                    shape: t.dims().to_vec(),
                    data: t.flatten_all()?.to_vec1::<f32>()?,
                },
            );
        }
        Ok(out)
    }

    /// A network from stored parameters; every name and shape must be the ones `config`
    /// gives, or the error says which is not.
    pub fn restore(
        kind: NetKind,
        config: &NetConfig,
        actions: usize,
        stored: &BTreeMap<String, StoredTensor>,
    ) -> Result<Self, String> {
        let shapes = Self::shapes(kind, config, actions);
        if stored.len() != shapes.len() {
            return Err(format!(
                "{} parameters where the layer sizes give {}",
                stored.len(),
                shapes.len()
            ));
        }
        let mut params = BTreeMap::new();
        for (name, shape) in shapes {
            let Some(t) = stored.get(&name) else {
                return Err(format!("parameter `{name}` is missing"));
            };
            let n: usize = shape.iter().product();
            if t.shape != shape || t.data.len() != n {
                return Err(format!(
                    "parameter `{name}` has shape {:?} and {} values, expected {shape:?}",
                    t.shape,
                    t.data.len()
                ));
            }
            if t.data.iter().any(|x| !x.is_finite()) {
                return Err(format!("parameter `{name}` holds a non-finite value"));
            }
            let tensor = Tensor::from_vec(t.data.clone(), shape.as_slice(), &Device::Cpu)
                .map_err(|e| e.to_string())?;
            params.insert(name, Var::from_tensor(&tensor).map_err(|e| e.to_string())?);
        }
        Ok(Self {
            kind,
            config: config.clone(),
            actions,
            params,
        })
    }

    /// Copies the values of `other` (same kind and sizes) into this network.
    pub fn copy_from(&self, other: &Net) -> Result<(), LearnError> {
        for (name, v) in &self.params {
            v.set(other.params[name].as_tensor())?;
        }
        Ok(())
    }

    /// A deep copy (its own storage).
    pub fn snapshot(&self) -> Result<Self, LearnError> {
        let mut params = BTreeMap::new();
        for (name, v) in &self.params {
            params.insert(name.clone(), Var::from_tensor(&v.as_tensor().copy()?)?);
        }
        Ok(Self {
            params,
            ..self.clone()
        })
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
