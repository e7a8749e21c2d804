//! The networks' forward pass for one state, in plain loops over the trained weights: the
//! search asks one state at a time, where a tensor library's per-operation overhead would cost
//! more than the arithmetic (measured with `benches/guide.rs`). Agrees with [`super::net::Net`]
//! to float rounding (`tests/policy_network.rs`).

use super::LearnError;
use super::features::GOAL_FEATURES;
use super::net::{Net, NetKind, Normalization, StateView};

/// A weight matrix [inputs × outputs] (row-major) and its bias.
#[derive(Debug, Clone)]
struct Dense {
    inputs: usize,
    outputs: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Dense {
    fn of(net: &Net, w: &str, b: &str) -> Result<Self, LearnError> {
        let stored = net.store()?;
        let (w, b) = (&stored[w], &stored[b]);
        Ok(Self {
            inputs: w.shape[0],
            outputs: w.shape[1],
            w: w.data.clone(),
            b: b.data.clone(),
        })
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

/// One network ready for single-state queries.
#[derive(Debug, Clone)]
pub struct Compiled {
    kind: NetKind,
    actions: usize,
    embed: Dense,
    recurrent: Dense,
    hidden: Vec<Dense>,
    heads: Vec<Dense>,
}

/// What a compiled network returns: the head (log-prior over the actions with illegal ones
/// excluded, or the classifier's logit) and the value (policy-value only).
pub type Output = (Vec<f64>, Option<f64>);

impl Compiled {
    /// The network's weights in plain form.
    pub fn new(net: &Net) -> Result<Self, LearnError> {
        let layers = match net.kind {
            NetKind::PolicyValue => net.config.trunk.len(),
            NetKind::Classifier => net.config.classifier.len(),
        };
        let hidden = (0..layers)
            .map(|i| Dense::of(net, &format!("hidden{i}.w"), &format!("hidden{i}.b")))
            .collect::<Result<_, _>>()?;
        let heads = match net.kind {
            NetKind::PolicyValue => vec![
                Dense::of(net, "policy.w", "policy.b")?,
                Dense::of(net, "value.w", "value.b")?,
            ],
            NetKind::Classifier => vec![Dense::of(net, "logit.w", "logit.b")?],
        };
        let stored = net.store()?;
        let embed = &stored["rnn.embed"];
        Ok(Self {
            kind: net.kind,
            actions: net.actions,
            embed: Dense {
                inputs: embed.shape[0],
                outputs: embed.shape[1],
                w: embed.data.clone(),
                b: vec![0.0; embed.shape[1]],
            },
            recurrent: Dense::of(net, "rnn.w", "rnn.b")?,
            hidden,
            heads,
        })
    }

    /// The forward pass of one state (no dropout).
    pub fn forward(&self, state: &StateView, norm: &Normalization) -> Output {
        let width = self.recurrent.outputs;
        let mut h = vec![0f32; width];
        for &m in state.modes {
            let e = &self.embed.w[m as usize * width..(m as usize + 1) * width];
            let mut next = self.recurrent.apply(&h);
            for (n, e) in next.iter_mut().zip(e) {
                *n = (*n + e).tanh();
            }
            h = next;
        }
        let mut x = Vec::with_capacity(GOAL_FEATURES + width + self.actions + 1);
        x.extend((0..GOAL_FEATURES).map(|k| ((state.goal[k] - norm.mean[k]) / norm.std[k]) as f32));
        x.extend_from_slice(&h);
        let last = state.modes.last().map_or(self.actions, |&m| m as usize);
        x.extend((0..=self.actions).map(|a| if a == last { 1.0 } else { 0.0 }));
        for layer in &self.hidden {
            x = layer.apply(&x);
            x.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        match self.kind {
            NetKind::Classifier => (vec![self.heads[0].apply(&x)[0] as f64], None),
            NetKind::PolicyValue => {
                let logits = self.heads[0].apply(&x);
                let top = state
                    .legal
                    .iter()
                    .map(|&a| logits[a as usize] as f64)
                    .fold(f64::NEG_INFINITY, f64::max);
                let total: f64 = state
                    .legal
                    .iter()
                    .map(|&a| (logits[a as usize] as f64 - top).exp())
                    .sum();
                let log_total = top + total.ln();
                let logp = (0..self.actions)
                    .map(|a| {
                        if state.legal.contains(&(a as u8)) {
                            logits[a] as f64 - log_total
                        } else {
                            f64::NEG_INFINITY
                        }
                    })
                    .collect();
                let v = self.heads[1].apply(&x)[0] as f64;
                (logp, Some(1.0 / (1.0 + (-v).exp())))
            }
        }
    }
}
