//! Planning: kinematic reachability, the contact optimisation and the scoring of its solutions.

pub mod admm;
mod diagnosis;
pub mod mcts;
pub mod modes;
pub mod plan_file;
pub mod policy;
pub mod problem;
pub mod reach;
pub mod roll;
pub mod score;
pub mod sequence;
pub mod squeeze;
pub mod stages;

use crate::settings::{Invalid, at_least_one, positive, within};
use crate::world::IkSettings;
pub use problem::Problem;
use score::ScoreSettings;
use serde::{Deserialize, Serialize};

/// Planner settings, the `[planner]` table of a scenario (all optional, SPEC defaults).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Inverse kinematics of the reachability heuristic.
    pub ik: IkSpec,
    /// Scoring of solutions (D and reward).
    pub score: ScoreSettings,
    /// The contact optimisation.
    pub admm: admm::AdmmSettings,
    /// The contact search.
    pub mcts: mcts::MctsSettings,
}

/// `[planner.ik]`: the IK of the kinematic-feasibility heuristic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IkSpec {
    /// A region is reachable when IK gets the tip within this distance [m] (default 0.01).
    pub tolerance_m: f64,
    /// Damping of the least-squares step [m²] (default 1e-3).
    pub damping: f64,
    /// Iterations per start (default 100).
    pub iterations: usize,
}

impl Default for IkSpec {
    fn default() -> Self {
        let d = IkSettings::default();
        Self {
            tolerance_m: d.tolerance,
            damping: d.damping,
            iterations: d.iterations,
        }
    }
}

impl PlannerSettings {
    /// Checks every value; on failure returns the field (relative to `planner`) and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("ik.tolerance_m", self.ik.tolerance_m)?;
        positive("ik.damping", self.ik.damping)?;
        at_least_one("ik.iterations", self.ik.iterations)?;
        positive("score.beta", self.score.beta)?;
        positive("score.threshold", self.score.threshold)?;
        within("admm", self.admm.validate())?;
        within("mcts", self.mcts.validate())
    }

    /// The IK settings these values give.
    pub fn ik_settings(&self) -> IkSettings {
        IkSettings {
            tolerance: self.ik.tolerance_m,
            damping: self.ik.damping,
            iterations: self.ik.iterations,
            ..IkSettings::default()
        }
    }
}
