//! Rerun recordings (`.rrd`): static scene geometry once, the plan on a `plan_step` timeline,
//! and an execution on a `sim_time` timeline (object, desired ghost, finger links and tips,
//! planned contact points and force arrows, actual contact points with their normal forces, pose
//! error scalars).

mod archetypes;
mod ipc;
mod rrd;

use crate::plan::plan_file::{ContactPlan, PlanStep};
use crate::sim::execute::{ExecSample, ExecutionObserver, FingerSample, desired_state};
use crate::task::Task;
use crate::world::Finger;
use archetypes::{arrows, cuboid, points, rgb, rgba, scalar, strips};
use nalgebra::{Isometry3, Point3, Vector3};
use rrd::{Component, RrdWriter, Time};
use std::path::{Path, PathBuf};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("{file}: cannot write the recording: {source}")]
    Open {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Writing failed part way.
    #[error("{file}: recording failed: {source}")]
    Write {
        /// The file.
        file: PathBuf,
        /// The first error.
        source: std::io::Error,
    },
    /// The finished recording could not be moved into place.
    #[error("{file}: cannot write the recording: {source}")]
    Publish {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Force arrows are drawn this long per newton [m/N].
const ARROW_SCALE: f64 = 0.01;

fn p3(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A force as an arrow vector.
fn arrow(force: &[f64; 3]) -> [f32; 3] {
    v3(&(Vector3::from(*force) * ARROW_SCALE))
}

/// A pose as a rerun transform.
fn transform(pose: &Isometry3<f64>) -> Vec<Component> {
    let q = pose.rotation;
    archetypes::transform(
        v3(&pose.translation.vector),
        [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
    )
}

/// Planned contact and ground force arrows.
const PLAN_RED: u32 = rgb(255, 60, 60);
const GROUND_GREEN: u32 = rgb(80, 200, 80);
/// Simulated contacts and their normal forces.
const YELLOW: u32 = rgb(255, 255, 0);

/// A recording being written to an `.rrd` file.
pub struct Recorder {
    rrd: RrdWriter,
    /// The recording's file, in place once [`Recorder::finish`] succeeded.
    file: PathBuf,
    /// Where the stream writes until then.
    temp: PathBuf,
    /// The first write error; reported by [`Recorder::finish`].
    error: Option<std::io::Error>,
    fingers: Vec<Finger>,
    plan: Option<ContactPlan>,
    /// The time of the rows being logged (`None`: static).
    time: Option<Time>,
}

impl Recorder {
    /// Opens a recording to become `path` and logs the static scene of `task` (ground, object
    /// and ghost geometry, finger bases). The stream goes to a temporary file beside `path`
    /// that [`Recorder::finish`] renames, so `path` never holds a cut-off recording.
    pub fn create(path: &Path, task: &Task) -> Result<Self, RecordError> {
        let temp = crate::atomic::temp_beside(path);
        let rrd = RrdWriter::create(&temp, "dexplan").map_err(|source| RecordError::Open {
            file: path.to_path_buf(),
            source,
        })?;
        let mut r = Self {
            rrd,
            file: path.to_path_buf(),
            temp,
            error: None,
            fingers: task.fingers.clone(),
            plan: None,
            time: None,
        };
        r.scene(task);
        Ok(r)
    }

    /// Logs `components` of `entity` at the current time; keeps the first error.
    fn log(&mut self, entity: &str, components: Vec<Component>) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.rrd.log(entity, self.time, components) {
            self.error = Some(e);
        }
    }

    /// The static scene: axes, ground, object and ghost boxes, finger bases, start pose.
    fn scene(&mut self, task: &Task) {
        let h = task.object.half_extents();
        let half = [h.x as f32, h.y as f32, h.z as f32];
        let g = task.ground.height as f32;
        self.log("world", archetypes::right_hand_z_up());
        let ground = cuboid(
            Some([0.0, 0.0, g - 0.002]),
            [0.4, 0.4, 0.002],
            rgb(120, 120, 120),
            false,
        );
        self.log("world/ground", ground);
        let object = cuboid(None, half, rgb(230, 140, 40), true);
        self.log("world/object/box", object);
        let ghost = cuboid(None, half, rgba(60, 160, 255, 90), false);
        self.log("world/desired/box", ghost);
        let bases: Vec<[f32; 3]> = task
            .fingers
            .iter()
            .map(|f| v3(&f.base.translation.vector))
            .collect();
        self.log("world/finger_bases", points(bases, 0.01, None));
        self.log("world/object", transform(&task.start));
    }

    /// Logs a plan on the `plan_step` timeline: desired pose, planned contact points and
    /// force arrows, ground forces; and keeps it to draw planned contacts during execution.
    pub fn plan(&mut self, plan: &ContactPlan) {
        for (k, step) in plan.steps.iter().enumerate() {
            self.time = Some(Time::Sequence("plan_step", k as i64));
            self.plan_step(step);
        }
        self.plan = Some(plan.clone());
    }

    /// One plan step at the current `plan_step`.
    fn plan_step(&mut self, step: &PlanStep) {
        let pose = desired_state(&step.desired).pose;
        self.log("world/desired", transform(&pose));
        let (origins, vectors): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
            .fingers
            .iter()
            .filter_map(|f| {
                f.location_world
                    .map(|p| (p.map(|x| x as f32), arrow(&f.force_world)))
            })
            .unzip();
        self.log("world/plan/forces", arrows(vectors, origins, PLAN_RED));
        let (origins, vectors): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
            .ground
            .iter()
            .map(|g| (g.point_world.map(|x| x as f32), arrow(&g.force_world)))
            .unzip();
        self.log(
            "world/plan/ground_forces",
            arrows(vectors, origins, GROUND_GREEN),
        );
        self.log("plan/torque_residual", scalar(step.residual.torque));
    }

    /// Writes out and closes the recording and moves it into place.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        let write_error = |source| RecordError::Write {
            file: self.file.clone(),
            source,
        };
        if let Some(e) = self.error {
            return Err(write_error(e));
        }
        self.rrd.finish().map_err(write_error)?;
        crate::atomic::publish(&self.temp, &self.file).map_err(|source| RecordError::Publish {
            file: self.file.clone(),
            source,
        })?;
        Ok(self.file)
    }

    /// Finger c (entities numbered from 1): its links, tip and reference.
    fn finger(&mut self, c: usize, f: &FingerSample) {
        let finger = &self.fingers[c];
        let tip_radius = finger.tip_radius as f32;
        let pts = finger.points(&f.q);
        let strip: Vec<[f32; 3]> =
            std::iter::once(p3(&Point3::from(finger.base.translation.vector)))
                .chain(pts.joints.iter().map(p3))
                .chain(std::iter::once(p3(&pts.tip)))
                .collect();
        let name = |part: &str| format!("world/finger_{}/{part}", c + 1);
        self.log(&name("links"), strips(vec![strip], 0.006));
        self.log(&name("tip"), points(vec![p3(&f.tip)], tip_radius, None));
        let reference = points(vec![p3(&f.reference.position)], 0.003, None);
        self.log(&name("reference"), reference);
    }

    /// The planned contacts of the plan step at time `s.t`, drawn at the actual object pose
    /// with their planned forces.
    fn planned_contacts(&mut self, s: &ExecSample) {
        let Some(plan) = &self.plan else {
            return;
        };
        let k = ((s.t / plan.dt).floor().max(0.0) as usize).min(plan.steps.len() - 1);
        let (origins, vectors): (Vec<[f32; 3]>, Vec<[f32; 3]>) = plan.steps[k]
            .fingers
            .iter()
            .filter_map(|f| {
                f.location_object.map(|p| {
                    (
                        p3(&(s.object.pose * Point3::from(p))),
                        arrow(&f.force_world),
                    )
                })
            })
            .unzip();
        self.log("world/planned_contacts", arrows(vectors, origins, PLAN_RED));
    }
}

impl ExecutionObserver for Recorder {
    fn sample(&mut self, s: &ExecSample) {
        self.time = Some(Time::Seconds("sim_time", s.t));
        self.log("world/object", transform(&s.object.pose));
        self.log("world/desired", transform(&s.desired));
        for (c, f) in s.fingers.iter().enumerate() {
            self.finger(c, f);
        }
        self.planned_contacts(s);
        let actual: Vec<[f32; 3]> = s.contacts.iter().map(|c| p3(&c.point)).collect();
        let normals: Vec<[f32; 3]> = (s.contacts.iter())
            .map(|c| v3(&(c.force * ARROW_SCALE)))
            .collect();
        self.log(
            "world/actual_forces",
            arrows(normals, actual.clone(), YELLOW),
        );
        self.log("world/actual_contacts", points(actual, 0.004, Some(YELLOW)));
        self.log("error/position_cm", scalar(s.error.cm()));
        self.log("error/angle_deg", scalar(s.error.deg()));
    }
}
