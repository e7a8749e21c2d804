//! The scenario TOML schema with its defaults, and its validation into a [`Scenario`].

use super::{Scenario, ScenarioError, read_toml};
use crate::motion::{Goal, Primitive, Timing, Trajectory};
use crate::plan::{PlannerSettings, Problem};
use crate::settings::Invalid;
use crate::sim::SimSettings;
use crate::task::{Task, TaskParts};
use crate::world::urdf::{BUILTIN_FINGER_NAME, UrdfModel};
use crate::world::{BoxObject, Face, Finger, Ground, Region, solid_box_inertia};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A whole scenario file. Every table is optional except `[motion]`; missing values take the
/// paper's defaults (SPEC §1, §6).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Task name (the file stem unless given).
    pub name: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The object.
    #[serde(default)]
    pub object: ObjectSpec,
    /// The ground plane.
    #[serde(default)]
    pub ground: GroundSpec,
    /// The touchable regions.
    #[serde(default)]
    pub regions: RegionsSpec,
    /// The fingers.
    #[serde(default)]
    pub fingers: FingersSpec,
    /// The desired motion.
    pub motion: MotionSpec,
    /// Planner settings.
    #[serde(default)]
    pub planner: PlannerSettings,
    /// Simulation and execution settings.
    #[serde(default)]
    pub sim: SimSettings,
}

/// `[object]`: a box with uniform density unless an inertia is given.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectSpec {
    /// Side lengths [m] (default 0.1 each).
    pub size_m: [f64; 3],
    /// Mass [kg] (default 0.5).
    pub mass_kg: f64,
    /// Inertia about the centre, object axes [kg·m²] (default: solid box).
    pub inertia_kgm2: Option<[[f64; 3]; 3]>,
    /// Finger–object friction μ (default 0.8).
    pub mu: f64,
    /// Start position of the centre [m] (default: resting on the ground at the origin).
    pub start_position_m: Option<[f64; 3]>,
    /// Start orientation as a rotation vector [deg] (default none).
    pub start_rotation_deg: [f64; 3],
}

impl Default for ObjectSpec {
    fn default() -> Self {
        Self {
            size_m: [0.1; 3],
            mass_kg: 0.5,
            inertia_kgm2: None,
            mu: 0.8,
            start_position_m: None,
            start_rotation_deg: [0.0; 3],
        }
    }
}

/// `[ground]`: the plane z = height.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundSpec {
    /// Plane height [m] (default 0).
    pub height_m: f64,
    /// Object–ground friction μₑ (default 0.8).
    pub mu: f64,
    /// Vertices closer than this are in contact [m] (default 0.001).
    pub contact_tolerance_m: f64,
}

impl Default for GroundSpec {
    fn default() -> Self {
        let g = Ground::default();
        Self {
            height_m: g.height,
            mu: g.mu,
            contact_tolerance_m: g.tolerance,
        }
    }
}

/// `[regions]`: one centred rectangle per listed face, numbered 1.. in list order.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegionsSpec {
    /// Faces to touch (default -x, +x, -y, +y, +z).
    pub faces: Vec<Face>,
    /// Half side lengths along the face tangents [m], the same on every face (default: on each
    /// face four fifths of its own half extents, SPEC §6's margin 0.8: 0.04, 0.04 on the 10 cm
    /// cube, and regions that fit any other box).
    pub half_size_m: Option<[f64; 2]>,
}

impl Default for RegionsSpec {
    fn default() -> Self {
        Self {
            faces: Face::DEFAULT_TOUCHABLE.to_vec(),
            half_size_m: None,
        }
    }
}

/// `[fingers]`: the model file and where each finger's base sits.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingersSpec {
    /// URDF model, relative to the scenario file (default: the built-in `assets/finger.urdf`).
    pub model: Option<PathBuf>,
    /// Tip sphere radius [m] (default: the model's tip sphere, 0.01).
    pub tip_radius_m: Option<f64>,
    /// One entry per finger (default: the two bases of SPEC §6).
    pub base: Vec<FingerBaseSpec>,
}

impl Default for FingersSpec {
    fn default() -> Self {
        Self {
            model: None,
            tip_radius_m: None,
            base: vec![
                FingerBaseSpec {
                    position_m: [-0.0506, 0.0, 0.32],
                    yaw_deg: 0.0,
                },
                FingerBaseSpec {
                    position_m: [0.0506, 0.0, 0.32],
                    yaw_deg: 180.0,
                },
            ],
        }
    }
}

/// `[[fingers.base]]`: one finger's base pose.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerBaseSpec {
    /// Base position [m].
    pub position_m: [f64; 3],
    /// Rotation of the base about the world z axis [deg] (default 0).
    #[serde(default)]
    pub yaw_deg: f64,
}

/// `[motion]`: timing plus either explicit segments or a random composite.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// Time step [s] (default 0.1).
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Steps per contact mode d (default 8).
    #[serde(default = "default_mode_steps")]
    pub mode_steps: usize,
    /// Static steps at the start of each segment (default 24).
    #[serde(default = "default_half_segment")]
    pub static_steps: usize,
    /// Moving steps of each segment (default 24).
    #[serde(default = "default_half_segment")]
    pub moving_steps: usize,
    /// Explicit segments, in order.
    #[serde(default)]
    pub segment: Vec<SegmentSpec>,
    /// A random composite instead of explicit segments.
    pub random: Option<RandomMotionSpec>,
    /// Only a goal pose: the motion is searched (see [`super::GoalTask`]).
    pub goal: Option<super::GoalSpec>,
}

/// The longest motion a scenario may ask for, in steps (the paper's longest is 192; Table I here
/// goes to 384): every step of the planner and of the plan file is held in memory.
pub const MAX_STEPS: usize = 20_000;

fn default_dt() -> f64 {
    Timing::default().dt
}
fn default_mode_steps() -> usize {
    Timing::default().mode_steps
}
fn default_half_segment() -> usize {
    Timing::default().static_steps
}

/// `[[motion.segment]]`: a primitive whose goal defaults to paper Table II.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// S, SC, R, L or P.
    pub primitive: Primitive,
    /// Offset of the centre, world axes [m] (default Table II; for P derived from the pivot).
    pub offset_m: Option<[f64; 3]>,
    /// Rotation vector, world axes [deg] (default Table II; for P, 45° about the object's own
    /// y axis where the segment starts).
    pub rotation_deg: Option<[f64; 3]>,
}

/// `[motion.random]`: `count` segments with goals drawn from SPEC §1 ranges, all of one
/// `primitive` or each of a primitive drawn from `primitives`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomMotionSpec {
    /// Which primitive every segment is (give this or `primitives`).
    #[serde(default)]
    pub primitive: Option<Primitive>,
    /// A mixed composite: each segment's primitive drawn uniformly from these (give this or
    /// `primitive`). A draw whose motion would put the object through the ground (a pivot past
    /// lying on its side) is drawn again.
    #[serde(default)]
    pub primitives: Vec<Primitive>,
    /// Number of segments k (T = 48k with the default timing).
    pub count: usize,
    /// Seed of the goal generator.
    pub seed: u64,
}

/// Checks that every number is finite and passes `ok`, naming `field` otherwise.
fn require_each(
    file: &Path,
    field: &str,
    values: &[f64],
    ok: impl Fn(f64) -> bool,
    what: &str,
) -> Result<(), ScenarioError> {
    for v in values {
        if !v.is_finite() {
            return Err(ScenarioError::invalid(
                file,
                field,
                format!("{v} is not a finite number"),
            ));
        }
        if !ok(*v) {
            return Err(ScenarioError::invalid(file, field, format!("{v}: {what}")));
        }
    }
    Ok(())
}

/// Any finite number.
pub(super) fn finite(file: &Path, field: &str, values: &[f64]) -> Result<(), ScenarioError> {
    require_each(file, field, values, |_| true, "")
}

/// Finite numbers above zero.
pub(super) fn positive(file: &Path, field: &str, values: &[f64]) -> Result<(), ScenarioError> {
    require_each(file, field, values, |v| v > 0.0, "must be positive")
}

/// Finite numbers in `range`, the physical range dexplan is made for (`unit` names it).
fn within(
    file: &Path,
    field: &str,
    values: &[f64],
    range: std::ops::RangeInclusive<f64>,
    unit: &str,
) -> Result<(), ScenarioError> {
    let what = format!(
        "must be in [{}, {}] {unit}, the range dexplan is made for",
        range.start(),
        range.end()
    );
    require_each(file, field, values, |v| range.contains(&v), &what)
}

/// Finite numbers not below zero.
fn non_negative(file: &Path, field: &str, values: &[f64]) -> Result<(), ScenarioError> {
    require_each(file, field, values, |v| v >= 0.0, "must not be negative")
}

impl ScenarioFile {
    /// Reads a scenario file (without validating it).
    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        read_toml(path)
    }

    /// Validates the scenario and builds its task and settings; `path` names the file in
    /// errors and anchors relative model paths.
    pub fn into_scenario(self, path: &Path) -> Result<Scenario, ScenarioError> {
        let object = self.object.build(path)?;
        let ground = self.ground.build(path)?;
        let start = self.object.start_pose(path, &object, &ground)?;
        let regions = self.regions.build(path, &object)?;
        let fingers = self.fingers.build(path)?;
        let (trajectory, goals) = self.motion.build(path, &start, &object, &ground)?;
        self.motion
            .check_above_ground(path, &trajectory, &object, &ground)?;
        self.check_settings(path)?;
        let name = self.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or("task".into(), |s| s.to_string_lossy().into_owned())
        });
        let task = Task::new(TaskParts {
            name,
            description: self.description,
            object,
            start,
            regions,
            ground,
            fingers,
            trajectory,
            goals,
        });
        Ok(Scenario {
            problem: Problem::new(task, self.planner),
            sim: self.sim,
        })
    }

    /// The `[sim]` and `[planner]` tables.
    fn check_settings(&self, f: &Path) -> Result<(), ScenarioError> {
        self.sim.validate().map_err(|Invalid { field, reason }| {
            ScenarioError::invalid(f, format!("sim.{field}"), reason)
        })?;
        self.planner
            .validate()
            .map_err(|Invalid { field, reason }| {
                ScenarioError::invalid(f, format!("planner.{field}"), reason)
            })
    }
}

impl ObjectSpec {
    /// The start orientation `start_rotation_deg` gives (a rotation vector, world axes).
    pub fn start_rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(
            Vector3::from(self.start_rotation_deg).map(f64::to_radians),
        )
    }

    /// The box, with its inertia from the box unless one is given.
    pub(super) fn build(&self, f: &Path) -> Result<BoxObject, ScenarioError> {
        // Objects a hand's fingers can hold: 1 mm to 2 m on a side, 1 g to 1000 kg.
        within(f, "object.size_m", &self.size_m, 1e-3..=2.0, "m")?;
        within(f, "object.mass_kg", &[self.mass_kg], 1e-3..=1e3, "kg")?;
        non_negative(f, "object.mu", &[self.mu])?;
        finite(f, "object.start_rotation_deg", &self.start_rotation_deg)?;
        let size = Vector3::from(self.size_m);
        let inertia = match self.inertia_kgm2 {
            None => solid_box_inertia(&size, self.mass_kg),
            Some(rows) => given_inertia(f, &rows)?,
        };
        Ok(BoxObject {
            size,
            mass: self.mass_kg,
            inertia,
            mu: self.mu,
        })
    }

    /// The start pose: as given, or resting on the ground at the origin.
    pub(super) fn start_pose(
        &self,
        f: &Path,
        object: &BoxObject,
        ground: &Ground,
    ) -> Result<Isometry3<f64>, ScenarioError> {
        let rot = self.start_rotation();
        let position = match self.start_position_m {
            Some(p) => {
                finite(f, "object.start_position_m", &p)?;
                Vector3::from(p)
            }
            None => {
                let resting = Isometry3::from_parts(Translation3::identity(), rot);
                Vector3::new(0.0, 0.0, ground.height - object.lowest_z(&resting))
            }
        };
        let start = Isometry3::from_parts(Translation3::from(position), rot);
        if object.lowest_z(&start) < ground.height - 1e-9 {
            return Err(ScenarioError::invalid(
                f,
                "object.start_position_m",
                "puts the object through the ground",
            ));
        }
        Ok(start)
    }
}

/// A given inertia matrix: finite, symmetric and positive definite.
fn given_inertia(f: &Path, rows: &[[f64; 3]; 3]) -> Result<Matrix3<f64>, ScenarioError> {
    let field = "object.inertia_kgm2";
    finite(f, field, rows.as_flattened())?;
    let m = Matrix3::from_fn(|r, c| rows[r][c]);
    if (m - m.transpose()).norm() > 1e-12 * m.norm() {
        return Err(ScenarioError::invalid(f, field, "not symmetric"));
    }
    if m.symmetric_eigenvalues().min() <= 0.0 {
        return Err(ScenarioError::invalid(f, field, "not positive definite"));
    }
    Ok(m)
}

impl GroundSpec {
    /// The ground plane.
    pub(super) fn build(&self, f: &Path) -> Result<Ground, ScenarioError> {
        finite(f, "ground.height_m", &[self.height_m])?;
        non_negative(f, "ground.mu", &[self.mu])?;
        positive(f, "ground.contact_tolerance_m", &[self.contact_tolerance_m])?;
        Ok(Ground {
            height: self.height_m,
            mu: self.mu,
            tolerance: self.contact_tolerance_m,
        })
    }
}

impl RegionsSpec {
    /// One region per listed face, numbered from 1, each fitting on its face.
    fn build(&self, f: &Path, object: &BoxObject) -> Result<Vec<Region>, ScenarioError> {
        if let Some(half) = &self.half_size_m {
            positive(f, "regions.half_size_m", half)?;
        }
        if self.faces.is_empty() {
            return Err(ScenarioError::invalid(f, "regions.faces", "lists no face"));
        }
        let mut regions = Vec::new();
        for (i, &face) in self.faces.iter().enumerate() {
            if self.faces[..i].contains(&face) {
                return Err(ScenarioError::invalid(
                    f,
                    format!("regions.faces[{i}]"),
                    format!("face {} is listed twice", face.name()),
                ));
            }
            let half = match self.half_size_m {
                Some(half) => fits(f, half, face, object)?,
                None => face.half_extent(object).map(|e| e * 4.0 / 5.0),
            };
            regions.push(Region::on_face(i + 1, face, object, half));
        }
        Ok(regions)
    }
}

/// `half` if the region's half sizes are within the face's half extents.
fn fits(
    f: &Path,
    half: [f64; 2],
    face: Face,
    object: &BoxObject,
) -> Result<[f64; 2], ScenarioError> {
    for (h, ext) in half.iter().zip(face.half_extent(object)) {
        if *h > ext + 1e-12 {
            return Err(ScenarioError::invalid(
                f,
                "regions.half_size_m",
                format!(
                    "half size {} m is larger than face {} (half extent {} m)",
                    h,
                    face.name(),
                    ext
                ),
            ));
        }
    }
    Ok(half)
}

impl FingersSpec {
    /// The fingers: the model (built in, or a URDF relative to the scenario) on each base.
    fn build(&self, f: &Path) -> Result<Vec<Finger>, ScenarioError> {
        let model_error = |source| ScenarioError::Model {
            file: f.to_path_buf(),
            source,
        };
        let (model, model_name) = match &self.model {
            None => (
                UrdfModel::builtin_finger(),
                PathBuf::from(BUILTIN_FINGER_NAME),
            ),
            Some(rel) => {
                let full = f.parent().unwrap_or(Path::new(".")).join(rel);
                (UrdfModel::from_file(&full).map_err(model_error)?, full)
            }
        };
        if let Some(radius) = self.tip_radius_m {
            within(f, "fingers.tip_radius_m", &[radius], 1e-4..=0.1, "m")?;
        }
        if self.base.is_empty() {
            return Err(ScenarioError::invalid(f, "fingers.base", "lists no finger"));
        }
        let mut fingers = Vec::new();
        for (i, b) in self.base.iter().enumerate() {
            let field = format!("fingers.base[{i}]");
            finite(f, &format!("{field}.position_m"), &b.position_m)?;
            within(
                f,
                &format!("{field}.yaw_deg"),
                &[b.yaw_deg],
                -360.0..=360.0,
                "°",
            )?;
            let base = Isometry3::from_parts(
                Translation3::from(Vector3::from(b.position_m)),
                UnitQuaternion::from_scaled_axis(Vector3::z() * b.yaw_deg.to_radians()),
            );
            let finger = Finger::new(model.clone(), base, self.tip_radius_m, &model_name)
                .map_err(model_error)?;
            fingers.push(finger);
        }
        Ok(fingers)
    }
}

impl MotionSpec {
    /// Validates the timing and goals and samples the trajectory.
    fn build(
        &self,
        f: &Path,
        start: &Isometry3<f64>,
        object: &BoxObject,
        ground: &Ground,
    ) -> Result<(Trajectory, Vec<Goal>), ScenarioError> {
        let timing = self.timing(f)?;
        self.check_length(f, &timing)?;
        if self.goal.is_some() {
            return Err(ScenarioError::invalid(
                f,
                "motion.goal",
                "a goal-only scenario has no motion yet: `plan`, `run`, `suite` and `inspect` \
                 search it, this command needs [[motion.segment]] entries",
            ));
        }
        let goals = match (&self.random, self.segment.is_empty()) {
            (Some(_), false) => {
                return Err(ScenarioError::invalid(
                    f,
                    "motion",
                    "give either [[motion.segment]] or [motion.random], not both",
                ));
            }
            (None, true) => {
                return Err(ScenarioError::invalid(
                    f,
                    "motion",
                    "no motion: give [[motion.segment]] entries or [motion.random]",
                ));
            }
            (Some(r), true) => r.goals(f, start, object, ground, &timing)?,
            (None, false) => self.segment_goals(f, start, object)?,
        };
        Ok((
            Trajectory::from_goals(*start, &goals, object, timing),
            goals,
        ))
    }

    /// The time step and the segment and mode lengths.
    pub(super) fn timing(&self, f: &Path) -> Result<Timing, ScenarioError> {
        // A time step the integration and the finite differences of the motion stay accurate at.
        within(f, "motion.dt_s", &[self.dt_s], 1e-3..=10.0, "s")?;
        if self.mode_steps == 0 {
            return Err(ScenarioError::invalid(
                f,
                "motion.mode_steps",
                "must be at least 1",
            ));
        }
        if self.moving_steps == 0 {
            return Err(ScenarioError::invalid(
                f,
                "motion.moving_steps",
                "must be at least 1",
            ));
        }
        if self.static_steps.saturating_add(self.moving_steps) > MAX_STEPS {
            return Err(ScenarioError::invalid(
                f,
                "motion.static_steps",
                format!(
                    "a segment of {} + {} steps is longer than the {MAX_STEPS} steps planned at most",
                    self.static_steps, self.moving_steps
                ),
            ));
        }
        let timing = Timing {
            dt: self.dt_s,
            mode_steps: self.mode_steps,
            static_steps: self.static_steps,
            moving_steps: self.moving_steps,
        };
        if !timing.segment_steps().is_multiple_of(timing.mode_steps) {
            return Err(ScenarioError::invalid(
                f,
                "motion.mode_steps",
                format!(
                    "a segment of {} + {} steps is not a multiple of d = {}",
                    self.static_steps, self.moving_steps, self.mode_steps
                ),
            ));
        }
        Ok(timing)
    }

    /// The motion fits in [`MAX_STEPS`] steps (checked before any step is built).
    fn check_length(&self, f: &Path, timing: &Timing) -> Result<(), ScenarioError> {
        let segments = match &self.random {
            Some(r) => r.count,
            None => self.segment.len(),
        };
        let steps = segments.saturating_mul(timing.segment_steps());
        if steps > MAX_STEPS {
            let field = match self.random {
                Some(_) => "motion.random.count",
                None => "motion.static_steps",
            };
            return Err(ScenarioError::invalid(
                f,
                field,
                format!(
                    "{segments} segments of {} steps make {steps} steps, at most {MAX_STEPS} are planned",
                    timing.segment_steps()
                ),
            ));
        }
        Ok(())
    }

    /// The goals of the explicit segments from `start` (Table II unless overridden, a pivot's
    /// turned with the object where its segment starts: [`Goal::table2_at`]).
    fn segment_goals(
        &self,
        f: &Path,
        start: &Isometry3<f64>,
        object: &BoxObject,
    ) -> Result<Vec<Goal>, ScenarioError> {
        let mut goals = Vec::new();
        let mut pose = *start;
        for (i, s) in self.segment.iter().enumerate() {
            let mut g = Goal::table2_at(s.primitive, &pose.rotation);
            if let Some(off) = s.offset_m {
                finite(f, &format!("motion.segment[{i}].offset_m"), &off)?;
                g.offset = Some(Vector3::from(off));
            }
            if let Some(rot) = s.rotation_deg {
                let field = format!("motion.segment[{i}].rotation_deg");
                finite(f, &field, &rot)?;
                let v = Vector3::from(rot);
                if v.norm() >= 180.0 {
                    return Err(ScenarioError::invalid(
                        f,
                        field,
                        "a rotation must be below 180° (the screw is ambiguous at 180°)",
                    ));
                }
                g.rotation = v.map(f64::to_radians);
            }
            pose = g.resolve(&pose, object);
            goals.push(g);
        }
        Ok(goals)
    }

    /// The desired motion never puts the object through the ground.
    fn check_above_ground(
        &self,
        f: &Path,
        trajectory: &Trajectory,
        object: &BoxObject,
        ground: &Ground,
    ) -> Result<(), ScenarioError> {
        let Some(k) = below_ground(trajectory, object, ground) else {
            return Ok(());
        };
        let seg = k / trajectory.timing.segment_steps();
        let field = if self.random.is_some() {
            "motion.random".to_string()
        } else {
            format!("motion.segment[{seg}]")
        };
        Err(ScenarioError::invalid(
            f,
            field,
            format!(
                "the goal puts the object through the ground at step {k} (t = {:.1} s)",
                k as f64 * trajectory.timing.dt
            ),
        ))
    }
}

/// The first step at which `trajectory` puts `object` through the ground (beyond 1 µm), if any.
fn below_ground(trajectory: &Trajectory, object: &BoxObject, ground: &Ground) -> Option<usize> {
    trajectory
        .steps
        .iter()
        .position(|s| object.lowest_z(&s.pose) < ground.height - 1e-6)
}

impl RandomMotionSpec {
    /// Draws a mixed composite's primitive again at most this often before giving up.
    const MAX_DRAWS: usize = 100;

    /// The primitives segments are drawn from (one: every segment is it).
    pub fn choices(&self, f: &Path) -> Result<Vec<Primitive>, ScenarioError> {
        match (self.primitive, self.primitives.is_empty()) {
            (Some(p), true) => Ok(vec![p]),
            (None, false) => Ok(self.primitives.clone()),
            (Some(_), false) => Err(ScenarioError::invalid(
                f,
                "motion.random.primitives",
                "give `primitive` (every segment the same) or `primitives` (a mixed composite), \
                 not both",
            )),
            (None, true) => Err(ScenarioError::invalid(
                f,
                "motion.random.primitive",
                "missing: give `primitive` or a list `primitives`",
            )),
        }
    }

    /// `count` goals drawn in turn from the pose the previous one reaches. With one
    /// primitive the goals are drawn as they always were (the learning tasks' seeds keep
    /// their motions); a mixed composite draws the primitive first, and again while the
    /// segment would put the object through the ground.
    fn goals(
        &self,
        f: &Path,
        start: &Isometry3<f64>,
        object: &BoxObject,
        ground: &Ground,
        timing: &Timing,
    ) -> Result<Vec<Goal>, ScenarioError> {
        if self.count == 0 {
            return Err(ScenarioError::invalid(
                f,
                "motion.random.count",
                "must be at least 1",
            ));
        }
        let choices = self.choices(f)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let mut pose = *start;
        let mut goals = Vec::new();
        for k in 0..self.count {
            let g = if let [only] = choices[..] {
                only.random_goal(&pose, &mut rng)
            } else {
                let above = |g: &Goal| {
                    let t = Trajectory::from_goals(
                        pose,
                        std::slice::from_ref(g),
                        object,
                        timing.clone(),
                    );
                    below_ground(&t, object, ground).is_none()
                };
                (0..Self::MAX_DRAWS)
                    .map(|_| choices[rng.gen_range(0..choices.len())].random_goal(&pose, &mut rng))
                    .find(above)
                    .ok_or_else(|| {
                        ScenarioError::invalid(
                            f,
                            "motion.random.primitives",
                            format!(
                                "no primitive of the list keeps the object above the ground in \
                                 segment {k} ({} draws)",
                                Self::MAX_DRAWS
                            ),
                        )
                    })?
            };
            pose = g.resolve(&pose, object);
            goals.push(g);
        }
        Ok(goals)
    }
}
