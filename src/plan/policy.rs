//! The search's guide: `trait PolicyValue` gives a prior over the legal actions and a value
//! of a state, conditioned on the task's intermediate goal; `Uniform` is the untrained one.

use crate::plan::modes::Mode;
use crate::task::Task;
use nalgebra::Isometry3;

/// The intermediate goal λ_n = [q(nd), q(nd + h)] of planning step n (paper III-A-5), both
/// steps clamped to the end of the motion.
pub fn intermediate_goal(task: &Task, n: usize, horizon: usize) -> [Isometry3<f64>; 2] {
    let traj = &task.trajectory;
    let last = traj.len().saturating_sub(1);
    let now = (n * traj.timing.mode_steps).min(last);
    let ahead = (now + horizon).min(last);
    [traj.steps[now].pose, traj.steps[ahead].pose]
}

/// What a policy sees at planning step n (paper III-A-5).
#[derive(Debug, Clone)]
pub struct PolicyInput<'a> {
    /// The modes chosen so far (the state), n of them.
    pub chosen: &'a [Mode],
    /// The legal actions as modes, in the order the prior must follow.
    pub legal: &'a [&'a Mode],
    /// The intermediate goal λ_n = [q(nd), q(nd + h)]: the desired pose now and h steps on.
    pub goal: [Isometry3<f64>; 2],
    /// Planning steps in the whole sequence (N = T / d).
    pub depth: usize,
}

/// What a guide says of a state.
#[derive(Debug, Clone, PartialEq)]
pub struct Guidance {
    /// A prior over the legal actions, in their order (non-negative, summing to 1).
    pub prior: Vec<f64>,
    /// The value of the state, in [0, 1].
    pub value: f64,
}

/// A policy-value function over contact modes.
pub trait PolicyValue: Send + Sync {
    /// The prior over `input.legal` and the value of the state `input.chosen`.
    fn guide(&self, input: &PolicyInput) -> Guidance;

    /// A short name for reports.
    fn name(&self) -> &str;
}

/// The untrained guide: uniform prior over the legal actions, value 0 (paper IV-C).
#[derive(Debug, Clone, Copy, Default)]
pub struct Uniform;

impl PolicyValue for Uniform {
    fn guide(&self, input: &PolicyInput) -> Guidance {
        let k = input.legal.len().max(1) as f64;
        Guidance {
            prior: vec![1.0 / k; input.legal.len()],
            value: 0.0,
        }
    }

    fn name(&self) -> &str {
        "untrained"
    }
}
