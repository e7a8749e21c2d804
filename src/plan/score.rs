//! Scoring a solution (SPEC §3): the score settings and the reward of a pose distance D.

use serde::{Deserialize, Serialize};

/// Settings of the score (SPEC §3 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreSettings {
    /// Weight of the angle in D [m/rad] (default 0.1).
    pub beta: f64,
    /// Feasibility threshold D_th on D (default 0.03).
    pub threshold: f64,
    /// Feasible only where the ADMM balanced the torque (status converged or feasible), not
    /// where it stalled or hit its iteration limit with forces that still end near the goal
    /// (default false).
    pub require_balance: bool,
}

impl Default for ScoreSettings {
    fn default() -> Self {
        Self {
            beta: 0.1,
            threshold: 0.03,
            require_balance: false,
        }
    }
}

/// Reward in [0, 1]: (e^(D_th − D) − 1)/(e^(D_th) − 1) for D ≤ D_th, else 0.
pub fn reward(distance: f64, threshold: f64) -> f64 {
    if distance.is_finite() && distance <= threshold {
        ((threshold - distance).exp() - 1.0) / (threshold.exp() - 1.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_ends() {
        assert!((reward(0.0, 0.03) - 1.0).abs() < 1e-15);
        assert_eq!(reward(0.03, 0.03), 0.0);
        assert_eq!(reward(0.5, 0.03), 0.0);
        assert_eq!(reward(f64::NAN, 0.03), 0.0);
    }
}
