//! Rerun recordings (`.rrd`): static scene geometry once, the plan on a `plan_step` timeline,
//! and an execution on a `sim_time` timeline (object, desired ghost, finger links and tips,
//! planned contact points and force arrows, actual contact points, pose error scalars).

use crate::plan::plan_file::ContactPlan;
use crate::sim::execute::{ExecSample, ExecutionObserver};
use crate::task::Task;
use nalgebra::{Isometry3, Point3, Vector3};
use std::path::{Path, PathBuf};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be opened.
    #[error("{file}: cannot write the recording: {message}")]
    Open {
        /// The file.
        file: PathBuf,
        /// The SDK's message.
        message: String,
    },
    /// Logging failed part way.
    #[error("{file}: recording failed: {message}")]
    Log {
        /// The file.
        file: PathBuf,
        /// The SDK's message.
        message: String,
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
    file: PathBuf,
    error: Option<String>,
    fingers: Vec<crate::world::Finger>,
    plan: Option<ContactPlan>,
}

impl Recorder {
    /// Opens `path` and logs the static scene of `task` (ground, object and ghost geometry,
    /// finger bases).
    pub fn create(path: &Path, task: &Task) -> Result<Self, RecordError> {
        let open = |e: &dyn std::fmt::Display| RecordError::Open {
            file: path.to_path_buf(),
            message: e.to_string(),
        };
        let rec = rerun::RecordingStreamBuilder::new("dexplan")
            .save(path)
            .map_err(|e| open(&e))?;
        let mut r = Self {
            rec,
            file: path.to_path_buf(),
            error: None,
            fingers: task.fingers.clone(),
            plan: None,
        };
        let h = task.object.half_extents();
        let half = [h.x as f32, h.y as f32, h.z as f32];
        let g = task.ground.height as f32;
        r.check(
            r.rec
                .log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()),
        );
        r.check(
            r.rec.log_static(
                "world/ground",
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[0.0, 0.0, g - 0.002]],
                    [[0.4, 0.4, 0.002]],
                )
                .with_colors([rerun::Color::from_rgb(120, 120, 120)]),
            ),
        );
        r.check(
            r.rec.log_static(
                "world/object/box",
                &rerun::Boxes3D::from_half_sizes([half])
                    .with_colors([rerun::Color::from_rgb(230, 140, 40)])
                    .with_fill_mode(rerun::FillMode::Solid),
            ),
        );
        r.check(
            r.rec.log_static(
                "world/desired/box",
                &rerun::Boxes3D::from_half_sizes([half])
                    .with_colors([rerun::Color::from_unmultiplied_rgba(60, 160, 255, 90)]),
            ),
        );
        let bases: Vec<[f32; 3]> = task
            .fingers
            .iter()
            .map(|f| v3(&f.base.translation.vector))
            .collect();
        r.check(r.rec.log_static(
            "world/finger_bases",
            &rerun::Points3D::new(bases).with_radii([0.01]),
        ));
        r.check(r.rec.log_static("world/object", &transform(&task.start)));
        Ok(r)
    }

    fn check<E: std::fmt::Display>(&mut self, result: Result<(), E>) {
        if let Err(e) = result {
            self.error.get_or_insert(e.to_string());
        }
    }

    /// Logs a plan on the `plan_step` timeline: desired pose, planned contact points and
    /// force arrows, ground forces; and keeps it to draw planned contacts during execution.
    pub fn plan(&mut self, plan: &ContactPlan) {
        for (k, step) in plan.steps.iter().enumerate() {
            self.rec.set_time_sequence("plan_step", k as i64);
            let d = &step.desired;
            let q = d.quaternion_wxyz;
            let pose = Isometry3::from_parts(
                nalgebra::Translation3::from(Vector3::from(d.position)),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    q[0], q[1], q[2], q[3],
                )),
            );
            let res = self.rec.log("world/desired", &transform(&pose));
            self.check(res);
            let (points, arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
                .fingers
                .iter()
                .filter_map(|f| {
                    f.location_world.map(|p| {
                        let force = Vector3::from(f.force_world) * ARROW_SCALE;
                        (p.map(|x| x as f32), v3(&force))
                    })
                })
                .unzip();
            let res = self.rec.log(
                "world/plan/forces",
                &rerun::Arrows3D::from_vectors(arrows)
                    .with_origins(points.clone())
                    .with_colors([rerun::Color::from_rgb(255, 60, 60)]),
            );
            self.check(res);
            let (g_points, g_arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = step
                .ground
                .iter()
                .map(|g| {
                    (
                        g.point_world.map(|x| x as f32),
                        v3(&(Vector3::from(g.force_world) * ARROW_SCALE)),
                    )
                })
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
        self.plan = Some(plan.clone());
    }

    /// Flushes and closes the file.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        if let Some(message) = self.error {
            return Err(RecordError::Log {
                file: self.file,
                message,
            });
        }
        self.rec.flush_blocking().map_err(|e| RecordError::Log {
            file: self.file.clone(),
            message: e.to_string(),
        })?;
        Ok(self.file)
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
        // Planned contacts at the actual object pose, with their planned forces.
        if let Some(plan) = &self.plan {
            let k = ((s.t / plan.dt).floor().max(0.0) as usize).min(plan.steps.len() - 1);
            let (origins, arrows): (Vec<[f32; 3]>, Vec<[f32; 3]>) = plan.steps[k]
                .fingers
                .iter()
                .filter_map(|f| {
                    f.location_object.map(|p| {
                        let w = s.object.pose * Point3::from(p);
                        (p3(&w), v3(&(Vector3::from(f.force_world) * ARROW_SCALE)))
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
