//! The networks' forward pass for one state, in plain loops over the trained weights.
//!
//! The search asks one state at a time, where a tensor library's per-operation overhead would
//! cost more than the arithmetic (`benches/guide.rs` measures both). Agrees with
//! [`super::net::Net`] to float rounding (`tests/behaviour/policy_network.rs`).

use super::error::LearnError;
use super::features::GOAL_FEATURES;
use super::net::{Heads, Net, Normalization, StateView};
use candle_core::Tensor;
use candle_nn::Linear;

/// σ(z) = 1 / (1 + e^(−z)).
pub fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// A weight matrix [inputs × outputs] (row-major) and its bias.
#[derive(Debug, Clone)]
struct Dense {
    inputs: usize,
    outputs: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Dense {
    /// The layer y = b + xᵀW of `w` (inputs × outputs) and `b`.
    fn of(w: &Tensor, b: &Tensor) -> Result<Self, LearnError> {
        let (inputs, outputs) = w.dims2()?;
        Ok(Self {
            inputs,
            outputs,
            w: w.flatten_all()?.to_vec1()?,
            b: b.to_vec1()?,
        })
    }

    /// The weights of a candle layer (which holds W transposed).
    fn of_linear(layer: &Linear) -> Result<Self, LearnError> {
        let b = layer
            .bias()
            .expect("every layer of the networks has a bias");
        Self::of(&layer.weight().t()?, b)
    }

    /// y = b + xᵀW.
    fn apply(&self, x: &[f32]) -> Vec<f32> {
        let mut y = self.b.clone();
        for (i, &xi) in x.iter().enumerate().take(self.inputs) {
            if xi == 0.0 {
                continue;
            }
            let row = &self.w[i * self.outputs..(i + 1) * self.outputs];
            for (yj, wj) in y.iter_mut().zip(row) {
                *yj += xi * wj;
            }
        }
        y
    }
}

/// The output layers in plain form.
#[derive(Debug, Clone)]
enum PlainHeads {
    PolicyValue { policy: Dense, value: Dense },
    Classifier { logit: Dense },
}

/// One network ready for single-state queries.
#[derive(Debug, Clone)]
pub struct Compiled {
    actions: usize,
    /// E, one row of `recurrent.outputs` values per mode plus the start token.
    embed: Vec<f32>,
    recurrent: Dense,
    hidden: Vec<Dense>,
    heads: PlainHeads,
}

/// What a compiled network returns for one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Policy-value: the log-prior over the actions (illegal ones −∞); classifier: its logit
    /// alone.
    pub head: Vec<f64>,
    /// Policy-value only: the value σ(·).
    pub value: Option<f64>,
}

impl Compiled {
    /// The network's weights in plain form.
    pub fn new(net: &Net) -> Result<Self, LearnError> {
        let layers = net.layers();
        let rnn = &layers.recurrent;
        let hidden = layers
            .hidden
            .iter()
            .map(Dense::of_linear)
            .collect::<Result<_, _>>()?;
        let heads = match &layers.heads {
            Heads::PolicyValue { policy, value } => PlainHeads::PolicyValue {
                policy: Dense::of_linear(policy)?,
                value: Dense::of_linear(value)?,
            },
            Heads::Classifier { logit } => PlainHeads::Classifier {
                logit: Dense::of_linear(logit)?,
            },
        };
        Ok(Self {
            actions: net.actions,
            embed: rnn.embed.flatten_all()?.to_vec1()?,
            recurrent: Dense::of(&rnn.w, &rnn.b)?,
            hidden,
            heads,
        })
    }

    /// The forward pass of one state (no dropout).
    pub fn forward(&self, state: &StateView, norm: &Normalization) -> Output {
        let x = self.features(state, norm);
        let x = self.hidden.iter().fold(x, |x, layer| {
            let mut y = layer.apply(&x);
            y.iter_mut().for_each(|v| *v = v.max(0.0));
            y
        });
        match &self.heads {
            PlainHeads::Classifier { logit } => Output {
                head: vec![logit.apply(&x)[0] as f64],
                value: None,
            },
            PlainHeads::PolicyValue { policy, value } => Output {
                head: self.log_prior(&policy.apply(&x), state.legal),
                value: Some(sigmoid(value.apply(&x)[0] as f64)),
            },
        }
    }

    /// The input of the first hidden layer: normalised goal, recurrent state, one-hot of the
    /// last mode.
    fn features(&self, state: &StateView, norm: &Normalization) -> Vec<f32> {
        let width = self.recurrent.outputs;
        let mut h = vec![0f32; width];
        for &m in state.modes {
            let e = &self.embed[m as usize * width..(m as usize + 1) * width];
            let mut next = self.recurrent.apply(&h);
            for (n, e) in next.iter_mut().zip(e) {
                *n = (*n + e).tanh();
            }
            h = next;
        }
        let mut x = Vec::with_capacity(GOAL_FEATURES + width + self.actions + 1);
        x.extend(norm.apply(state.goal));
        x.extend_from_slice(&h);
        let last = state.modes.last().map_or(self.actions, |&m| m as usize);
        x.extend((0..=self.actions).map(|a| if a == last { 1.0 } else { 0.0 }));
        x
    }

    /// The log-softmax of `logits` over the legal actions, −∞ elsewhere.
    fn log_prior(&self, logits: &[f32], legal: &[u8]) -> Vec<f64> {
        let top = legal
            .iter()
            .map(|&a| logits[a as usize] as f64)
            .fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = legal
            .iter()
            .map(|&a| (logits[a as usize] as f64 - top).exp())
            .sum();
        let log_total = top + total.ln();
        (0..self.actions)
            .map(|a| {
                if legal.contains(&(a as u8)) {
                    logits[a] as f64 - log_total
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect()
    }
}
