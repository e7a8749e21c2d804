//! Open-loop execution of a plan (SPEC §6): per-finger references from the plan, impedance
//! control, the simulator stepping at 1 ms, and the object's pose error against the plan's
//! desired motion. The object pose is never fed back.
//!
//! Each finger follows phases built from its blocks of constant region: while in contact the
//! tip centre tracks the planned contact point at the desired object pose, one tip radius out
//! along the face normal, and pushes with the planned force; before a contact it waits at a
//! stand-off point `standoff_m` out along the face normal and approaches over `approach_s`,
//! arriving when the mode starts; after a contact it retreats along the normal over
//! `retreat_s`. Moves between stand-off points rise above the object first, so fingers never
//! sweep through it. The scene settles for `settle_s` before the plan's time 0.

use super::impedance::{self, TipReference};
use super::{ObjectState, SimContact, SimSettings, Simulator};
use crate::dynamics::PoseError;
use crate::plan::plan_file::ContactPlan;
use crate::world::{Finger, IkSettings, JointAngles};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::time::Instant;

/// The plan's desired object motion, interpolated between its steps.
#[derive(Debug, Clone)]
pub struct DesiredMotion {
    dt: f64,
    poses: Vec<Isometry3<f64>>,
    velocities: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl DesiredMotion {
    /// From the plan's steps.
    pub fn of(plan: &ContactPlan) -> Self {
        let v = |a: &[f64; 3]| Vector3::from(*a);
        Self {
            dt: plan.dt,
            poses: plan
                .steps
                .iter()
                .map(|s| {
                    let q = s.desired.quaternion_wxyz;
                    Isometry3::from_parts(
                        Translation3::from(v(&s.desired.position)),
                        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
                    )
                })
                .collect(),
            velocities: plan
                .steps
                .iter()
                .map(|s| (v(&s.desired.velocity), v(&s.desired.angular_velocity)))
                .collect(),
        }
    }

    /// Duration of the plan [s]: T·Δt.
    pub fn duration(&self) -> f64 {
        self.poses.len() as f64 * self.dt
    }

    /// Pose, velocity and angular velocity at time t (clamped to the plan), interpolating
    /// linearly between steps (rotation by slerp).
    pub fn at(&self, t: f64) -> (Isometry3<f64>, Vector3<f64>, Vector3<f64>) {
        let last = self.poses.len() - 1;
        let x = (t / self.dt).clamp(0.0, last as f64);
        let k = (x.floor() as usize).min(last);
        let k1 = (k + 1).min(last);
        let a = x - k as f64;
        let (p0, p1) = (&self.poses[k], &self.poses[k1]);
        let pos = p0.translation.vector.lerp(&p1.translation.vector, a);
        let rot = p0.rotation.slerp(&p1.rotation, a);
        let (v0, w0) = self.velocities[k];
        let (v1, w1) = self.velocities[k1];
        (
            Isometry3::from_parts(Translation3::from(pos), rot),
            v0.lerp(&v1, a),
            w0.lerp(&w1, a),
        )
    }

    /// The final desired pose.
    pub fn final_pose(&self) -> Isometry3<f64> {
        *self.poses.last().expect("a plan has steps")
    }
}

/// One phase of a finger's reference.
#[derive(Debug, Clone)]
enum Phase {
    /// Hold a point.
    Hold(Point3<f64>),
    /// Move along a polyline with minimum-jerk timing.
    Move(Vec<Point3<f64>>),
    /// Track the planned contact of plan steps `first..=last`.
    Contact { first: usize, last: usize },
}

/// A finger's reference over time: phases with their start times.
#[derive(Debug, Clone)]
struct FingerSchedule {
    phases: Vec<(f64, f64, Phase)>,
    start: Point3<f64>,
}

/// What the executor needs to know of a finger's contact at a step.
struct ContactGeometry {
    /// Contact point, object frame.
    location: Point3<f64>,
    /// Outward normal, object frame.
    normal: Vector3<f64>,
}

fn contact_geometry(plan: &ContactPlan, c: usize, k: usize) -> Option<ContactGeometry> {
    let f = &plan.steps[k].fingers[c];
    let region = plan.regions.get(f.region.checked_sub(1)?)?;
    Some(ContactGeometry {
        location: Point3::from(f.location_object?),
        normal: Vector3::from(region.normal),
    })
}

/// Everything the executor computes for one finger at one instant.
#[derive(Debug, Clone, Copy)]
pub struct FingerSample {
    /// Reference.
    pub reference: TipReference,
    /// Joint state.
    pub q: JointAngles,
    /// Tip centre [m].
    pub tip: Point3<f64>,
}

/// One sampled instant of an execution, for observers.
#[derive(Debug, Clone)]
pub struct ExecSample<'a> {
    /// Time from the plan's start [s] (negative while settling).
    pub t: f64,
    /// The simulated object.
    pub object: ObjectState,
    /// The desired object pose.
    pub desired: Isometry3<f64>,
    /// The fingers.
    pub fingers: &'a [FingerSample],
    /// Contacts on the object.
    pub contacts: &'a [SimContact],
    /// Pose error against the desired pose now.
    pub error: PoseError,
}

/// Watches an execution (the Rerun recorder is one); `()` watches nothing.
pub trait ExecutionObserver {
    /// Called every `sample_every` simulation steps.
    fn sample(&mut self, _sample: &ExecSample) {}
}

impl ExecutionObserver for () {}

/// The result of executing a plan.
#[derive(Debug, Clone, Serialize)]
pub struct Execution {
    /// Backend name.
    pub backend: String,
    /// Final object pose error against the plan's final desired pose.
    pub final_error: PoseError,
    /// Final position error [cm].
    pub error_cm: f64,
    /// Final angle error [deg].
    pub error_deg: f64,
    /// Pose error every plan step: (time [s], cm, deg).
    pub error_over_time: Vec<(f64, f64, f64)>,
    /// RMS of the fingertip tracking error over the run [m].
    pub tracking_rms_m: f64,
    /// Largest fingertip tracking error [m].
    pub tracking_max_m: f64,
    /// The object ended more than 2 cm below its desired height.
    pub dropped: bool,
    /// The object ended more than 30° from its desired orientation.
    pub knocked_over: bool,
    /// Simulation steps run.
    pub sim_steps: usize,
    /// Simulated time [s] (settling included).
    pub sim_time_s: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
    /// Simulated time per wall time.
    pub realtime_factor: f64,
}

/// Samples handed to observers: every 10 ms.
const SAMPLE_PERIOD: f64 = 0.01;

/// Executes `plan` open-loop on `sim` with the scene's fingers.
pub fn execute(
    plan: &ContactPlan,
    fingers: &[Finger],
    sim: &mut dyn Simulator,
    settings: &SimSettings,
    observer: &mut dyn ExecutionObserver,
) -> Execution {
    let started = Instant::now();
    let motion = DesiredMotion::of(plan);
    let schedules: Vec<FingerSchedule> = (0..fingers.len())
        .map(|c| schedule(plan, &motion, &fingers[c], c, settings))
        .collect();
    // Initial postures: IK to each schedule's starting point.
    let ik = IkSettings::default();
    let q0: Vec<JointAngles> = fingers
        .iter()
        .zip(&schedules)
        .map(|(f, s)| f.ik(&s.start, None, &ik).q)
        .collect();
    let (start_pose, _, _) = motion.at(0.0);
    sim.reset(&start_pose, &q0);
    let dt = sim.dt();
    let t0 = -settings.settle_s;
    let t_end = motion.duration();
    let steps = ((t_end - t0) / dt).round() as usize;
    let sample_every = ((SAMPLE_PERIOD / dt).round() as usize).max(1);
    let mut samples = vec![
        FingerSample {
            reference: TipReference {
                position: Point3::origin(),
                velocity: Vector3::zeros(),
                force: Vector3::zeros(),
            },
            q: JointAngles::zeros(),
            tip: Point3::origin(),
        };
        fingers.len()
    ];
    let mut torques = vec![Vector3::zeros(); fingers.len()];
    let (mut track_sq, mut track_n, mut track_max) = (0.0, 0usize, 0.0f64);
    let mut error_over_time = Vec::new();
    let mut next_plan_step = 0usize;
    for i in 0..steps {
        let t = t0 + i as f64 * dt;
        for (c, finger) in fingers.iter().enumerate() {
            let js = sim.finger(c);
            let reference = schedules[c].reference(plan, &motion, finger, c, t, settings);
            torques[c] = impedance::torques(finger, &settings.impedance, &js.q, &js.qd, &reference);
            let tip = finger.tip(&js.q);
            let e = (reference.position - tip).norm();
            if t >= 0.0 {
                track_sq += e * e;
                track_n += 1;
                track_max = track_max.max(e);
            }
            samples[c] = FingerSample {
                reference,
                q: js.q,
                tip,
            };
        }
        sim.set_joint_torques(&torques);
        sim.step();
        let t_after = t + dt;
        if t_after >= next_plan_step as f64 * plan.dt - 1e-9 && next_plan_step < plan.steps.len() {
            let (desired, _, _) = motion.at(t_after);
            let err = PoseError::between(&sim.object().pose, &desired, 0.1);
            error_over_time.push((t_after, err.cm(), err.deg()));
            next_plan_step += 1;
        }
        if i % sample_every == 0 || i + 1 == steps {
            let object = sim.object();
            let (desired, _, _) = motion.at(t_after);
            let contacts = sim.contacts();
            observer.sample(&ExecSample {
                t: t_after,
                object,
                desired,
                fingers: &samples,
                contacts: &contacts,
                error: PoseError::between(&object.pose, &desired, 0.1),
            });
        }
    }
    let final_pose = sim.object().pose;
    let goal = motion.final_pose();
    let final_error = PoseError::between(&final_pose, &goal, 0.1);
    let wall = started.elapsed().as_secs_f64();
    let sim_time = steps as f64 * dt;
    Execution {
        backend: sim.name().to_string(),
        error_cm: final_error.cm(),
        error_deg: final_error.deg(),
        final_error,
        error_over_time,
        tracking_rms_m: if track_n > 0 {
            (track_sq / track_n as f64).sqrt()
        } else {
            0.0
        },
        tracking_max_m: track_max,
        dropped: final_pose.translation.vector.z < goal.translation.vector.z - 0.02,
        knocked_over: final_error.deg() > 30.0,
        sim_steps: steps,
        sim_time_s: sim_time,
        wall_time_s: wall,
        realtime_factor: sim_time / wall.max(1e-9),
    }
}

/// The point `offset` out along the face normal from finger c's planned contact at plan step
/// k, at the desired object pose of time t, and that point's velocity. With offset = tip
/// radius it is where the tip centre touches; with more, the stand-off point.
fn face_point(
    plan: &ContactPlan,
    motion: &DesiredMotion,
    c: usize,
    k: usize,
    t: f64,
    offset: f64,
) -> Option<(Point3<f64>, Vector3<f64>)> {
    let g = contact_geometry(plan, c, k)?;
    let (pose, v, w) = motion.at(t);
    let p = pose * (g.location + g.normal * offset);
    let r = p - pose.translation.vector;
    Some((p, v + w.cross(&r.coords)))
}

/// Offsets along the normal of the touching tip centre and of the stand-off point [m].
fn offsets(finger: &Finger, settings: &SimSettings) -> (f64, f64) {
    (
        finger.tip_radius - settings.press_m,
        finger.tip_radius + settings.standoff_m,
    )
}

/// A path from `a` to `b` that first rises above the object (at its desired pose of time t)
/// when the straight segment would pass near it.
fn safe_path(
    a: Point3<f64>,
    b: Point3<f64>,
    motion: &DesiredMotion,
    t: f64,
    plan: &ContactPlan,
) -> Vec<Point3<f64>> {
    let (pose, _, _) = motion.at(t);
    let half = Vector3::from(plan.object.size) / 2.0;
    let clearance = half.norm() + 0.03;
    let centre = pose.translation.vector;
    // Distance from the centre to the segment.
    let ab = b - a;
    let s = ((centre - a.coords).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    let closest = a + ab * s;
    if (closest.coords - centre).norm() >= clearance {
        return vec![a, b];
    }
    let z = a.z.max(b.z).max(centre.z + clearance);
    vec![a, Point3::new(a.x, a.y, z), Point3::new(b.x, b.y, z), b]
}

/// Builds finger c's phases from its blocks of constant region.
fn schedule(
    plan: &ContactPlan,
    motion: &DesiredMotion,
    finger: &Finger,
    c: usize,
    settings: &SimSettings,
) -> FingerSchedule {
    let dt = plan.dt;
    let n = plan.steps.len();
    let t_end = motion.duration();
    let home = finger.tip(&finger.clamp(&IkSettings::default().default_posture));
    // Blocks of constant region.
    let mut blocks: Vec<(usize, usize, usize)> = Vec::new(); // (region, first, last)
    for k in 0..n {
        let r = plan.steps[k].fingers[c].region;
        match blocks.last_mut() {
            Some(b) if b.0 == r => b.2 = k,
            _ => blocks.push((r, k, k)),
        }
    }
    let t0 = -settings.settle_s;
    let (touch, away) = offsets(finger, settings);
    let mut phases = Vec::new();
    let contacts: Vec<&(usize, usize, usize)> = blocks.iter().filter(|b| b.0 != 0).collect();
    let start = match contacts.first() {
        Some(b) if b.1 == 0 => face_point(plan, motion, c, 0, 0.0, away).map_or(home, |x| x.0),
        _ => home,
    };
    let (mut cur, mut cur_t) = (start, t0);
    for &&(_, first, last) in &contacts {
        let ta = first as f64 * dt;
        let tb = (last + 1) as f64 * dt;
        let s_a = face_point(plan, motion, c, first, ta, away).map_or(cur, |x| x.0);
        let approach_start = (ta - settings.approach_s).max(cur_t);
        if approach_start > cur_t {
            phases.push((
                cur_t,
                approach_start,
                Phase::Move(safe_path(cur, s_a, motion, ta, plan)),
            ));
            cur = s_a;
        }
        let c_a = face_point(plan, motion, c, first, ta, touch).map_or(cur, |x| x.0);
        phases.push((approach_start, ta, Phase::Move(vec![cur, c_a])));
        phases.push((ta, tb.min(t_end), Phase::Contact { first, last }));
        cur_t = tb;
        cur = face_point(plan, motion, c, last, tb, touch).map_or(cur, |x| x.0);
        if tb < t_end {
            let s_b = face_point(plan, motion, c, last, tb, away).map_or(cur, |x| x.0);
            let t_r = (tb + settings.retreat_s).min(t_end);
            phases.push((tb, t_r, Phase::Move(vec![cur, s_b])));
            cur = s_b;
            cur_t = t_r;
        }
    }
    phases.push((cur_t, f64::INFINITY, Phase::Hold(cur)));
    FingerSchedule { phases, start }
}

/// A point along a polyline at fraction s ∈ [0, 1] of its length.
fn along(path: &[Point3<f64>], s: f64) -> Point3<f64> {
    let lengths: Vec<f64> = path.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let total: f64 = lengths.iter().sum();
    if total < 1e-12 {
        return path[0];
    }
    let mut d = s.clamp(0.0, 1.0) * total;
    for (w, l) in path.windows(2).zip(&lengths) {
        if d <= *l {
            return w[0] + (w[1] - w[0]) * (d / l.max(1e-12));
        }
        d -= l;
    }
    *path.last().expect("non-empty path")
}

impl FingerSchedule {
    /// The reference at time t.
    fn reference(
        &self,
        plan: &ContactPlan,
        motion: &DesiredMotion,
        finger: &Finger,
        c: usize,
        t: f64,
        settings: &SimSettings,
    ) -> TipReference {
        let still = |p: Point3<f64>| TipReference {
            position: p,
            velocity: Vector3::zeros(),
            force: Vector3::zeros(),
        };
        let Some((a, b, phase)) = self.phases.iter().find(|(a, b, _)| t >= *a && t < *b) else {
            return still(self.start);
        };
        match phase {
            Phase::Hold(p) => still(*p),
            Phase::Move(path) => {
                let dur = (b - a).max(1e-9);
                let (s, ds, _) = crate::motion::min_jerk((t - a) / dur);
                let p = along(path, s);
                let eps = 1e-4;
                let ahead = along(path, (s + eps).min(1.0));
                let dir = if (ahead - p).norm() > 0.0 {
                    (ahead - p) / eps
                } else {
                    Vector3::zeros()
                };
                TipReference {
                    position: p,
                    velocity: dir * ds / dur,
                    force: Vector3::zeros(),
                }
            }
            Phase::Contact { first, last } => {
                let dt = plan.dt;
                let k = ((t / dt).floor() as usize).clamp(*first, *last);
                let (touch, _) = offsets(finger, settings);
                let (p, v) = face_point(plan, motion, c, k, t, touch)
                    .unwrap_or((self.start, Vector3::zeros()));
                let f0 = Vector3::from(plan.steps[k].fingers[c].force_world);
                let f1 = if k < *last {
                    Vector3::from(plan.steps[k + 1].fingers[c].force_world)
                } else {
                    f0
                };
                let a = (t / dt - k as f64).clamp(0.0, 1.0);
                TipReference {
                    position: p,
                    velocity: v,
                    force: f0.lerp(&f1, a),
                }
            }
        }
    }
}
