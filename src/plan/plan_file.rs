//! The plan file (`dexplan.plan/1`, SPEC §8): a contact sequence with its solved locations and
//! forces per step and its evaluation, as written, read back and checked against a scenario.

use crate::plan::admm::{AdmmStatus, IterationRecord};
use crate::plan::sequence::ContactSequence;
use crate::task::Task;
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format tag of plan files this version writes and reads.
pub const PLAN_FORMAT: &str = "dexplan.plan/1";

/// The object as the plan saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanObject {
    /// Mass [kg].
    pub mass: f64,
    /// Inertia about the centre, object axes [kg·m²].
    pub inertia: [[f64; 3]; 3],
    /// Side lengths [m].
    pub size: [f64; 3],
    /// Finger–object friction.
    pub mu: f64,
    /// Object–ground friction.
    pub mu_ground: f64,
    /// Gravity [m/s²].
    pub gravity: [f64; 3],
}

/// A touchable region, object frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRegion {
    /// Region number (1-based).
    pub id: usize,
    /// Face name (-x, +x, …).
    pub name: String,
    /// Centre [m].
    pub center: [f64; 3],
    /// Outward unit normal.
    pub normal: [f64; 3],
    /// Tangents t₁, t₂ (t₁ × t₂ = n).
    pub tangents: [[f64; 3]; 2],
    /// Half sizes along the tangents [m].
    pub half_size: [f64; 2],
}

/// The desired object state at a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanDesired {
    /// Centre position [m].
    pub position: [f64; 3],
    /// Orientation (w, x, y, z).
    pub quaternion_wxyz: [f64; 4],
    /// Centre velocity [m/s].
    pub velocity: [f64; 3],
    /// Angular velocity [rad/s].
    pub angular_velocity: [f64; 3],
    /// Centre acceleration [m/s²].
    pub acceleration: [f64; 3],
    /// Angular acceleration [rad/s²].
    pub angular_acceleration: [f64; 3],
}

/// One finger at a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFinger {
    /// Region touched (0 = free, zero force).
    pub region: usize,
    /// Contact point, object frame [m] (null when free).
    pub location_object: Option<[f64; 3]>,
    /// Contact point at the desired pose, world frame [m] (null when free).
    pub location_world: Option<[f64; 3]>,
    /// Force on the object, world frame [N].
    pub force_world: [f64; 3],
    /// Where the sticking tip's contact has rolled to from `location_object` as the finger
    /// follows the plan, object frame [m] (see `plan::roll`; absent in plans made without
    /// `roll_tips` or before it, and when free). The executor tracks the rolled point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_object: Option<[f64; 3]>,
}

/// One ground contact at a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanGround {
    /// Contact point at the desired pose, world frame [m].
    pub point_world: [f64; 3],
    /// Force on the object, world frame [N].
    pub force_world: [f64; 3],
    /// Whether the contact slides (friction fixed to −μₑ f_n along the motion).
    pub sliding: bool,
}

/// Residuals of the equations of motion at a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanResidual {
    /// ‖Σ f − f_des‖ [N].
    pub force: f64,
    /// ‖Σ r × f − τ_des‖ [N·m].
    pub torque: f64,
}

/// Everything at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanStep {
    /// Desired object state.
    pub desired: PlanDesired,
    /// One entry per finger.
    pub fingers: Vec<PlanFinger>,
    /// The ground contacts of this step.
    pub ground: Vec<PlanGround>,
    /// Residuals.
    pub residual: PlanResidual,
}

/// How good the plan is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEvaluation {
    /// Final position integrated from the solved forces [m].
    pub final_position: [f64; 3],
    /// Final orientation integrated from the solved forces (w, x, y, z).
    pub final_quaternion_wxyz: [f64; 4],
    /// Position error against the desired final pose [cm].
    pub error_cm: f64,
    /// Angle error against the desired final pose [deg].
    pub error_deg: f64,
    /// D = ‖Δp‖ + β‖Δθ‖ [m].
    pub distance: f64,
    /// The largest D between the integrated and the desired pose over all steps [m] (0 in
    /// plan files written before it was recorded).
    #[serde(default)]
    pub path_distance: f64,
    /// The first step whose integrated pose is more than D_th from the desired one: where the
    /// plan left the motion (left out when it never did, and in plan files written before it
    /// was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diverged_at_step: Option<usize>,
    /// Reward in [0, 1].
    pub reward: f64,
    /// The optimiser left a solution (one with the torque balanced, with `require_balance`),
    /// D ≤ D_th, and the integrated motion stayed within D_th of the desired one at every step.
    pub feasible: bool,
    /// How the ADMM ended.
    pub admm_status: AdmmStatus,
    /// ADMM iterations.
    pub admm_iterations: usize,
    /// Residuals of every ADMM iteration.
    pub admm_trace: Vec<IterationRecord>,
    /// Largest torque residual [N·m].
    pub torque_residual: f64,
    /// Largest force residual [N].
    pub force_residual: f64,
    /// ADMM restarts run after the first run (`[planner.admm] restarts`; 0 in plan files
    /// written before they were recorded).
    #[serde(default)]
    pub restart_runs: usize,
    /// Iterations of those restarts, summed.
    #[serde(default)]
    pub restart_iterations: usize,
    /// Wall time of the ADMM, every run summed [s].
    pub admm_time_s: f64,
    /// Wall time of the whole evaluation (ADMM, integration, plan assembly) [s].
    pub wall_time_s: f64,
}

/// A contact plan, as written to and read from plan files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactPlan {
    /// Always [`PLAN_FORMAT`].
    pub format: String,
    /// Task name.
    pub task: String,
    /// Seconds per step.
    pub dt: f64,
    /// Steps per contact mode.
    pub mode_steps: usize,
    /// The object.
    pub object: PlanObject,
    /// The touchable regions.
    pub regions: Vec<PlanRegion>,
    /// The contact sequence, one region per finger per mode.
    pub sequence: Vec<Vec<usize>>,
    /// Per step.
    pub steps: Vec<PlanStep>,
    /// The evaluation.
    pub evaluation: PlanEvaluation,
}

/// Why a plan file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PlanFileError {
    /// Unreadable file.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: std::path::PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Not a plan file.
    #[error("{file}: not a plan file: {message}")]
    Parse {
        /// The file.
        file: std::path::PathBuf,
        /// What the JSON reader said.
        message: String,
    },
    /// Another format version.
    #[error("{file}: format `{found}` is not `{PLAN_FORMAT}`")]
    Format {
        /// The file.
        file: std::path::PathBuf,
        /// The format it has.
        found: String,
    },
}

/// Why a plan does not fit a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanMismatch {
    /// Another object mass.
    #[error("field `object.mass`: {plan} kg, the scenario's is {scenario} kg")]
    Mass {
        /// The plan's [kg].
        plan: f64,
        /// The scenario's [kg].
        scenario: f64,
    },
    /// Another object size.
    #[error("field `object.size`: {plan:?} m, the scenario's is {scenario:?} m")]
    Size {
        /// The plan's [m].
        plan: [f64; 3],
        /// The scenario's [m].
        scenario: [f64; 3],
    },
    /// Other friction coefficients.
    #[error(
        "fields `object.mu`, `object.mu_ground`: friction coefficients differ from the scenario's"
    )]
    Friction,
    /// Another number of regions.
    #[error("field `regions`: {plan} regions, the scenario has {scenario}")]
    RegionCount {
        /// The plan's.
        plan: usize,
        /// The scenario's.
        scenario: usize,
    },
    /// A region (its index in `regions`) with another centre, normal or size.
    #[error("field `regions[{0}]`: centre, normal or size differs from the scenario's region")]
    Region(usize),
    /// Another step or length.
    #[error(
        "fields `steps`, `dt`: {plan_steps} steps of {plan_dt} s, the scenario has {steps} of {dt} s"
    )]
    Steps {
        /// The plan's steps.
        plan_steps: usize,
        /// The plan's step [s].
        plan_dt: f64,
        /// The scenario's steps.
        steps: usize,
        /// The scenario's step [s].
        dt: f64,
    },
    /// Another number of fingers.
    #[error("field `steps[..].fingers`: the number of fingers differs from the scenario's")]
    Fingers,
    /// Another mode length or number of modes.
    #[error(
        "fields `sequence`, `mode_steps`: {plan_modes} modes of {plan_steps} steps, the scenario has {modes} of {steps}"
    )]
    Modes {
        /// The plan's modes.
        plan_modes: usize,
        /// The plan's `mode_steps`.
        plan_steps: usize,
        /// The scenario's modes.
        modes: usize,
        /// The scenario's steps per mode.
        steps: usize,
    },
    /// A contact sequence that does not fit the scenario.
    #[error("field `sequence`: {0}")]
    Sequence(String),
    /// A step that this scenario's plans cannot have.
    #[error("field `steps[{step}].{field}`: {why}")]
    Step {
        /// The step (0-based).
        step: usize,
        /// The field of the step, e.g. `fingers[0].region`.
        field: String,
        /// What is wrong.
        why: String,
    },
}

/// Largest finger force a plan may hold, per component [N]: far above what a finger makes.
const MAX_PLAN_FORCE: f64 = 1e3;

/// Why finger `k`'s entry at one step cannot be (`region` is what the sequence says): the
/// field at fault and why.
fn finger_problem(
    task: &Task,
    k: usize,
    f: &PlanFinger,
    region: usize,
) -> Option<(String, String)> {
    let field = |name: &str| format!("fingers[{k}].{name}");
    if f.region != region {
        let why = format!("region {} where the sequence says {region}", f.region);
        return Some((field("region"), why));
    }
    if !f
        .force_world
        .iter()
        .all(|v| v.is_finite() && v.abs() <= MAX_PLAN_FORCE)
    {
        let why = format!(
            "{:?} N is not finite or above {MAX_PLAN_FORCE} N",
            f.force_world
        );
        return Some((field("force_world"), why));
    }
    let Some(r) = task.region(region) else {
        if f.roll_object.is_some() {
            let why = "a free finger cannot roll".to_string();
            return Some((field("roll_object"), why));
        }
        return (f.location_object.is_some() || f.force_world != [0.0; 3]).then(|| {
            let why = "a free finger with a contact point or force".to_string();
            (field("location_object"), why)
        });
    };
    if let Some(roll) = f.roll_object {
        let size = task.object.size.norm();
        let d = Vector3::from(roll);
        if !d.iter().all(|v| v.is_finite()) || d.norm() > size {
            let why = format!("{roll:?} m is not finite or longer than the object ({size} m)");
            return Some((field("roll_object"), why));
        }
    }
    let Some(p) = f.location_object else {
        let why = format!("missing for a finger on region {region}");
        return Some((field("location_object"), why));
    };
    let d = Vector3::from(p) - r.center.coords;
    let off_plane = d.dot(&r.normal).abs();
    let outside = (0..2).any(|i| d.dot(&r.tangents[i]).abs() > r.half_size[i] + 1e-6);
    (!d.iter().all(|v| v.is_finite()) || off_plane > 1e-6 || outside).then(|| {
        let why = format!("{p:?} m is not on region {region}");
        (field("location_object"), why)
    })
}

/// A vector as plan-file numbers.
pub(crate) fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// An orientation as plan-file numbers (w, x, y, z).
pub(crate) fn quat(pose: &Isometry3<f64>) -> [f64; 4] {
    let q = pose.rotation;
    [q.w, q.i, q.j, q.k]
}

impl ContactPlan {
    /// Reads a plan file, refusing other format versions.
    pub fn load(path: &Path) -> Result<Self, PlanFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| PlanFileError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| PlanFileError::Parse {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let found = value["format"].as_str().unwrap_or("(none)").to_string();
        if found != PLAN_FORMAT {
            return Err(PlanFileError::Format {
                file: path.to_path_buf(),
                found,
            });
        }
        // Parsed again from the text, so that an error gives its line and column.
        serde_json::from_str(&text).map_err(|e| PlanFileError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Checks that the plan was made for `task`: same object, regions, step and length.
    pub fn check_matches(&self, task: &Task) -> Result<(), PlanMismatch> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
        let o = &task.object;
        let mine = &self.object;
        if !close(mine.mass, o.mass) {
            return Err(PlanMismatch::Mass {
                plan: mine.mass,
                scenario: o.mass,
            });
        }
        if !(0..3).all(|i| close(mine.size[i], o.size[i])) {
            return Err(PlanMismatch::Size {
                plan: mine.size,
                scenario: v3(&o.size),
            });
        }
        if !close(mine.mu, o.mu) || !close(mine.mu_ground, task.ground.mu) {
            return Err(PlanMismatch::Friction);
        }
        if self.regions.len() != task.regions.len() {
            return Err(PlanMismatch::RegionCount {
                plan: self.regions.len(),
                scenario: task.regions.len(),
            });
        }
        for (i, (p, r)) in self.regions.iter().zip(&task.regions).enumerate() {
            let same = (0..3)
                .all(|i| close(p.center[i], r.center[i]) && close(p.normal[i], r.normal[i]))
                && (0..2).all(|i| close(p.half_size[i], r.half_size[i]));
            if !same {
                return Err(PlanMismatch::Region(i));
            }
        }
        if !close(self.dt, task.trajectory.timing.dt) || self.steps.len() != task.trajectory.len() {
            return Err(PlanMismatch::Steps {
                plan_steps: self.steps.len(),
                plan_dt: self.dt,
                steps: task.trajectory.len(),
                dt: task.trajectory.timing.dt,
            });
        }
        if self
            .steps
            .iter()
            .any(|s| s.fingers.len() != task.fingers.len())
        {
            return Err(PlanMismatch::Fingers);
        }
        self.check_steps(task)
    }

    /// Checks every step against the sequence and the scenario: the sequence fits the task,
    /// each finger's region is the sequence's, its contact point lies on that region, its force
    /// is finite and bounded, and the desired pose is the scenario's motion.
    fn check_steps(&self, task: &Task) -> Result<(), PlanMismatch> {
        let timing = &task.trajectory.timing;
        if self.mode_steps != timing.mode_steps || self.sequence.len() != task.trajectory.modes() {
            return Err(PlanMismatch::Modes {
                plan_modes: self.sequence.len(),
                plan_steps: self.mode_steps,
                modes: task.trajectory.modes(),
                steps: timing.mode_steps,
            });
        }
        let step =
            |step: usize, field: String, why: String| PlanMismatch::Step { step, field, why };
        self.contact_sequence()
            .check(task)
            .map_err(|e| PlanMismatch::Sequence(e.to_string()))?;
        for (t, s) in self.steps.iter().enumerate() {
            let regions = &self.sequence[t / self.mode_steps];
            for (k, (f, &region)) in s.fingers.iter().zip(regions).enumerate() {
                if let Some((field, why)) = finger_problem(task, k, f, region) {
                    return Err(step(t, field, why));
                }
            }
            let want = &task.trajectory.steps[t].pose;
            let q = s.desired.quaternion_wxyz;
            let rotation = UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3]));
            let position = Vector3::from(s.desired.position);
            let unit = (q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() <= 1e-6;
            let same = (position - want.translation.vector).norm() <= 1e-6
                && rotation.angle_to(&want.rotation) <= 1e-6;
            if !(unit && same) {
                let why = "not this scenario's motion (or not a unit quaternion)".into();
                return Err(step(t, "desired".into(), why));
            }
        }
        Ok(())
    }

    /// The contact sequence of the plan.
    pub fn contact_sequence(&self) -> ContactSequence {
        ContactSequence {
            modes: self.sequence.clone(),
        }
    }
}
