//! Goal-only scenarios (`[motion.goal]`): where the object should end, the motion left to a
//! search over compositions of primitive segments, each candidate motion judged by an oracle
//! (the contact planner, or the planner with simulation in the loop), the found motion written
//! back as an ordinary scenario.

use super::schema::{finite, positive};
use super::{Scenario, ScenarioError, ScenarioFile, SegmentSpec};
use crate::motion::compose::{Composition, SegmentRanges, compositions, pivoted_pose};
use crate::motion::{Primitive, Timing};
use crate::world::BoxObject;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `[motion.goal]`: the pose the object should reach, and what the motion may use.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Goal position of the centre, world [m] (default: the start's moved by `offset_m`; for a
    /// goal that tilts the object and gives neither, where pivots about its bottom edges leave
    /// it).
    pub position_m: Option<[f64; 3]>,
    /// Offset of the goal centre from the start, world axes [m] (instead of `position_m`).
    pub offset_m: Option<[f64; 3]>,
    /// Goal orientation, a rotation vector in world axes [deg] (default: the start's).
    pub rotation_deg: Option<[f64; 3]>,
    /// The primitives the motion may be made of (default all five).
    #[serde(default = "all_primitives")]
    pub primitives: Vec<Primitive>,
    /// Segments the motion may have at most (default 4).
    #[serde(default = "default_max_segments")]
    pub max_segments: usize,
    /// The motion may last at most this long [s] (default: only `max_segments` bounds it).
    pub time_limit_s: Option<f64>,
    /// Candidate motions the oracle judges at most before the search gives up (default 8).
    #[serde(default = "default_max_motions")]
    pub max_motions: usize,
}

fn all_primitives() -> Vec<Primitive> {
    Primitive::ALL.to_vec()
}
fn default_max_segments() -> usize {
    4
}
fn default_max_motions() -> usize {
    8
}

/// A turn about the vertical past which another face of a box is nearest each finger [rad].
const FACE_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4 + 1e-9;

/// The most segments a motion search composes: each is a full contact search.
const MOST_SEGMENTS: usize = 12;

/// A validated goal-only scenario.
#[derive(Debug, Clone)]
pub struct GoalTask {
    /// The scenario file.
    pub path: PathBuf,
    /// Task name.
    pub name: String,
    /// The start pose.
    pub start: Isometry3<f64>,
    /// The goal pose.
    pub goal: Isometry3<f64>,
    /// The goal's settings.
    pub spec: GoalSpec,
    file: ScenarioFile,
    probe: Box<Scenario>,
    object: BoxObject,
    timing: Timing,
    fingers: usize,
}

/// A motion the search may try: a composition and the static steps of its segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The segments.
    pub composition: Composition,
    /// Static steps at the start of every segment.
    pub static_steps: usize,
}

/// What an oracle says of one candidate motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// The contact planner found a feasible plan.
    pub planned: bool,
    /// The motion is accepted: the search stops here.
    pub accepted: bool,
    /// The contact search evaluated every legal sequence and none was feasible.
    pub exhausted: bool,
    /// Evaluations the contact search used.
    pub evaluations: usize,
    /// Wall time of the contact search [s].
    pub plan_time_s: f64,
    /// Among planned but not accepted motions the one with the smallest is kept.
    pub score: f64,
    /// What happened, in words.
    pub outcome: String,
}

/// One candidate motion the search tried (the `--json` record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionTried {
    /// The motion, e.g. `turn: R [0.0, 0.0, 90.0]°; R [0.0, 0.0, 90.0]°`.
    pub motion: String,
    /// Segments.
    pub segments: usize,
    /// Static steps of every segment.
    pub static_steps: usize,
    /// Steps T of the whole motion.
    pub steps: usize,
    /// The planner found a feasible plan.
    pub planned: bool,
    /// The oracle accepted it.
    pub accepted: bool,
    /// Its contact search evaluated every legal sequence and none was feasible.
    #[serde(default)]
    pub exhausted: bool,
    /// Evaluations of its contact search.
    pub evaluations: usize,
    /// Wall time of its contact search [s].
    pub plan_time_s: f64,
    /// What happened, or why it could not be tried.
    pub outcome: String,
}

/// A motion search: what was tried and what came of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionSearch {
    /// Candidate motions there were (before `max_motions`).
    pub candidates: usize,
    /// The motions tried, in order.
    pub tried: Vec<MotionTried>,
    /// The index in `tried` of the motion kept: the accepted one, else the planned one with
    /// the smallest score, else none.
    pub chosen: Option<usize>,
    /// Why no motion of the allowed primitives can reach the goal (nothing was tried).
    pub unreachable: Option<String>,
    /// Evaluations of every contact search together.
    pub evaluations: usize,
    /// Wall time of the whole motion search, oracle included [s].
    pub time_s: f64,
}

impl MotionSearch {
    /// The chosen motion's record.
    pub fn chosen_motion(&self) -> Option<&MotionTried> {
        self.chosen.map(|i| &self.tried[i])
    }

    /// One line: the motion found (or why none), evaluations and time.
    pub fn summary(&self) -> String {
        let head = match (self.chosen_motion(), &self.unreachable) {
            (_, Some(why)) => format!("unreachable: {why}"),
            (Some(m), None) => format!("motion {}", m.motion),
            (None, None) => format!("no motion found among {} tried", self.tried.len()),
        };
        format!(
            "{head} ({} of {} motions tried, {} evaluations, {:.1} s)",
            self.tried.len(),
            self.candidates,
            self.evaluations,
            self.time_s
        )
    }
}

impl ScenarioFile {
    /// The goal-only task of a file with `[motion.goal]`; `None` for a file with a motion.
    pub fn into_goal_task(self, path: &Path) -> Result<Option<GoalTask>, ScenarioError> {
        let Some(spec) = self.motion.goal.clone() else {
            return Ok(None);
        };
        let object = self.object.build(path)?;
        let ground = self.ground.build(path)?;
        let start = self.object.start_pose(path, &object, &ground)?;
        let timing = self.motion.timing(path)?;
        if !self.motion.segment.is_empty() || self.motion.random.is_some() {
            return Err(ScenarioError::invalid(
                path,
                "motion.goal",
                "give a goal or a motion ([[motion.segment]], [motion.random]), not both",
            ));
        }
        let mut goal = spec.pose(path, &start)?;
        if spec.position_m.is_none() && spec.offset_m.is_none() {
            // A tilt without a position ends where its pivots leave the object.
            let ranges = SegmentRanges::default();
            if let Some(p) = pivoted_pose(&start, &goal.rotation, &object, &ranges) {
                goal = p;
            }
        }
        if object.lowest_z(&goal) < ground.height - 1e-6 {
            return Err(ScenarioError::invalid(
                path,
                "motion.goal.position_m",
                "puts the object through the ground",
            ));
        }
        spec.check_limits(path)?;
        // Everything but the motion is checked by building a one-segment scenario of it.
        let fingers = self.fingers.base.len();
        let mut probe = self.clone();
        probe.motion.goal = None;
        probe.motion.segment = vec![SegmentSpec {
            primitive: Primitive::S,
            offset_m: Some([0.0; 3]),
            rotation_deg: Some([0.0; 3]),
        }];
        let probe = probe.into_scenario(path)?;
        Ok(Some(GoalTask {
            path: path.to_path_buf(),
            name: probe.task().name.clone(),
            probe: Box::new(probe),
            start,
            goal,
            spec,
            file: self,
            object,
            timing,
            fingers,
        }))
    }
}

impl GoalSpec {
    /// The goal pose from the start.
    fn pose(&self, f: &Path, start: &Isometry3<f64>) -> Result<Isometry3<f64>, ScenarioError> {
        let position = match (self.position_m, self.offset_m) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::invalid(
                    f,
                    "motion.goal.offset_m",
                    "give position_m or offset_m, not both",
                ));
            }
            (Some(p), None) => {
                finite(f, "motion.goal.position_m", &p)?;
                Vector3::from(p)
            }
            (None, Some(o)) => {
                finite(f, "motion.goal.offset_m", &o)?;
                start.translation.vector + Vector3::from(o)
            }
            (None, None) => start.translation.vector,
        };
        let rotation = match self.rotation_deg {
            Some(r) => {
                let field = "motion.goal.rotation_deg";
                finite(f, field, &r)?;
                if Vector3::from(r).norm() > 360.0 {
                    return Err(ScenarioError::invalid(
                        f,
                        field,
                        "a rotation vector longer than 360°: every orientation has one of at \
                         most 180°",
                    ));
                }
                UnitQuaternion::from_scaled_axis(Vector3::from(r).map(f64::to_radians))
            }
            None => start.rotation,
        };
        Ok(Isometry3::from_parts(
            Translation3::from(position),
            rotation,
        ))
    }

    /// Primitives, segment and motion counts and the time limit.
    fn check_limits(&self, f: &Path) -> Result<(), ScenarioError> {
        if self.primitives.is_empty() {
            return Err(ScenarioError::invalid(
                f,
                "motion.goal.primitives",
                "lists no primitive",
            ));
        }
        if !(1..=MOST_SEGMENTS).contains(&self.max_segments) {
            return Err(ScenarioError::invalid(
                f,
                "motion.goal.max_segments",
                format!("must be in [1, {MOST_SEGMENTS}]"),
            ));
        }
        if self.max_motions == 0 {
            return Err(ScenarioError::invalid(
                f,
                "motion.goal.max_motions",
                "must be at least 1",
            ));
        }
        if let Some(t) = self.time_limit_s {
            positive(f, "motion.goal.time_limit_s", &[t])?;
        }
        Ok(())
    }
}

impl GoalTask {
    /// Loads a goal-only scenario file; `None` if the file gives a motion instead.
    pub fn load(path: &Path) -> Result<Option<Self>, ScenarioError> {
        ScenarioFile::read(path)?.into_goal_task(path)
    }

    /// The planner settings of the file (every candidate motion is planned with them).
    pub fn planner(&self) -> &crate::plan::PlannerSettings {
        &self.file.planner
    }

    /// A problem of this task with a one-segment motion that does not move: everything of the
    /// task but its motion (hand, regions, object), to check a model against.
    pub fn probe(&self) -> &crate::plan::Problem {
        &self.probe.problem
    }

    /// Static steps that let every finger leave its region and touch another between two
    /// segments (a lift-off and a touch-down per finger, one switch per mode, plus the mode
    /// that holds): (2·fingers + 1)·d. A turn or tilt of the object moves the faces the
    /// fingers reach, so the second segment often needs other regions for both.
    pub fn regrasp_static_steps(&self) -> usize {
        let t = &self.timing;
        t.static_steps.max((2 * self.fingers + 1) * t.mode_steps)
    }

    /// The candidate motions in the order they are tried: fewest segments first. A
    /// multi-segment motion is tried with the scenario's static steps and with static phases
    /// long enough to regrasp ([`GoalTask::regrasp_static_steps`]); the long ones first when
    /// the object turns about the vertical by more than 45° before the last segment, since
    /// then another face of the box (its faces are 90° apart) has come in front of each
    /// finger. Motions over the time limit are left out. `Err` says why none reaches the goal.
    pub fn candidates(&self) -> Result<Vec<Candidate>, String> {
        let comps = compositions(
            &self.start,
            &self.goal,
            &self.object,
            &self.spec.primitives,
            self.spec.max_segments,
            &SegmentRanges::default(),
        )?;
        let t = &self.timing;
        let long = self.regrasp_static_steps();
        let mut out = Vec::new();
        let mut too_long = None;
        for c in comps {
            let n = c.segments.len();
            let turned: f64 = c.segments[..n - 1].iter().map(|g| g.rotation.z.abs()).sum();
            let statics = match (n > 1 && long > t.static_steps, turned > FACE_TURN_RAD) {
                (false, _) => vec![t.static_steps],
                (true, true) => vec![long, t.static_steps],
                (true, false) => vec![t.static_steps, long],
            };
            for s in statics {
                let duration = n as f64 * (s + t.moving_steps) as f64 * t.dt;
                if self
                    .spec
                    .time_limit_s
                    .is_some_and(|limit| duration > limit + 1e-9)
                {
                    too_long.get_or_insert(duration);
                    continue;
                }
                out.push(Candidate {
                    composition: c.clone(),
                    static_steps: s,
                });
            }
        }
        match (out.is_empty(), too_long) {
            (true, Some(d)) => Err(format!(
                "the shortest motion of the allowed primitives lasts {d:.1} s, longer than \
                 time_limit_s = {}",
                self.spec.time_limit_s.unwrap_or_default()
            )),
            _ => Ok(out),
        }
    }

    /// The scenario file of a candidate: this file with the candidate's segments for its goal.
    pub fn candidate_file(&self, c: &Candidate) -> ScenarioFile {
        let mut file = self.file.clone();
        file.motion.goal = None;
        file.motion.random = None;
        file.motion.static_steps = c.static_steps;
        file.motion.segment = c
            .composition
            .segments
            .iter()
            .map(|g| SegmentSpec {
                primitive: g.primitive,
                offset_m: g.offset.map(|o| o.into()),
                rotation_deg: Some(g.rotation.map(f64::to_degrees).into()),
            })
            .collect();
        file
    }

    /// The validated scenario of a candidate.
    pub fn scenario(&self, c: &Candidate) -> Result<Scenario, ScenarioError> {
        self.candidate_file(c).into_scenario(&self.path)
    }

    /// The candidate as an ordinary scenario file's text: this file's tables with
    /// `[motion.goal]` replaced by the candidate's timing and `[[motion.segment]]` entries, a
    /// relative finger model made absolute (comments are not kept).
    pub fn motion_toml(&self, c: &Candidate) -> Result<String, ScenarioError> {
        let text = std::fs::read_to_string(&self.path).map_err(|source| ScenarioError::Io {
            file: self.path.clone(),
            source,
        })?;
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            file: self.path.clone(),
            message: e.to_string(),
        })?;
        let motion = table
            .entry("motion")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(motion) = motion else {
            return Err(ScenarioError::invalid(
                &self.path,
                "motion",
                "is not a table",
            ));
        };
        motion.remove("goal");
        motion.insert("static_steps".into(), (c.static_steps as i64).into());
        let segments = self.candidate_file(c).motion.segment;
        let entries: Vec<toml::Value> = segments.iter().map(segment_table).collect();
        motion.insert("segment".into(), toml::Value::Array(entries));
        table.insert("name".into(), self.name.clone().into());
        // The written file may live elsewhere: a finger model relative to this file is named
        // by its full path.
        if let Some(model) = self.file.fingers.model.as_ref().filter(|m| m.is_relative()) {
            let dir = self.path.parent().unwrap_or(Path::new("."));
            let full = std::fs::canonicalize(dir.join(model)).unwrap_or(dir.join(model));
            if let Some(toml::Value::Table(fingers)) = table.get_mut("fingers") {
                fingers.insert("model".into(), full.display().to_string().into());
            }
        }
        let body = toml::to_string(&table).expect("TOML values serialise");
        Ok(format!(
            "# The motion dexplan's motion search found for the goal of {}:\n# {}\n{body}",
            self.path.display(),
            c.composition
        ))
    }

    /// Runs the motion search: the candidates in order, each judged by `oracle` (which
    /// returns its own result with the judgement), until one is accepted or `max_motions`
    /// were judged; a composition whose contact search was exhausted is not tried again with
    /// shorter static phases. Returns the record and the kept candidate with its scenario and result.
    pub fn search<T, E>(
        &self,
        mut oracle: impl FnMut(&Scenario) -> Result<(T, Judgement), E>,
    ) -> Result<(MotionSearch, Option<Kept<T>>), E> {
        let started = Instant::now();
        let mut record = MotionSearch {
            candidates: 0,
            tried: Vec::new(),
            chosen: None,
            unreachable: None,
            evaluations: 0,
            time_s: 0.0,
        };
        let candidates = match self.candidates() {
            Ok(c) => c,
            Err(why) => {
                record.unreachable = Some(why);
                return Ok((record, None));
            }
        };
        record.candidates = candidates.len();
        let mut kept: Option<(f64, Kept<T>)> = None;
        // Compositions whose every contact sequence failed with static phases at least this
        // long: a plan with shorter ones would be one of those, holding the extra static modes.
        let mut exhausted: Vec<(Composition, usize)> = Vec::new();
        let mut judged = 0;
        for c in candidates {
            if judged == self.spec.max_motions {
                break;
            }
            let hopeless = exhausted
                .iter()
                .any(|(comp, s)| *comp == c.composition && c.static_steps <= *s);
            if hopeless {
                continue;
            }
            judged += 1;
            let steps = c.composition.segments.len() * (c.static_steps + self.timing.moving_steps);
            let mut tried = MotionTried {
                motion: c.composition.to_string(),
                segments: c.composition.segments.len(),
                static_steps: c.static_steps,
                steps,
                planned: false,
                accepted: false,
                exhausted: false,
                evaluations: 0,
                plan_time_s: 0.0,
                outcome: String::new(),
            };
            let scenario = match self.scenario(&c) {
                Ok(s) => s,
                Err(e) => {
                    tried.outcome = format!("not a valid motion: {e}");
                    record.tried.push(tried);
                    continue;
                }
            };
            let (result, j) = oracle(&scenario)?;
            if j.exhausted {
                exhausted.push((c.composition.clone(), c.static_steps));
            }
            record.evaluations += j.evaluations;
            tried.planned = j.planned;
            tried.accepted = j.accepted;
            tried.exhausted = j.exhausted;
            tried.evaluations = j.evaluations;
            tried.plan_time_s = j.plan_time_s;
            tried.outcome = j.outcome.clone();
            record.tried.push(tried);
            let index = record.tried.len() - 1;
            let score = if j.accepted {
                f64::NEG_INFINITY
            } else {
                j.score
            };
            let better = j.planned && kept.as_ref().is_none_or(|(s, _)| score < *s);
            if better {
                record.chosen = Some(index);
                kept = Some((
                    score,
                    Kept {
                        candidate: c,
                        scenario,
                        result,
                    },
                ));
            }
            if j.accepted {
                break;
            }
        }
        record.time_s = started.elapsed().as_secs_f64();
        Ok((record, kept.map(|(_, k)| k)))
    }
}

/// The candidate motion a search kept, with its scenario and the oracle's result.
#[derive(Debug, Clone)]
pub struct Kept<T> {
    /// The motion.
    pub candidate: Candidate,
    /// Its scenario.
    pub scenario: Scenario,
    /// What the oracle returned for it.
    pub result: T,
}

/// A `[[motion.segment]]` entry.
fn segment_table(s: &SegmentSpec) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("primitive".into(), format!("{:?}", s.primitive).into());
    let array = |v: [f64; 3]| toml::Value::Array(v.iter().map(|x| round(*x).into()).collect());
    if let Some(o) = s.offset_m {
        t.insert("offset_m".into(), array(o));
    }
    if let Some(r) = s.rotation_deg {
        t.insert("rotation_deg".into(), array(r));
    }
    toml::Value::Table(t)
}

/// The value as computed (TOML keeps every bit, so the file plans exactly as the search
/// did), −0 written as 0.
fn round(x: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x }
}
