//! Rerun recordings (`.rrd`): static scene geometry once, the plan on a `plan_step` timeline,
//! and an execution on a `sim_time` timeline (object, desired ghost, finger links and tips,
//! planned contact points and force arrows, actual contact points, pose error scalars).

use crate::plan::plan_file::{ContactPlan, PlanStep};
use crate::sim::execute::{ExecSample, ExecutionObserver, FingerSample, desired_state};
use crate::task::Task;
use crate::world::Finger;
use nalgebra::{Isometry3, Point3, Vector3};
use rerun::{RecordingStreamError, RecordingStreamResult, sink::SinkFlushError};
use std::path::{Path, PathBuf};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be opened.
    #[error("{file}: cannot write the recording: {error}")]
    Open {
        /// The file.
        file: PathBuf,
        /// The SDK's error.
        error: RecordingStreamError,
    },
    /// Logging failed part way.
    #[error("{file}: recording failed: {error}")]
    Log {
        /// The file.
        file: PathBuf,
        /// The SDK's first error.
        error: RecordingStreamError,
    },
    /// The file could not be flushed.
    #[error("{file}: recording failed: {error}")]
    Flush {
        /// The file.
        file: PathBuf,
        /// The SDK's error.
        error: SinkFlushError,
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

fn transform(pose: &Isometry3<f64>) -> rerun::Transform3D {
    let q = pose.rotation;
    rerun::Transform3D::from_translation_rotation(
        v3(&pose.translation.vector),
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

/// A recording being written to an `.rrd` file.
pub struct Recorder {
    rec: rerun::RecordingStream,
    /// The recording's file, in place once [`Recorder::finish`] succeeded.
    file: PathBuf,
    /// Where the stream writes until then.
    temp: PathBuf,
    /// The first logging error; reported by [`Recorder::finish`].
    error: Option<RecordingStreamError>,
    fingers: Vec<Finger>,
    plan: Option<ContactPlan>,
}

impl Recorder {
    /// Opens a recording to become `path` and logs the static scene of `task` (ground, object
    /// and ghost geometry, finger bases). The stream goes to a temporary file beside `path`
    /// that [`Recorder::finish`] renames, so `path` never holds a cut-off recording.
    pub fn create(path: &Path, task: &Task) -> Result<Self, RecordError> {
        let temp = crate::atomic::temp_beside(path);
        let rec = rerun::RecordingStreamBuilder::new("dexplan")
            .save(&temp)
            .map_err(|error| RecordError::Open {
                file: path.to_path_buf(),
                error,
            })?;
        let mut r = Self {
            rec,
            file: path.to_path_buf(),
            temp,
            error: None,
            fingers: task.fingers.clone(),
            plan: None,
        };
        r.scene(task);
        Ok(r)
    }

    /// Keeps the first error of a logging call.
    fn check(&mut self, result: RecordingStreamResult<()>) {
        if let Err(e) = result {
            self.error.get_or_insert(e);
        }
    }

    /// The static scene: axes, ground, object and ghost boxes, finger bases, start pose.
    fn scene(&mut self, task: &Task) {
        let h = task.object.half_extents();
        let half = [h.x as f32, h.y as f32, h.z as f32];
        let g = task.ground.height as f32;
        let res = self
            .rec
            .log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        self.check(res);
        let res = self.rec.log_static(
            "world/ground",
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[0.0, 0.0, g - 0.002]],
                [[0.4, 0.4, 0.002]],
            )
            .with_colors([rerun::Color::from_rgb(120, 120, 120)]),
        );
        self.check(res);
        let res = self.rec.log_static(
            "world/object/box",
            &rerun::Boxes3D::from_half_sizes([half])
                .with_colors([rerun::Color::from_rgb(230, 140, 40)])
                .with_fill_mode(rerun::FillMode::Solid),
        );
        self.check(res);
        let res = self.rec.log_static(
            "world/desired/box",
            &rerun::Boxes3D::from_half_sizes([half])
                .with_colors([rerun::Color::from_unmultiplied_rgba(60, 160, 255, 90)]),
        );
        self.check(res);
        let bases: Vec<[f32; 3]> = task
            .fingers
            .iter()
            .map(|f| v3(&f.base.translation.vector))
            .collect();
        let res = self.rec.log_static(
            "world/finger_bases",
            &rerun::Points3D::new(bases).with_radii([0.01]),
        );
        self.check(res);
        let res = self.rec.log_static("world/object", &transform(&task.start));
        self.check(res);
    }

    /// Logs a plan on the `plan_step` timeline: desired pose, planned contact points and
    /// force arrows, ground forces; and keeps it to draw planned contacts during execution.
    pub fn plan(&mut self, plan: &ContactPlan) {
        for (k, step) in plan.steps.iter().enumerate() {
            self.rec.set_time_sequence("plan_step", k as i64);
            self.plan_step(step);
        }
        self.plan = Some(plan.clone());
    }

    /// One plan step at the current `plan_step`.
    fn plan_step(&mut self, step: &PlanStep) {
        let pose = desired_state(&step.desired).pose;
        let res = self.rec.log("world/desired", &transform(&pose));
        self.check(res);
        let (points, arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
            .fingers
            .iter()
            .filter_map(|f| {
                f.location_world
                    .map(|p| (p.map(|x| x as f32), arrow(&f.force_world)))
            })
            .unzip();
        let res = self.rec.log(
            "world/plan/forces",
            &rerun::Arrows3D::from_vectors(arrows)
                .with_origins(points)
                .with_colors([rerun::Color::from_rgb(255, 60, 60)]),
        );
        self.check(res);
        let (g_points, g_arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
            .ground
            .iter()
            .map(|g| (g.point_world.map(|x| x as f32), arrow(&g.force_world)))
            .unzip();
        let res = self.rec.log(
            "world/plan/ground_forces",
            &rerun::Arrows3D::from_vectors(g_arrows)
                .with_origins(g_points)
                .with_colors([rerun::Color::from_rgb(80, 200, 80)]),
        );
        self.check(res);
        let res = self.rec.log(
            "plan/torque_residual",
            &rerun::Scalars::single(step.residual.torque),
        );
        self.check(res);
    }

    /// Flushes and closes the recording and moves it into place.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        if let Some(error) = self.error {
            return Err(RecordError::Log {
                file: self.file,
                error,
            });
        }
        self.rec
            .flush_blocking()
            .map_err(|error| RecordError::Flush {
                file: self.file.clone(),
                error,
            })?;
        drop(self.rec);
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
        let res = self.rec.log(
            format!("world/finger_{}/links", c + 1),
            &rerun::LineStrips3D::new([strip]).with_radii([0.006]),
        );
        self.check(res);
        let res = self.rec.log(
            format!("world/finger_{}/tip", c + 1),
            &rerun::Points3D::new([p3(&f.tip)]).with_radii([tip_radius]),
        );
        self.check(res);
        let res = self.rec.log(
            format!("world/finger_{}/reference", c + 1),
            &rerun::Points3D::new([p3(&f.reference.position)]).with_radii([0.003]),
        );
        self.check(res);
    }

    /// The planned contacts of the plan step at time `s.t`, drawn at the actual object pose
    /// with their planned forces.
    fn planned_contacts(&mut self, s: &ExecSample) {
        let Some(plan) = &self.plan else {
            return;
        };
        let k = ((s.t / plan.dt).floor().max(0.0) as usize).min(plan.steps.len() - 1);
        let (origins, arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = plan.steps[k]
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
        let res = self.rec.log(
            "world/planned_contacts",
            &rerun::Arrows3D::from_vectors(arrows)
                .with_origins(origins)
                .with_colors([rerun::Color::from_rgb(255, 60, 60)]),
        );
        self.check(res);
    }
}

impl ExecutionObserver for Recorder {
    fn sample(&mut self, s: &ExecSample) {
        self.rec.set_duration_secs("sim_time", s.t);
        let res = self.rec.log("world/object", &transform(&s.object.pose));
        self.check(res);
        let res = self.rec.log("world/desired", &transform(&s.desired));
        self.check(res);
        for (c, f) in s.fingers.iter().enumerate() {
            self.finger(c, f);
        }
        self.planned_contacts(s);
        let actual: Vec<[f32; 3]> = s.contacts.iter().map(|c| p3(&c.point)).collect();
        let res = self.rec.log(
            "world/actual_contacts",
            &rerun::Points3D::new(actual)
                .with_radii([0.004])
                .with_colors([rerun::Color::from_rgb(255, 255, 0)]),
        );
        self.check(res);
        let res = self
            .rec
            .log("error/position_cm", &rerun::Scalars::single(s.error.cm()));
        self.check(res);
        let res = self
            .rec
            .log("error/angle_deg", &rerun::Scalars::single(s.error.deg()));
        self.check(res);
    }
}
