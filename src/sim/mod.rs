//! Simulation in the loop: the backend trait, the scene a backend builds, per-finger
//! impedance control, and the open-loop execution of a plan.

pub mod execute;
pub mod impedance;
pub mod mjcf;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod rapier;
pub mod scene;

use crate::settings::{Invalid, at_least_one, non_negative, positive, require};
use crate::world::JointAngles;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

pub use scene::Scene;

/// Why a simulator could not be made or used.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The backend was not compiled into this binary.
    #[error(
        "the {0} backend is not in this build: build with `--features {0}` after `export MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)`"
    )]
    NotBuilt(&'static str),
    /// A finger's joints do not form a chain (Rapier builds fingers as multibodies).
    #[error(
        "the rapier backend cannot build the scene: finger {finger}: joint {joint} closes a loop"
    )]
    JointLoop {
        /// Finger index (0-based).
        finger: usize,
        /// Joint index in the finger's model.
        joint: usize,
    },
    /// MuJoCo refused the scene's MJCF.
    #[cfg(feature = "mujoco")]
    #[error("the mujoco backend cannot build the scene: {0}")]
    Compile(mujoco_rs::error::MjModelError),
    /// The compiled MuJoCo model lacks a body, joint or geom the scene's MJCF names.
    #[error("the mujoco backend cannot build the scene: no {0} in the compiled model")]
    MissingName(String),
}

/// The simulator backends. On the command line (`--backend`, a [`clap::ValueEnum`]) and in
/// files they are named `rapier` and `mujoco`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// Rapier (rapier3d), native Rust; the default.
    #[default]
    Rapier,
    /// MuJoCo through mujoco-rs (built with the `mujoco` feature).
    Mujoco,
}

impl Backend {
    /// The backends compiled into this build.
    pub fn available() -> Vec<Backend> {
        let mut all = vec![Backend::Rapier];
        if cfg!(feature = "mujoco") {
            all.push(Backend::Mujoco);
        }
        all
    }

    /// Builds a simulator of this backend for `scene`.
    pub fn build(
        self,
        scene: &Scene,
        settings: &SimSettings,
    ) -> Result<Box<dyn Simulator>, SimError> {
        match self {
            Backend::Rapier => Ok(Box::new(rapier::RapierSim::new(scene, settings)?)),
            #[cfg(feature = "mujoco")]
            Backend::Mujoco => Ok(Box::new(mujoco::MujocoSim::new(scene, settings)?)),
            #[cfg(not(feature = "mujoco"))]
            Backend::Mujoco => Err(SimError::NotBuilt("mujoco")),
        }
    }
}

/// The object's pose and velocities, world frame: what a simulator reports, or what the
/// plan's desired motion asks for at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectState {
    /// Pose of the object frame (centre of mass).
    pub pose: Isometry3<f64>,
    /// Velocity of the centre [m/s].
    pub velocity: Vector3<f64>,
    /// Angular velocity [rad/s].
    pub angular_velocity: Vector3<f64>,
}

/// A finger's joint state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Angles [rad].
    pub q: JointAngles,
    /// Rates [rad/s].
    pub qd: Vector3<f64>,
}

/// What touches the object in a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactBody {
    /// The ground.
    Ground,
    /// Finger c (0-based; any of its links).
    Finger(usize),
}

/// An active contact on the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimContact {
    /// What touches the object.
    pub with: ContactBody,
    /// Contact point, world frame [m].
    pub point: Point3<f64>,
    /// Normal force on the object, world frame [N] (friction not included).
    pub force: Vector3<f64>,
    /// Size of the friction force at the point [N]: over μ times the normal force's size, the
    /// share of the friction cone the contact uses (at μ it slides).
    pub friction: f64,
}

/// A physics engine that can run the scene: one object, the ground, N_c fingers.
pub trait Simulator: Send {
    /// The backend's name.
    fn name(&self) -> &'static str;
    /// Simulation time step [s].
    fn dt(&self) -> f64;
    /// Puts the object at rest at `object`, and each finger at rest at its joint angles.
    fn reset(&mut self, object: &Isometry3<f64>, fingers: &[JointAngles]);
    /// Joint torques for the next step, one vector per finger [N·m].
    fn set_joint_torques(&mut self, torques: &[Vector3<f64>]);
    /// Advances one time step.
    fn step(&mut self);
    /// The object's state.
    fn object(&self) -> ObjectState;
    /// Finger c's joint state.
    fn finger(&self, c: usize) -> JointState;
    /// Finger c's tip centre as the simulator places it [m].
    fn tip(&self, c: usize) -> Point3<f64>;
    /// The contacts on the object after the last step.
    fn contacts(&self) -> Vec<SimContact>;
}

/// Settings of simulation and execution, the `[sim]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Simulation step [s] (default 0.001).
    pub dt: f64,
    /// Solver iterations of Rapier's contact solver (default 2; Rapier's own default is 4).
    pub solver_iterations: usize,
    /// Natural frequency of Rapier's contact softness [Hz] (default 100; Rapier's own is 30).
    pub contact_hz: f64,
    /// Time the scene settles before the plan starts [s] (default 1.0).
    pub settle_s: f64,
    /// Distance from a face, along its normal, where a free finger waits [m] (default 0.03).
    pub standoff_m: f64,
    /// Time a finger takes from its stand-off point to the face [s] (default 0.4).
    pub approach_s: f64,
    /// Time a finger takes to retreat to its stand-off point [s] (default 0.3).
    pub retreat_s: f64,
    /// How far the reference sits inside the face while in contact, so the tip keeps
    /// pressing [m] (default 0.0).
    pub press_m: f64,
    /// The impedance controller.
    pub impedance: impedance::Gains,
    /// A simulated execution is accepted when it ends within this position error [cm]
    /// (default 2).
    pub accept_cm: f64,
    /// … and this angle error [deg] (default 10).
    pub accept_deg: f64,
    /// Feasible plans tried in simulation before keeping the best one (default 8).
    pub max_plans: usize,
    /// A plan that ends within the acceptance is executed again with the fingers' friction
    /// at (1 − f)·μ and (1 + f)·μ, and is accepted only if all three end within it; of the plans
    /// accepted as executed, the one with the best worst execution is kept (default 0.2: the plan is open loop, and no
    /// one knows a fingertip's friction to better than ±20 %; 0 executes each plan once).
    pub robust_mu: f64,
    /// An execution reports the object dropped when it ends more than this below its desired
    /// final height [m] (default 0.02).
    pub drop_m: f64,
    /// An execution reports the object tipped over when its up axis ends tilted more than
    /// this from the goal's up axis [deg] (default 30; a turn about the vertical is no tip).
    #[serde(alias = "knocked_over_deg")]
    pub tipped_deg: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            solver_iterations: 2,
            contact_hz: 100.0,
            settle_s: 1.0,
            standoff_m: 0.03,
            approach_s: 0.4,
            retreat_s: 0.3,
            press_m: 0.0,
            impedance: impedance::Gains::default(),
            accept_cm: 2.0,
            accept_deg: 10.0,
            max_plans: 8,
            robust_mu: 0.2,
            drop_m: 0.02,
            tipped_deg: 30.0,
        }
    }
}

impl SimSettings {
    /// Checks every value; on failure returns the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        require(
            "dt",
            self.dt,
            self.dt > 0.0 && self.dt <= 0.01,
            "must be in (0, 0.01] s",
        )?;
        at_least_one("solver_iterations", self.solver_iterations)?;
        positive("contact_hz", self.contact_hz)?;
        let settle = self.settle_s;
        require(
            "settle_s",
            settle,
            (0.0..=60.0).contains(&settle),
            "must be in [0, 60] s (the scene only settles under gravity before the plan)",
        )?;
        positive("standoff_m", self.standoff_m)?;
        positive("approach_s", self.approach_s)?;
        positive("retreat_s", self.retreat_s)?;
        non_negative("press_m", self.press_m)?;
        positive("impedance.stiffness", self.impedance.stiffness)?;
        non_negative("impedance.damping", self.impedance.damping)?;
        positive("accept_cm", self.accept_cm)?;
        positive("accept_deg", self.accept_deg)?;
        at_least_one("max_plans", self.max_plans)?;
        let r = self.robust_mu;
        require("robust_mu", r, (0.0..1.0).contains(&r), "must be in [0, 1)")?;
        positive("drop_m", self.drop_m)?;
        require(
            "tipped_deg",
            self.tipped_deg,
            self.tipped_deg > 0.0 && self.tipped_deg <= 180.0,
            "must be in (0, 180] deg",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn backend_names_agree_on_the_command_line_and_in_files() {
        let names: Vec<String> = Backend::value_variants()
            .iter()
            .map(|b| {
                let cli = b.to_possible_value().expect("no skipped variant");
                let file = serde_json::to_string(b).expect("serialises");
                assert_eq!(file, format!("\"{}\"", cli.get_name()));
                cli.get_name().to_string()
            })
            .collect();
        assert_eq!(names, ["rapier", "mujoco"]);
    }

    #[test]
    fn drop_and_knock_over_thresholds_are_checked() {
        assert_eq!(SimSettings::default().validate(), Ok(()));
        let no_drop = SimSettings {
            drop_m: 0.0,
            ..SimSettings::default()
        };
        assert_eq!(no_drop.validate().unwrap_err().field, "drop_m");
        let past_upside_down = SimSettings {
            tipped_deg: 190.0,
            ..SimSettings::default()
        };
        assert_eq!(past_upside_down.validate().unwrap_err().field, "tipped_deg");
    }
}
