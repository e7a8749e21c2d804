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
use super::{ContactBody, ObjectState, SimContact, SimSettings, Simulator};
use crate::dynamics::PoseError;
use crate::plan::plan_file::{ContactPlan, PlanDesired};
use crate::plan::roll::{RolledContact, restore_torque};
use crate::world::{Finger, IkSettings, JointAngles};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::time::Instant;

/// Samples handed to observers: every 10 ms.
const SAMPLE_PERIOD: f64 = 0.01;

/// A simulation step ending this close before a plan step's time counts as reaching it [s].
const PLAN_STEP_SLACK_S: f64 = 1e-9;

/// How far beyond the object's bounding sphere a finger passes when it moves between faces
/// [m].
const PATH_CLEARANCE_M: f64 = 0.03;

/// Step in path fraction over which a move's direction is taken.
const DIRECTION_STEP: f64 = 1e-4;

/// What [`execute`] runs: a plan on a scene's fingers, with its settings and error weight.
#[derive(Debug, Clone, Copy)]
pub struct ExecutionInputs<'a> {
    /// The plan to execute open-loop.
    pub plan: &'a ContactPlan,
    /// The scene's fingers, in the simulator's order.
    pub fingers: &'a [Finger],
    /// The `[sim]` settings.
    pub settings: &'a SimSettings,
    /// Weight β of the angle in the pose distance D = ‖Δp‖ + β·angle [m/rad]; the caller
    /// passes the planner's, so executions and plans are scored alike.
    pub beta: f64,
}

/// A plan step's desired object pose and velocities.
pub fn desired_state(desired: &PlanDesired) -> ObjectState {
    let q = desired.quaternion_wxyz;
    ObjectState {
        pose: Isometry3::from_parts(
            Translation3::from(Vector3::from(desired.position)),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
        ),
        velocity: Vector3::from(desired.velocity),
        angular_velocity: Vector3::from(desired.angular_velocity),
    }
}

/// The plan's desired object motion, interpolated between its steps.
#[derive(Debug, Clone)]
pub struct DesiredMotion {
    dt: f64,
    steps: Vec<ObjectState>,
}

impl DesiredMotion {
    /// From the plan's steps.
    pub fn of(plan: &ContactPlan) -> Self {
        Self {
            dt: plan.dt,
            steps: plan
                .steps
                .iter()
                .map(|s| desired_state(&s.desired))
                .collect(),
        }
    }

    /// Duration of the plan [s]: T·Δt.
    pub fn duration(&self) -> f64 {
        self.steps.len() as f64 * self.dt
    }

    /// The desired pose and velocities at time t (clamped to the plan), interpolating
    /// linearly between steps (rotation by slerp).
    pub fn at(&self, t: f64) -> ObjectState {
        let last = self.steps.len() - 1;
        let x = (t / self.dt).clamp(0.0, last as f64);
        let k = (x.floor() as usize).min(last);
        let k1 = (k + 1).min(last);
        let a = x - k as f64;
        let (s0, s1) = (&self.steps[k], &self.steps[k1]);
        let pos = s0
            .pose
            .translation
            .vector
            .lerp(&s1.pose.translation.vector, a);
        let rot = s0.pose.rotation.slerp(&s1.pose.rotation, a);
        ObjectState {
            pose: Isometry3::from_parts(Translation3::from(pos), rot),
            velocity: s0.velocity.lerp(&s1.velocity, a),
            angular_velocity: s0.angular_velocity.lerp(&s1.angular_velocity, a),
        }
    }

    /// The final desired pose.
    pub fn final_pose(&self) -> Isometry3<f64> {
        self.steps.last().expect("a plan has steps").pose
    }
}

/// What every finger's reference is computed from: the plan, its desired motion, the settings.
struct Context<'a> {
    plan: &'a ContactPlan,
    motion: DesiredMotion,
    settings: &'a SimSettings,
    /// Each step's finger forces, world frame [N]: the plan's, with the internal pair that
    /// restores their torque at the rolled contact points (`plan::roll`).
    forces: Vec<Vec<Vector3<f64>>>,
}

/// Every step's finger forces of `plan`, the torque they had at the planned points restored
/// at the rolled ones where the plan has rolls and two fingers touch.
fn commanded_forces(plan: &ContactPlan) -> Vec<Vec<Vector3<f64>>> {
    plan.steps
        .iter()
        .map(|step| {
            let rot = desired_state(&step.desired).pose.rotation;
            let mut forces: Vec<Vector3<f64>> = step
                .fingers
                .iter()
                .map(|f| Vector3::from(f.force_world))
                .collect();
            let touching: Vec<(usize, RolledContact)> = step
                .fingers
                .iter()
                .enumerate()
                .filter_map(|(c, f)| {
                    let planned = Vector3::from(f.location_object?);
                    let roll = Vector3::from(f.roll_object.unwrap_or_default());
                    Some((
                        c,
                        RolledContact {
                            planned: rot * planned,
                            rolled: rot * (planned + roll),
                            force: forces[c],
                        },
                    ))
                })
                .collect();
            let mut contacts: Vec<RolledContact> = touching.iter().map(|(_, r)| *r).collect();
            restore_torque(&mut contacts);
            for ((c, _), r) in touching.iter().zip(&contacts) {
                forces[*c] = r.force;
            }
            forces
        })
        .collect()
}

/// A point on the desired motion and its velocity.
#[derive(Debug, Clone, Copy)]
struct FacePoint {
    /// World frame [m].
    position: Point3<f64>,
    /// [m/s].
    velocity: Vector3<f64>,
}

/// What the executor needs to know of a finger's contact at a step.
struct ContactGeometry {
    /// Contact point, object frame.
    location: Point3<f64>,
    /// Outward normal, object frame.
    normal: Vector3<f64>,
}

/// Finger c's contact at step k: its planned location, rolled where the plan has a roll.
fn contact_geometry(plan: &ContactPlan, c: usize, k: usize) -> Option<ContactGeometry> {
    let f = &plan.steps[k].fingers[c];
    let region = plan.regions.get(f.region.checked_sub(1)?)?;
    let roll = Vector3::from(f.roll_object.unwrap_or_default());
    Some(ContactGeometry {
        location: Point3::from(f.location_object?) + roll,
        normal: Vector3::from(region.normal),
    })
}

impl Context<'_> {
    /// The point `offset` out along the face normal from finger c's planned contact at plan
    /// step k, at the desired object pose of time t, and that point's velocity. With offset =
    /// tip radius it is where the tip centre touches; with more, the stand-off point.
    fn face_point(&self, c: usize, k: usize, t: f64, offset: f64) -> Option<FacePoint> {
        let g = contact_geometry(self.plan, c, k)?;
        let desired = self.motion.at(t);
        let pose = desired.pose;
        let p = pose * (g.location + g.normal * offset);
        let r = p - pose.translation.vector;
        Some(FacePoint {
            position: p,
            velocity: desired.velocity + desired.angular_velocity.cross(&r.coords),
        })
    }

    /// [`Self::face_point`] of step k of a contact that lasts to step `last`, its location
    /// moving on the object from step k's to step k + 1's over the step (rolling tips move
    /// it: see `plan::roll`), and the velocity with that motion.
    fn contact_point(
        &self,
        c: usize,
        [k, last]: [usize; 2],
        t: f64,
        offset: f64,
    ) -> Option<FacePoint> {
        let at_k = self.face_point(c, k, t, offset)?;
        let (Some(g0), Some(g1)) = (
            contact_geometry(self.plan, c, k),
            contact_geometry(self.plan, c, (k + 1).min(last)),
        ) else {
            return Some(at_k);
        };
        let dt = self.plan.dt;
        let a = (t / dt - k as f64).clamp(0.0, 1.0);
        let rotation = self.motion.at(t).pose.rotation;
        let shift = g1.location - g0.location;
        Some(FacePoint {
            position: at_k.position + rotation * shift * a,
            velocity: at_k.velocity + rotation * shift / dt,
        })
    }

    /// A path from `a` to `b` that first rises above the object (at its desired pose of time
    /// t) when the straight segment would pass near it.
    fn safe_path(&self, a: Point3<f64>, b: Point3<f64>, t: f64) -> Vec<Point3<f64>> {
        let pose = self.motion.at(t).pose;
        let half = Vector3::from(self.plan.object.size) / 2.0;
        let clearance = half.norm() + PATH_CLEARANCE_M;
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
}

/// Offsets along a face normal [m] of a finger's tip centre.
#[derive(Debug, Clone, Copy)]
struct Offsets {
    /// While touching: the tip radius less `press_m`.
    touch: f64,
    /// At the stand-off point: the tip radius plus `standoff_m`.
    standoff: f64,
}

impl Offsets {
    fn of(finger: &Finger, settings: &SimSettings) -> Self {
        Self {
            touch: finger.tip_radius - settings.press_m,
            standoff: finger.tip_radius + settings.standoff_m,
        }
    }
}

/// Plan steps `first..=last`, over which a finger stays on one region (0: none).
#[derive(Debug, Clone, Copy)]
struct RegionBlock {
    region: usize,
    first: usize,
    last: usize,
}

/// Finger c's blocks of constant region, in time order.
fn region_blocks(plan: &ContactPlan, c: usize) -> Vec<RegionBlock> {
    let mut blocks: Vec<RegionBlock> = Vec::new();
    for (k, step) in plan.steps.iter().enumerate() {
        let region = step.fingers[c].region;
        match blocks.last_mut() {
            Some(b) if b.region == region => b.last = k,
            _ => blocks.push(RegionBlock {
                region,
                first: k,
                last: k,
            }),
        }
    }
    blocks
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

/// A phase and the times it runs over, `start..end` [s].
#[derive(Debug, Clone)]
struct TimedPhase {
    start: f64,
    end: f64,
    phase: Phase,
}

/// A finger's reference over time: phases with their start times.
#[derive(Debug, Clone)]
struct FingerSchedule {
    /// The finger's index.
    c: usize,
    /// Its tip centre's offset along the normal while touching [m].
    touch: f64,
    phases: Vec<TimedPhase>,
    start: Point3<f64>,
}

/// Builds a schedule phase by phase, following where the finger is and from when.
struct ScheduleBuilder<'a, 'c> {
    ctx: &'a Context<'c>,
    c: usize,
    offsets: Offsets,
    phases: Vec<TimedPhase>,
    /// Where the finger's reference is at the end of the phases so far.
    at: Point3<f64>,
    /// When the phases so far end [s].
    at_t: f64,
}

impl ScheduleBuilder<'_, '_> {
    fn push(&mut self, start: f64, end: f64, phase: Phase) {
        self.phases.push(TimedPhase { start, end, phase });
    }

    /// The face point of plan step k at time t, or where the finger is when it has none.
    fn face_or_here(&self, k: usize, t: f64, offset: f64) -> Point3<f64> {
        self.ctx
            .face_point(self.c, k, t, offset)
            .map_or(self.at, |x| x.position)
    }

    /// Approach, contact and (unless the plan ends) retreat for one block of contact.
    fn contact(&mut self, block: &RegionBlock) {
        let dt = self.ctx.plan.dt;
        let t_end = self.ctx.motion.duration();
        let ta = block.first as f64 * dt;
        let tb = (block.last + 1) as f64 * dt;
        self.approach(block.first, ta);
        self.push(
            ta,
            tb.min(t_end),
            Phase::Contact {
                first: block.first,
                last: block.last,
            },
        );
        self.at_t = tb;
        self.at = self.face_or_here(block.last, tb, self.offsets.touch);
        if tb < t_end {
            self.retreat(block.last, tb, t_end);
        }
    }

    /// To the stand-off point of plan step `first` (over the object if need be), then onto
    /// the face over `approach_s`, arriving at `ta`.
    fn approach(&mut self, first: usize, ta: f64) {
        let standoff = self.face_or_here(first, ta, self.offsets.standoff);
        let approach_start = (ta - self.ctx.settings.approach_s).max(self.at_t);
        if approach_start > self.at_t {
            let path = self.ctx.safe_path(self.at, standoff, ta);
            self.push(self.at_t, approach_start, Phase::Move(path));
            self.at = standoff;
        }
        let touch = self.face_or_here(first, ta, self.offsets.touch);
        self.push(approach_start, ta, Phase::Move(vec![self.at, touch]));
    }

    /// Back to the stand-off point of plan step `last` over `retreat_s` from `tb`.
    fn retreat(&mut self, last: usize, tb: f64, t_end: f64) {
        let standoff = self.face_or_here(last, tb, self.offsets.standoff);
        let t_r = (tb + self.ctx.settings.retreat_s).min(t_end);
        self.push(tb, t_r, Phase::Move(vec![self.at, standoff]));
        self.at = standoff;
        self.at_t = t_r;
    }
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

/// The reference at time t of a minimum-jerk move along `path` over `start..end`.
fn move_reference(path: &[Point3<f64>], start: f64, end: f64, t: f64) -> TipReference {
    let dur = (end - start).max(1e-9);
    let crate::motion::Phase { s, ds, .. } = crate::motion::min_jerk((t - start) / dur);
    let p = along(path, s);
    let ahead = along(path, (s + DIRECTION_STEP).min(1.0));
    let dir = if (ahead - p).norm() > 0.0 {
        (ahead - p) / DIRECTION_STEP
    } else {
        Vector3::zeros()
    };
    TipReference {
        position: p,
        velocity: dir * ds / dur,
        force: Vector3::zeros(),
    }
}

impl FingerSchedule {
    /// Finger c's phases, built from its blocks of constant region.
    fn new(ctx: &Context, finger: &Finger, c: usize) -> Self {
        let home = finger.tip(&finger.clamp(&IkSettings::default().default_posture));
        let offsets = Offsets::of(finger, ctx.settings);
        let contacts: Vec<RegionBlock> = region_blocks(ctx.plan, c)
            .into_iter()
            .filter(|b| b.region != 0)
            .collect();
        let start = match contacts.first() {
            Some(b) if b.first == 0 => ctx
                .face_point(c, 0, 0.0, offsets.standoff)
                .map_or(home, |x| x.position),
            _ => home,
        };
        let mut builder = ScheduleBuilder {
            ctx,
            c,
            offsets,
            phases: Vec::new(),
            at: start,
            at_t: -ctx.settings.settle_s,
        };
        for block in &contacts {
            builder.contact(block);
        }
        builder.push(builder.at_t, f64::INFINITY, Phase::Hold(builder.at));
        Self {
            c,
            touch: offsets.touch,
            phases: builder.phases,
            start,
        }
    }

    /// Whether the plan has this finger touching the object at time t.
    fn touching(&self, t: f64) -> bool {
        self.phases
            .iter()
            .any(|p| t >= p.start && t < p.end && matches!(p.phase, Phase::Contact { .. }))
    }

    /// The reference at time t.
    fn reference(&self, ctx: &Context, t: f64) -> TipReference {
        let Some(timed) = self.phases.iter().find(|p| t >= p.start && t < p.end) else {
            return TipReference::still(self.start);
        };
        match &timed.phase {
            Phase::Hold(p) => TipReference::still(*p),
            Phase::Move(path) => move_reference(path, timed.start, timed.end, t),
            Phase::Contact { first, last } => self.contact_reference(ctx, *first, *last, t),
        }
    }

    /// The reference at time t while tracking the planned contact of steps `first..=last`:
    /// the touching face point and the planned force, interpolated between steps.
    fn contact_reference(&self, ctx: &Context, first: usize, last: usize, t: f64) -> TipReference {
        let (plan, c) = (ctx.plan, self.c);
        let dt = plan.dt;
        let k = ((t / dt).floor() as usize).clamp(first, last);
        let point = ctx
            .contact_point(c, [k, last], t, self.touch)
            .unwrap_or(FacePoint {
                position: self.start,
                velocity: Vector3::zeros(),
            });
        let f0 = ctx.forces[k][c];
        let f1 = if k < last { ctx.forces[k + 1][c] } else { f0 };
        let a = (t / dt - k as f64).clamp(0.0, 1.0);
        TipReference {
            position: point.position,
            velocity: point.velocity,
            force: f0.lerp(&f1, a),
        }
    }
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

/// The pose error of an execution at one plan step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSample {
    /// Time from the plan's start [s].
    pub t_s: f64,
    /// Position error [cm].
    pub cm: f64,
    /// Angle error [deg].
    pub deg: f64,
}

/// Serialised as the array `[t_s, cm, deg]`: one short row per plan step.
impl Serialize for ErrorSample {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        (self.t_s, self.cm, self.deg).serialize(serializer)
    }
}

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
    /// Pose error every plan step.
    pub error_over_time: Vec<ErrorSample>,
    /// RMS of the fingertip tracking error over the run [m].
    pub tracking_rms_m: f64,
    /// Largest fingertip tracking error [m].
    pub tracking_max_m: f64,
    /// The object ended more than `[sim] drop_m` below its desired height.
    pub dropped: bool,
    /// The object's up axis ended tilted more than `[sim] tipped_deg` from the goal's.
    pub tipped: bool,
    /// The angle between the object's final up axis and the goal's [deg].
    pub tilt_deg: f64,
    /// How much of the way from the start pose to the goal the object went, in D:
    /// 1 − D(final, goal) / D(start, goal) (1 when the goal is the start; below 0 when it ended
    /// farther from the goal than it began).
    pub progress: f64,
    /// Share of the looks at fingers the plan has touching the object (every 10 steps) where
    /// the finger did not touch it.
    pub contact_lost: f64,
    /// Share of those looks where a joint torque was at its effort limit.
    pub saturated: f64,
    /// Largest distance between a touching tip and its planned contact point, both in the
    /// object's frame [m] (a finger that slid over or off the object).
    pub contact_drift_m: f64,
    /// Simulation steps run.
    pub sim_steps: usize,
    /// Simulated time [s] (settling included).
    pub sim_time_s: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
    /// Simulated time per wall time.
    pub realtime_factor: f64,
}

/// The simulation steps of an execution: from −`settle_s` to the plan's end.
struct Clock {
    /// Time of the first step [s].
    t0: f64,
    /// The simulator's step [s].
    dt: f64,
    /// Steps to run.
    steps: usize,
    /// Observers see every this many steps (and the last).
    sample_every: usize,
}

impl Clock {
    fn new(settings: &SimSettings, dt: f64, duration: f64) -> Self {
        let t0 = -settings.settle_s;
        Self {
            t0,
            dt,
            steps: ((duration - t0) / dt).round() as usize,
            sample_every: ((SAMPLE_PERIOD / dt).round() as usize).max(1),
        }
    }

    /// Time at the start of step i [s].
    fn time(&self, i: usize) -> f64 {
        self.t0 + i as f64 * self.dt
    }

    /// Observers see step i.
    fn samples(&self, i: usize) -> bool {
        i.is_multiple_of(self.sample_every) || i + 1 == self.steps
    }
}

/// Fingertip tracking error from the plan's start on.
#[derive(Debug, Default)]
struct Tracking {
    sum_sq: f64,
    n: usize,
    max: f64,
}

impl Tracking {
    fn add(&mut self, e: f64) {
        self.sum_sq += e * e;
        self.n += 1;
        self.max = self.max.max(e);
    }

    /// RMS error [m] (0 before any sample).
    fn rms(&self) -> f64 {
        if self.n > 0 {
            (self.sum_sq / self.n as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// The executor's state between simulation steps.
struct Executor<'a> {
    ctx: Context<'a>,
    fingers: &'a [Finger],
    beta: f64,
    schedules: Vec<FingerSchedule>,
    /// Each finger at the last control step.
    samples: Vec<FingerSample>,
    /// Each finger's joint torques for the next step [N·m].
    torques: Vec<Vector3<f64>>,
    tracking: Tracking,
    contacts: ContactWatch,
    error_over_time: Vec<ErrorSample>,
    /// The next plan step whose error is due.
    next_plan_step: usize,
}

/// Sim steps between two looks at how the planned contacts are going.
const WATCH_EVERY: usize = 10;

/// How the planned contacts went, looked at every [`WATCH_EVERY`] steps of each finger whose
/// plan has it touching the object.
#[derive(Debug, Default)]
struct ContactWatch {
    /// Looks taken.
    looks: usize,
    /// Looks where the finger did not touch the object.
    missing: usize,
    /// Looks where a joint torque was at its effort limit.
    saturated: usize,
    /// Largest distance between the tip and its planned contact point, both in the object's
    /// frame (the planned one at the desired pose, the tip at the simulated pose) [m].
    drift_max: f64,
}

impl ContactWatch {
    fn share(&self, n: usize) -> f64 {
        n as f64 / self.looks.max(1) as f64
    }
}

impl<'a> Executor<'a> {
    fn new(inputs: &ExecutionInputs<'a>) -> Self {
        let ctx = Context {
            plan: inputs.plan,
            motion: DesiredMotion::of(inputs.plan),
            settings: inputs.settings,
            forces: commanded_forces(inputs.plan),
        };
        let fingers = inputs.fingers;
        let schedules = (0..fingers.len())
            .map(|c| FingerSchedule::new(&ctx, &fingers[c], c))
            .collect();
        let idle = FingerSample {
            reference: TipReference::still(Point3::origin()),
            q: JointAngles::zeros(),
            tip: Point3::origin(),
        };
        Self {
            ctx,
            fingers,
            beta: inputs.beta,
            schedules,
            samples: vec![idle; fingers.len()],
            torques: vec![Vector3::zeros(); fingers.len()],
            tracking: Tracking::default(),
            contacts: ContactWatch::default(),
            error_over_time: Vec::new(),
            next_plan_step: 0,
        }
    }

    /// Puts the object at the plan's start pose and each finger, by IK, at its schedule's
    /// starting point.
    fn reset(&self, sim: &mut dyn Simulator) {
        let ik = IkSettings::default();
        let q0: Vec<JointAngles> = self
            .fingers
            .iter()
            .zip(&self.schedules)
            .map(|(f, s)| f.ik(&s.start, None, &ik).q)
            .collect();
        sim.reset(&self.ctx.motion.at(0.0).pose, &q0);
    }

    /// Each finger's reference and impedance torques at time t; tracking errors from t = 0.
    fn control(&mut self, sim: &dyn Simulator, t: f64) {
        let gains = &self.ctx.settings.impedance;
        for (c, finger) in self.fingers.iter().enumerate() {
            let js = sim.finger(c);
            let reference = self.schedules[c].reference(&self.ctx, t);
            self.torques[c] = impedance::torques(finger, gains, &js.q, &js.qd, &reference);
            let tip = finger.tip(&js.q);
            let e = (reference.position - tip).norm();
            if t >= 0.0 {
                self.tracking.add(e);
            }
            self.samples[c] = FingerSample {
                reference,
                q: js.q,
                tip,
            };
        }
    }

    /// Looks at each finger the plan has touching the object at time t: in contact, at its
    /// effort limits, how far from its planned point on the object.
    fn watch(&mut self, sim: &dyn Simulator, t: f64) {
        let touching: Vec<usize> = (0..self.fingers.len())
            .filter(|&c| self.schedules[c].touching(t))
            .collect();
        if touching.is_empty() {
            return;
        }
        let contacts = sim.contacts();
        let (actual, desired) = (sim.object().pose, self.ctx.motion.at(t).pose);
        for c in touching {
            let w = &mut self.contacts;
            w.looks += 1;
            let touches = contacts.iter().any(|k| k.with == ContactBody::Finger(c));
            w.missing += !touches as usize;
            let limits = self.fingers[c].effort_limits();
            w.saturated += (0..3).any(|i| self.torques[c][i].abs() >= limits[i]) as usize;
            let sample = &self.samples[c];
            let planned = desired.inverse_transform_point(&sample.reference.position);
            let tip = actual.inverse_transform_point(&sample.tip);
            w.drift_max = w.drift_max.max((planned - tip).norm());
        }
    }

    /// The pose error at time t, if a plan step is due.
    fn record_plan_step(&mut self, sim: &dyn Simulator, t: f64) {
        let plan = self.ctx.plan;
        let due = self.next_plan_step as f64 * plan.dt - PLAN_STEP_SLACK_S;
        if t >= due && self.next_plan_step < plan.steps.len() {
            let desired = self.ctx.motion.at(t).pose;
            let err = PoseError::between(&sim.object().pose, &desired, self.beta);
            self.error_over_time.push(ErrorSample {
                t_s: t,
                cm: err.cm(),
                deg: err.deg(),
            });
            self.next_plan_step += 1;
        }
    }

    /// Hands the state at time t to the observer.
    fn observe(&self, sim: &dyn Simulator, observer: &mut dyn ExecutionObserver, t: f64) {
        let object = sim.object();
        let desired = self.ctx.motion.at(t).pose;
        let contacts = sim.contacts();
        observer.sample(&ExecSample {
            t,
            object,
            desired,
            fingers: &self.samples,
            contacts: &contacts,
            error: PoseError::between(&object.pose, &desired, self.beta),
        });
    }

    /// The execution's result once the clock has run out.
    fn finish(self, sim: &dyn Simulator, clock: &Clock, started: Instant) -> Execution {
        let settings = self.ctx.settings;
        let final_pose = sim.object().pose;
        let goal = self.ctx.motion.final_pose();
        let final_error = PoseError::between(&final_pose, &goal, self.beta);
        let up = |pose: &nalgebra::Isometry3<f64>| pose.rotation * nalgebra::Vector3::z();
        let tilt_deg = up(&final_pose).angle(&up(&goal)).to_degrees();
        let start = self.ctx.motion.at(0.0).pose;
        let to_go = PoseError::between(&start, &goal, self.beta).distance;
        let progress = match to_go > 1e-9 {
            true => 1.0 - final_error.distance / to_go,
            false => 1.0,
        };
        let wall = started.elapsed().as_secs_f64();
        let sim_time = clock.steps as f64 * clock.dt;
        Execution {
            backend: sim.name().to_string(),
            error_cm: final_error.cm(),
            error_deg: final_error.deg(),
            final_error,
            error_over_time: self.error_over_time,
            tracking_rms_m: self.tracking.rms(),
            tracking_max_m: self.tracking.max,
            dropped: final_pose.translation.vector.z < goal.translation.vector.z - settings.drop_m,
            tipped: tilt_deg > settings.tipped_deg,
            tilt_deg,
            progress,
            contact_lost: self.contacts.share(self.contacts.missing),
            saturated: self.contacts.share(self.contacts.saturated),
            contact_drift_m: self.contacts.drift_max,
            sim_steps: clock.steps,
            sim_time_s: sim_time,
            wall_time_s: wall,
            realtime_factor: sim_time / wall.max(1e-9),
        }
    }
}

/// Executes a plan open-loop on `sim`: settle, then step through the plan under impedance
/// control, recording the pose error every plan step and sampling for `observer`.
pub fn execute(
    inputs: &ExecutionInputs,
    sim: &mut dyn Simulator,
    observer: &mut dyn ExecutionObserver,
) -> Execution {
    let started = Instant::now();
    let mut run = Executor::new(inputs);
    run.reset(sim);
    let clock = Clock::new(inputs.settings, sim.dt(), run.ctx.motion.duration());
    for i in 0..clock.steps {
        let t = clock.time(i);
        run.control(sim, t);
        sim.set_joint_torques(&run.torques);
        sim.step();
        let t_after = t + clock.dt;
        run.record_plan_step(sim, t_after);
        if i % WATCH_EVERY == 0 {
            run.watch(sim, t_after);
        }
        if clock.samples(i) {
            run.observe(sim, observer, t_after);
        }
    }
    run.finish(sim, &clock, started)
}
