//! The plan file (`dexplan.plan/1`, SPEC §8): a contact sequence with its solved locations and
//! forces, per step, and its evaluation; and the evaluation of a sequence that produces it.

use crate::dynamics::{PoseError, Wrench, integrate};
use crate::plan::admm::{self, AdmmStatus, IterationRecord};
use crate::plan::score::reward;
use crate::plan::sequence::{ContactSequence, SequenceError};
use crate::task::Task;
use crate::world::GRAVITY;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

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
    /// Wall time of the ADMM [s].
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

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn quat(pose: &Isometry3<f64>) -> [f64; 4] {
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
        serde_json::from_value(value).map_err(|e| PlanFileError::Parse {
            file: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Checks that the plan was made for `task`: same object, regions, step and length.
    pub fn check_matches(&self, task: &Task) -> Result<(), String> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
        let o = &task.object;
        let mine = &self.object;
        if !close(mine.mass, o.mass) {
            return Err(format!(
                "object mass {} kg, the scenario's is {} kg",
                mine.mass, o.mass
            ));
        }
        if !(0..3).all(|i| close(mine.size[i], o.size[i])) {
            return Err(format!(
                "object size {:?} m, the scenario's is {:?} m",
                mine.size,
                [o.size.x, o.size.y, o.size.z]
            ));
        }
        if !close(mine.mu, o.mu) || !close(mine.mu_ground, task.ground.mu) {
            return Err("friction coefficients differ from the scenario's".into());
        }
        if self.regions.len() != task.regions.len() {
            return Err(format!(
                "{} regions, the scenario has {}",
                self.regions.len(),
                task.regions.len()
            ));
        }
        for (p, r) in self.regions.iter().zip(&task.regions) {
            let same = (0..3)
                .all(|i| close(p.center[i], r.center[i]) && close(p.normal[i], r.normal[i]))
                && (0..2).all(|i| close(p.half_size[i], r.half_size[i]));
            if !same {
                return Err(format!("region {} differs from the scenario's", p.id));
            }
        }
        if !close(self.dt, task.trajectory.timing.dt) || self.steps.len() != task.trajectory.len() {
            return Err(format!(
                "{} steps of {} s, the scenario has {} of {} s",
                self.steps.len(),
                self.dt,
                task.trajectory.len(),
                task.trajectory.timing.dt
            ));
        }
        if self
            .steps
            .iter()
            .any(|s| s.fingers.len() != task.fingers.len())
        {
            return Err("the number of fingers differs from the scenario's".into());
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

/// Solves the contact optimisation for `seq`, integrates the object under the solved forces
/// and scores the result (SPEC §2, §3). A sequence that does not fit the task is an error; a
/// sequence that fits but cannot work is a plan with `feasible = false` and reward 0. Feasible:
/// a solution exists, the final D ≤ D_th (paper III-A-4), and the integrated motion stays within
/// D_th of the desired one at every step.
pub fn evaluate(task: &Task, seq: &ContactSequence) -> Result<ContactPlan, SequenceError> {
    seq.check(task)?;
    let started = Instant::now();
    let settings = &task.planner;
    let sol = admm::solve(task, seq, &settings.admm, None);
    let admm_time_s = started.elapsed().as_secs_f64();
    let traj = &task.trajectory;
    let n = traj.len();
    let d = traj.timing.mode_steps;
    // Every status but a failed sub-problem leaves forces in their cones and locations in
    // their regions, so the integrated motion is what those forces do and D judges it (paper
    // III-A-4). A stall only means the torque residual stopped shrinking fast at the largest ρ:
    // it may be 1e-4 N·m on a few steps, which D sees, or the locations may still be settling.
    // With `require_balance`, only a balanced torque counts.
    let solved = match settings.score.require_balance {
        true => matches!(sol.status, AdmmStatus::Converged | AdmmStatus::Feasible),
        false => !matches!(
            sol.status,
            AdmmStatus::Infeasible | AdmmStatus::NumericalFailure
        ),
    };
    // The wrench the solution applies, by direct sums of the per-contact forces.
    let mut wrenches = Vec::with_capacity(n);
    let mut steps = Vec::with_capacity(n);
    for t in 0..n {
        let state = &traj.steps[t];
        let rot = state.pose.rotation;
        let mut total = Wrench::default();
        let mut fingers = Vec::with_capacity(task.fingers.len());
        for c in 0..task.fingers.len() {
            let f = sol.finger_forces[t][c];
            let loc = sol.finger_locations[t][c];
            if let Some(p) = loc {
                total.force += f;
                total.torque += (rot * p.coords).cross(&f);
            }
            fingers.push(PlanFinger {
                region: seq.region_at(c, t, d),
                location_object: loc.map(|p| v3(&p.coords)),
                location_world: loc.map(|p| v3(&(state.pose * p).coords)),
                force_world: v3(&f),
            });
        }
        let mut ground = Vec::new();
        for (g, f) in task.ground_contacts[t].iter().zip(&sol.ground_forces[t]) {
            total.force += f;
            total.torque += g.lever.cross(f);
            ground.push(PlanGround {
                point_world: v3(&g.point.coords),
                force_world: v3(f),
                sliding: g.sliding.is_some(),
            });
        }
        let (f_des, tau_des) = task.wrenches[t];
        steps.push(PlanStep {
            desired: PlanDesired {
                position: v3(&state.pose.translation.vector),
                quaternion_wxyz: quat(&state.pose),
                velocity: v3(&state.velocity),
                angular_velocity: v3(&state.angular_velocity),
                acceleration: v3(&state.acceleration),
                angular_acceleration: v3(&state.angular_acceleration),
            },
            fingers,
            ground,
            residual: PlanResidual {
                force: (total.force - f_des).norm(),
                torque: (total.torque - tau_des).norm(),
            },
        });
        wrenches.push(total);
    }
    let poses = integrate(
        &task.object,
        &task.start,
        &wrenches[..n - 1],
        traj.timing.dt,
    );
    let last = poses[n - 1];
    let beta = settings.score.beta;
    let err = PoseError::between(&last, &traj.final_pose(), beta);
    // The largest D along the way: a solution whose torque residual stays large can still
    // end near the goal by chance (a stalled one spun the cube and ended 16° off).
    let path_distance = poses
        .iter()
        .zip(&traj.steps)
        .map(|(p, s)| PoseError::between(p, &s.pose, beta).distance)
        .fold(0.0, f64::max);
    let threshold = settings.score.threshold;
    let r = if solved && path_distance <= threshold {
        reward(err.distance, threshold)
    } else {
        0.0
    };
    let o = &task.object;
    Ok(ContactPlan {
        format: PLAN_FORMAT.to_string(),
        task: task.name.clone(),
        dt: traj.timing.dt,
        mode_steps: d,
        object: PlanObject {
            mass: o.mass,
            inertia: std::array::from_fn(|i| std::array::from_fn(|j| o.inertia[(i, j)])),
            size: v3(&o.size),
            mu: o.mu,
            mu_ground: task.ground.mu,
            gravity: v3(&GRAVITY),
        },
        regions: task
            .regions
            .iter()
            .map(|r| PlanRegion {
                id: r.id,
                name: r.face.name().to_string(),
                center: v3(&r.center.coords),
                normal: v3(&r.normal),
                tangents: [v3(&r.tangents[0]), v3(&r.tangents[1])],
                half_size: r.half_size,
            })
            .collect(),
        sequence: seq.modes.clone(),
        steps,
        evaluation: PlanEvaluation {
            final_position: v3(&last.translation.vector),
            final_quaternion_wxyz: quat(&last),
            error_cm: err.cm(),
            error_deg: err.deg(),
            distance: err.distance,
            path_distance,
            reward: r,
            feasible: solved && r > 0.0,
            admm_status: sol.status,
            admm_iterations: sol.iterations,
            admm_trace: sol.trace.clone(),
            torque_residual: sol.torque_residual,
            force_residual: sol.force_residual,
            admm_time_s,
            wall_time_s: started.elapsed().as_secs_f64(),
        },
    })
}
