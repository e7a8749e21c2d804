//! Scoring a contact sequence (SPEC §2, §3): solve the contact optimisation, integrate the
//! object under the solved forces, and judge the pose distance D by its reward.

use crate::dynamics::{PoseError, integrate};
use crate::motion::Wrench;
use crate::plan::Problem;
use crate::plan::admm::{self, AdmmSettings, AdmmSolution, AdmmStatus, Memory, WarmStart, starts};
use crate::plan::plan_file::{
    ContactPlan, PLAN_FORMAT, PlanDesired, PlanEvaluation, PlanFinger, PlanGround, PlanObject,
    PlanRegion, PlanResidual, PlanStep, quat, v3,
};
use crate::plan::roll::roll_contacts;
use crate::plan::sequence::{ContactSequence, SequenceError};
use crate::plan::squeeze::{Grip, Joints, squeeze};
use crate::task::Task;
use crate::world::{GRAVITY, JointAngles};
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::time::Instant;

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

impl ScoreSettings {
    /// The largest angle error a feasible plan may have at any step [rad]: D ≤ D_th with
    /// D = ‖Δp‖ + β·angle bounds it by D_th/β (infinite for β = 0).
    pub fn angle_allowance(&self) -> f64 {
        match self.beta > 0.0 {
            true => self.threshold / self.beta,
            false => f64::INFINITY,
        }
    }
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

/// Solves the contact optimisation for `seq`, integrates the object under the solved forces
/// and scores the result (SPEC §2, §3). A sequence that does not fit the task is an error; a
/// sequence that fits but cannot work is a plan with `feasible = false` and reward 0. Feasible:
/// a solution exists, the final D ≤ D_th (paper III-A-4), and the integrated motion stays within
/// D_th of the desired one at every step.
pub fn score_sequence(
    problem: &Problem,
    seq: &ContactSequence,
) -> Result<ContactPlan, SequenceError> {
    score_with_memory(problem, seq, problem.admm_memory(), Finish::Full)
}

/// What is done to a feasible plan after its evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// Its tips rolled and grip forces added (`roll_tips`, `grip_utilisation`): a plan to
    /// execute.
    Full,
    /// Nothing: the evaluation and the solved forces, for a search that keeps only rewards
    /// and sequences (the finishing changes neither).
    EvaluationOnly,
}

/// [`score_sequence`] with the ADMM reading and adding to `memory` (one belonging to this
/// problem) instead of the problem's own: the same plan, as fast as what `memory` knows; with
/// [`Finish::EvaluationOnly`] the same evaluation, the plan not finished.
pub fn score_with_memory(
    problem: &Problem,
    seq: &ContactSequence,
    memory: &Memory,
    finish: Finish,
) -> Result<ContactPlan, SequenceError> {
    let task = &problem.task;
    let settings = problem.settings();
    seq.check(task)?;
    let started = Instant::now();
    let allowance = settings.score.angle_allowance();
    let mut admm_time_s = 0.0;
    let mut solve = |admm_settings: &AdmmSettings, warm: Option<&WarmStart>| {
        let t0 = Instant::now();
        let sol = admm::solve(task, seq, admm_settings, warm, memory, allowance);
        admm_time_s += t0.elapsed().as_secs_f64();
        Judged::of(task, seq, &settings.score, sol)
    };
    let first = solve(&settings.admm, None);
    let mut restarts = RestartCost::default();
    let judged =
        race_restarts(task, &first, &settings.admm, &mut solve, &mut restarts).unwrap_or(first);
    let feasible = judged.feasible();
    let Judged {
        sol,
        mut applied,
        motion,
        reward: r,
        ..
    } = judged;
    let evaluation = PlanEvaluation {
        final_position: v3(&motion.last.translation.vector),
        final_quaternion_wxyz: quat(&motion.last),
        error_cm: motion.error.cm(),
        error_deg: motion.error.deg(),
        distance: motion.error.distance,
        path_distance: motion.path_distance,
        diverged_at_step: motion.diverged_at_step,
        reward: r,
        feasible,
        admm_status: sol.status,
        admm_iterations: sol.iterations,
        admm_trace: sol.trace.clone(),
        torque_residual: sol.torque_residual,
        force_residual: sol.force_residual,
        restart_runs: restarts.runs,
        restart_iterations: restarts.iterations,
        admm_time_s,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let finished = evaluation.feasible && finish == Finish::Full;
    if finished && settings.admm.roll_tips {
        roll_contacts(task, &mut applied.steps, &settings.ik_settings());
    }
    if finished && settings.admm.grip_utilisation < 1.0 {
        grip(problem, &mut applied.steps);
    }
    Ok(plan_of(task, seq, applied.steps, evaluation))
}

/// What the restarts of one evaluation ran: starts probed and iterations in all.
#[derive(Debug, Default)]
struct RestartCost {
    runs: usize,
    iterations: usize,
}

/// The restarts after a `first` run that the score finds infeasible and that did not prove so
/// (a failed sub-problem or mode test holds wherever a run starts; `AdmmSettings::restarts`),
/// raced: from each start in turn a probe of `restart_probe_iterations`, the first that ends
/// feasible kept (where it was cut short, its end if the score rewards that more); then the
/// `restart_finalists` probes cut short whose motions stayed closest to the desired one (the
/// smallest largest D on the way) go on from where they stopped, the first feasible kept.
/// `solve` runs the ADMM from a start and judges the run.
fn race_restarts(
    task: &Task,
    first: &Judged,
    admm: &AdmmSettings,
    solve: &mut dyn FnMut(&AdmmSettings, Option<&WarmStart>) -> Judged,
    cost: &mut RestartCost,
) -> Option<Judged> {
    let proved = matches!(
        first.sol.status,
        AdmmStatus::Infeasible | AdmmStatus::NumericalFailure
    );
    if admm.restarts == 0 || first.feasible() || proved {
        return None;
    }
    let probe_length = admm.restart_probe_iterations.min(admm.max_iterations);
    let probe = AdmmSettings {
        max_iterations: probe_length,
        ..admm.clone()
    };
    let rest = AdmmSettings {
        max_iterations: admm.max_iterations - probe_length,
        ..admm.clone()
    };
    let mut cut_short = Vec::new();
    for k in 1..=admm.restarts {
        let start = starts::restart(task, &first.sol.warm, k, admm.rho);
        let run = solve(&probe, Some(&start));
        cost.runs += 1;
        cost.iterations += run.sol.iterations;
        let cut = run.sol.status == AdmmStatus::IterationLimit && rest.max_iterations > 0;
        if run.feasible() && cut {
            // Cut short before it balanced: its end is kept where the score rewards it more.
            let end = go_on(solve, &rest, &run, cost);
            return Some(if end.reward > run.reward { end } else { run });
        }
        if run.feasible() {
            return Some(run);
        }
        if cut {
            cut_short.push(run);
        }
    }
    // A stable sort: equal distances keep their starts' order.
    cut_short.sort_by(|a, b| a.motion.path_distance.total_cmp(&b.motion.path_distance));
    for probed in cut_short.iter().take(admm.restart_finalists) {
        let run = go_on(solve, &rest, probed, cost);
        if run.feasible() {
            return Some(run);
        }
    }
    None
}

/// Runs a probe cut short on from its iterate (locations, duals, ρ) with the settings `rest`;
/// the run's iterations and trace include the probe's.
fn go_on(
    solve: &mut dyn FnMut(&AdmmSettings, Option<&WarmStart>) -> Judged,
    rest: &AdmmSettings,
    probed: &Judged,
    cost: &mut RestartCost,
) -> Judged {
    let mut run = solve(rest, Some(&probed.sol.warm));
    cost.iterations += run.sol.iterations;
    run.sol.iterations += probed.sol.iterations;
    run.sol.trace.splice(0..0, probed.sol.trace.iter().cloned());
    run
}

/// One ADMM run's solution and what the score makes of it.
struct Judged {
    sol: AdmmSolution,
    /// Whether the run left a solution to judge ([`has_solution`]).
    solved: bool,
    applied: Applied,
    motion: IntegratedMotion,
    reward: f64,
}

impl Judged {
    /// Integrates the object under `sol`'s forces and rewards its final pose if the solution
    /// counts and the path stayed within the threshold.
    fn of(task: &Task, seq: &ContactSequence, score: &ScoreSettings, sol: AdmmSolution) -> Self {
        let solved = has_solution(sol.status, score.require_balance);
        let applied = applied_wrenches(task, seq, &sol);
        let motion = integrated_motion(task, &applied.wrenches, score);
        let reward = match solved && motion.path_distance <= score.threshold {
            true => reward(motion.error.distance, score.threshold),
            false => 0.0,
        };
        Self {
            sol,
            solved,
            applied,
            motion,
            reward,
        }
    }

    /// Feasible (paper III-A-4): a solution whose reward is positive.
    fn feasible(&self) -> bool {
        self.solved && self.reward > 0.0
    }
}

/// Whether the optimiser left a solution to judge. Every status but a failed sub-problem leaves
/// forces in their cones and locations in their regions, so the integrated motion is what
/// those forces do and D judges it (paper III-A-4); a stall only means the torque residual
/// stopped shrinking fast at the largest ρ. With `require_balance`, only a balanced torque
/// counts.
fn has_solution(status: AdmmStatus, require_balance: bool) -> bool {
    match require_balance {
        true => matches!(status, AdmmStatus::Converged | AdmmStatus::Feasible),
        false => !matches!(
            status,
            AdmmStatus::Infeasible | AdmmStatus::NumericalFailure
        ),
    }
}

/// The wrench a solution applies at every step (direct sums of the per-contact forces) and
/// the plan-file steps that show it.
struct Applied {
    wrenches: Vec<Wrench>,
    steps: Vec<PlanStep>,
}

fn applied_wrenches(task: &Task, seq: &ContactSequence, sol: &AdmmSolution) -> Applied {
    let n = task.trajectory.len();
    let mut applied = Applied {
        wrenches: Vec::with_capacity(n),
        steps: Vec::with_capacity(n),
    };
    for t in 0..n {
        let mut total = Wrench::default();
        let fingers = finger_contacts(task, seq, sol, t, &mut total);
        let ground = ground_contacts(task, sol, t, &mut total);
        let state = &task.trajectory.steps[t];
        let desired = task.wrenches[t];
        applied.steps.push(PlanStep {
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
                force: (total.force - desired.force).norm(),
                torque: (total.torque - desired.torque).norm(),
            },
        });
        applied.wrenches.push(total);
    }
    applied
}

/// The fingers' contacts at step `t`, their wrench added to `total`.
fn finger_contacts(
    task: &Task,
    seq: &ContactSequence,
    sol: &AdmmSolution,
    t: usize,
    total: &mut Wrench,
) -> Vec<PlanFinger> {
    let state = &task.trajectory.steps[t];
    let rot = state.pose.rotation;
    let d = task.trajectory.timing.mode_steps;
    (0..task.fingers.len())
        .map(|c| {
            let f = sol.finger_forces[t][c];
            let loc = sol.finger_locations[t][c];
            if let Some(p) = loc {
                total.force += f;
                total.torque += (rot * p.coords).cross(&f);
            }
            PlanFinger {
                region: seq.region_at(c, t, d),
                location_object: loc.map(|p| v3(&p.coords)),
                location_world: loc.map(|p| v3(&(state.pose * p).coords)),
                force_world: v3(&f),
                roll_object: None,
            }
        })
        .collect()
}

/// The finger forces of a feasible plan's steps with internal forces added where two or more
/// fingers touch, so that they hold with friction to spare (see [`squeeze`]); the wrench of
/// every step is unchanged. Each finger's posture comes from IK of its tip at the contact,
/// warm-started from its previous step.
fn grip(problem: &Problem, steps: &mut [PlanStep]) {
    let task = &problem.task;
    let settings = problem.settings();
    let ik = settings.ik_settings();
    let mut postures: Vec<Option<JointAngles>> = vec![None; task.fingers.len()];
    for (t, step) in steps.iter_mut().enumerate() {
        let pose = &task.trajectory.steps[t].pose;
        let mut grips = Vec::new();
        for (c, f) in step.fingers.iter().enumerate() {
            let (Some(region), Some(loc)) = (task.region(f.region), f.location_object) else {
                continue;
            };
            let finger = &task.fingers[c];
            let tip = pose * (Point3::from(loc) + region.normal * finger.tip_radius);
            let sol = finger.ik(&tip, postures[c].as_ref(), &ik);
            postures[c] = Some(sol.q);
            if sol.error > ik.tolerance {
                continue;
            }
            let joints = Joints {
                jt: finger.jacobian(&sol.q).transpose(),
                gravity: finger.gravity_torque(&sol.q, &GRAVITY),
                limits: Vector3::from(finger.effort_limits()),
            };
            let grip = Grip {
                point: pose * Point3::from(loc),
                inward: -(pose.rotation * region.normal),
                force: Vector3::from(f.force_world),
                joints,
            };
            grips.push((c, grip));
        }
        if grips.len() < 2 {
            continue;
        }
        let mut squeezed: Vec<Grip> = grips.iter().map(|(_, g)| *g).collect();
        let admm = &settings.admm;
        squeeze(
            &mut squeezed,
            task.object.mu,
            admm.grip_utilisation,
            admm.max_force,
        );
        for ((c, _), g) in grips.iter().zip(&squeezed) {
            step.fingers[*c].force_world = v3(&g.force);
        }
    }
}

/// The ground contacts at step `t`, their wrench added to `total`.
fn ground_contacts(
    task: &Task,
    sol: &AdmmSolution,
    t: usize,
    total: &mut Wrench,
) -> Vec<PlanGround> {
    task.ground_contacts[t]
        .iter()
        .zip(&sol.ground_forces[t])
        .map(|(g, f)| {
            total.force += f;
            total.torque += g.lever.cross(f);
            PlanGround {
                point_world: v3(&g.point.coords),
                force_world: v3(f),
                sliding: g.sliding.is_some(),
            }
        })
        .collect()
}

/// The object integrated under the applied wrenches, against the desired motion.
struct IntegratedMotion {
    /// The final integrated pose.
    last: Isometry3<f64>,
    /// Its error against the desired final pose.
    error: PoseError,
    /// The largest D along the way: a solution whose torque residual stays large can still end
    /// near the goal by chance.
    path_distance: f64,
    /// The first step whose D exceeds D_th, if any.
    diverged_at_step: Option<usize>,
}

fn integrated_motion(task: &Task, wrenches: &[Wrench], score: &ScoreSettings) -> IntegratedMotion {
    let traj = &task.trajectory;
    let n = traj.len();
    let poses = integrate(
        &task.object,
        &task.start,
        &wrenches[..n - 1],
        traj.timing.dt,
    );
    let last = poses[n - 1];
    let distances: Vec<f64> = (poses.iter().zip(&traj.steps))
        .map(|(p, s)| PoseError::between(p, &s.pose, score.beta).distance)
        .collect();
    IntegratedMotion {
        last,
        error: PoseError::between(&last, &traj.final_pose(), score.beta),
        path_distance: distances.iter().copied().fold(0.0, f64::max),
        diverged_at_step: distances
            .iter()
            .position(|d| d.is_nan() || *d > score.threshold),
    }
}

/// The plan file of a scored sequence.
fn plan_of(
    task: &Task,
    seq: &ContactSequence,
    steps: Vec<PlanStep>,
    evaluation: PlanEvaluation,
) -> ContactPlan {
    let o = &task.object;
    ContactPlan {
        format: PLAN_FORMAT.to_string(),
        task: task.name.clone(),
        dt: task.trajectory.timing.dt,
        mode_steps: task.trajectory.timing.mode_steps,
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
        evaluation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motion_leaves_the_desired_one_where_a_held_object_first_falls_behind() {
        // A wrench that cancels gravity holds the object at its start pose, so D at step k is
        // that of the start against the desired pose there: the first step where the desired
        // motion is more than D_th from where it began.
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/primitives/SC.toml");
        let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
        let score = ScoreSettings::default();
        let hold = Wrench {
            force: -GRAVITY * task.object.mass,
            torque: Vector3::zeros(),
        };
        let motion = integrated_motion(&task, &vec![hold; task.trajectory.len()], &score);
        let expected = (task.trajectory.steps.iter()).position(|s| {
            let moved = (s.pose.translation.vector - task.start.translation.vector).norm();
            moved + score.beta * s.pose.rotation.angle_to(&task.start.rotation) > score.threshold
        });
        assert!(expected.is_some_and(|k| k > 1), "{expected:?}");
        assert_eq!(motion.diverged_at_step, expected);
        assert!(motion.path_distance > score.threshold);
    }

    #[test]
    fn reward_ends() {
        assert!((reward(0.0, 0.03) - 1.0).abs() < 1e-15);
        assert_eq!(reward(0.03, 0.03), 0.0);
        assert_eq!(reward(0.5, 0.03), 0.0);
        assert_eq!(reward(f64::NAN, 0.03), 0.0);
    }
}
