//! Self-play data collection (paper III-A-5, SPEC §5) into versioned JSON-lines files.
//!
//! PVMCTS runs in training mode (guided by the untrained guide, or by a model in a later round)
//! on random SC composites; every expanded node of each tree is one sample (with
//! [`CollectSettings::paths`] also every other state on a feasible evaluated sequence), and a
//! collection cut short resumes.
//!
//! A sample is the state (modes chosen so far), its goal λ_n, its legal actions, the policy
//! target (the children's visit counts, normalised), the value target (the node's mean backed-up
//! value Q) and the reward: the best reward of any evaluated sequence through the state. A
//! sample is positive when that reward is above zero, i.e. the state has a feasible completion,
//! and exhausted when the search settled every completion of it; a sample neither positive nor
//! exhausted is one the budget ran out on ([`Sample::label`]).

use super::completion::Label;
use super::error::{DataFault, LearnError};
use super::features::{ActionSpace, GOAL_FEATURES, goal_features};
use super::model::{Learned, check_hand, load_guide};
use super::records::CollectSettings;
use super::tasks::composite_task;
use crate::plan::Problem;
use crate::plan::mcts::{Exploration, MctsSettings, NodeRecord, Search, SearchOutcome};
use crate::plan::modes::Mode;
use crate::plan::policy::{PolicyValue, Uniform, intermediate_goal};
use crate::pool;
use crate::scenario::Inputs;
use crate::scenario::MAX_STEPS;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap, HashSet};
use std::fs::File;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The dataset format this version writes and reads.
pub const DATA_FORMAT: &str = "dexplan.data/1";

/// One training sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    /// Indices of the modes chosen so far.
    pub modes: Vec<u8>,
    /// The goal features of λ_n.
    pub goal: [f64; GOAL_FEATURES],
    /// Indices of the legal actions.
    pub legal: Vec<u8>,
    /// Policy target over `legal` (sums to 1); empty when the node's children were never
    /// visited and no feasible completion is known.
    pub policy: Vec<f32>,
    /// Value target: the node's mean backed-up value Q ∈ [0, 1].
    pub value: f32,
    /// Best reward of an evaluated sequence through this state (0: none feasible).
    pub reward: f32,
    /// Whether the search settled every completion of the state (each evaluated, or through a
    /// mode that failed a per-mode test); absent (false) in files written before it was kept.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub exhausted: bool,
}

impl Sample {
    /// Whether the state has a known feasible completion.
    pub fn positive(&self) -> bool {
        self.reward > 0.0
    }

    /// What the search that made the sample knows of the state's completions: feasible (one
    /// was found), infeasible (every one settled, none feasible) or unknown (the budget ended
    /// first: the sample's negative label then only says none was found).
    pub fn label(&self) -> Label {
        match (self.positive(), self.exhausted) {
            (true, _) => Label::Feasible,
            (false, true) => Label::Infeasible,
            (false, false) => Label::Unknown,
        }
    }
}

/// The samples of one task's search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskRecord {
    /// Task number i (motion seed `seed + i`).
    pub index: usize,
    /// Steps T.
    pub steps: usize,
    /// Fingers of the hand.
    pub fingers: usize,
    /// Regions of the object.
    pub regions: usize,
    /// Steps h between the two poses of the goal λ_n.
    pub goal_horizon: usize,
    /// Evaluations the search used.
    pub evaluations: usize,
    /// Feasible sequences it found.
    pub feasible: usize,
    /// Wall time of the search [s].
    pub time_s: f64,
    /// The samples.
    pub samples: Vec<Sample>,
}

/// Largest goal feature a sample may hold: the features are positions [m] and rotation
/// vectors [rad] of a motion on a table, and their squares must stay finite in training.
const MAX_GOAL_FEATURE: f64 = 1e3;

impl TaskRecord {
    /// Every count, index and number of the task and its samples in range and consistent with
    /// each other; on failure the field and why.
    fn check(&self) -> Result<(), (String, String)> {
        let fault = |field: &str, reason: String| Err((field.to_string(), reason));
        if let Err((field, why)) = check_hand(self.fingers, self.regions) {
            return fault(field, why.to_string());
        }
        if !(1..=MAX_STEPS).contains(&self.steps) {
            return fault(
                "steps",
                format!("{} is outside 1..={MAX_STEPS}", self.steps),
            );
        }
        if !(1..=self.steps).contains(&self.goal_horizon) {
            let why = format!(
                "{} is outside 1..={} (the steps)",
                self.goal_horizon, self.steps
            );
            return fault("goal_horizon", why);
        }
        if !(self.time_s.is_finite() && self.time_s >= 0.0) {
            return fault("time_s", format!("{} is not a duration", self.time_s));
        }
        let actions = ActionSpace::new(self.fingers, self.regions).len();
        for (j, s) in self.samples.iter().enumerate() {
            s.check(actions, self.steps)
                .map_err(|(field, why)| (format!("samples[{j}].{field}"), why))?;
        }
        Ok(())
    }
}

impl Sample {
    /// The sample's indices below `actions`, at most `steps` modes chosen, the legal actions
    /// distinct and ascending, the policy a distribution over them, the goal finite, value and
    /// reward in [0, 1]; on failure the field and why.
    pub(super) fn check(&self, actions: usize, steps: usize) -> Result<(), (String, String)> {
        let fault = |field: String, reason: String| Err((field, reason));
        if self.modes.len() > steps {
            return fault(
                "modes".into(),
                format!("{} modes in {steps} steps", self.modes.len()),
            );
        }
        for (name, list) in [("modes", &self.modes), ("legal", &self.legal)] {
            if let Some(k) = list.iter().position(|&m| m as usize >= actions) {
                let why = format!("{} is not one of the {actions} modes", list[k]);
                return fault(format!("{name}[{k}]"), why);
            }
        }
        if let Some(k) = self.legal.windows(2).position(|w| w[0] >= w[1]) {
            return fault(format!("legal[{}]", k + 1), "not ascending".into());
        }
        if let Some(k) = self
            .goal
            .iter()
            .position(|v| !(-MAX_GOAL_FEATURE..=MAX_GOAL_FEATURE).contains(v))
        {
            let why = format!(
                "{} is not finite or outside ±{MAX_GOAL_FEATURE}",
                self.goal[k]
            );
            return fault(format!("goal[{k}]"), why);
        }
        if !self.policy.is_empty() {
            if self.policy.len() != self.legal.len() {
                let why = format!(
                    "{} values for {} legal actions",
                    self.policy.len(),
                    self.legal.len()
                );
                return fault("policy".into(), why);
            }
            let sum: f64 = self.policy.iter().map(|&p| p as f64).sum();
            let each = self.policy.iter().all(|p| p.is_finite() && *p >= 0.0);
            if !each || (sum - 1.0).abs() > 1e-3 {
                return fault("policy".into(), format!("not a distribution (sum {sum})"));
            }
        }
        for (name, v) in [("value", self.value), ("reward", self.reward)] {
            if !(0.0..=1.0).contains(&v) {
                return fault(name.into(), format!("{v} is outside [0, 1]"));
            }
        }
        Ok(())
    }
}

/// The first line of a dataset file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    settings: CollectSettings,
    /// Digests of the base scenario and the model file (absent in files of earlier versions).
    #[serde(default)]
    inputs: Option<Inputs>,
    /// Whether the samples say which states the search settled ([`Sample::exhausted`]; absent,
    /// false, in files of earlier versions, whose every sample reads as not settled).
    #[serde(default)]
    settled: bool,
}

/// A dataset read back: its settings and the tasks in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The file it was read from, as given (named in errors and in the model's record).
    pub file: PathBuf,
    /// How it was collected.
    pub settings: CollectSettings,
    /// Whether its samples say which states the search settled (files of earlier versions do
    /// not: none of their samples is marked exhausted).
    pub settled: bool,
    /// The tasks collected so far.
    pub tasks: Vec<TaskRecord>,
}

/// A sample with the motion seed of its task (the split of training keeps a motion on one side).
#[derive(Debug, Clone, Copy)]
pub struct MotionSample<'a> {
    /// The motion seed of the sample's task.
    pub motion: u64,
    /// The sample.
    pub sample: &'a Sample,
}

impl Dataset {
    /// Reads a dataset file; a cut-off last line (a collection killed while writing) is
    /// ignored, any other bad line is an error naming the line.
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let mut file = DataFile::read(path)?;
        file.tasks.sort_by_key(|t| t.index);
        Ok(Self {
            file: path.to_path_buf(),
            settings: file.header.settings,
            settled: file.header.settled,
            tasks: file.tasks,
        })
    }

    /// Every sample with the motion seed of its task.
    pub fn samples(&self) -> impl Iterator<Item = MotionSample<'_>> + Clone {
        let seed = self.settings.seed;
        self.tasks.iter().flat_map(move |t| {
            t.samples.iter().map(move |sample| MotionSample {
                motion: seed.wrapping_add(t.index as u64),
                sample,
            })
        })
    }
}

/// The error for a dataset of an earlier version, whose samples do not say which states their
/// search settled, where that is needed.
pub(super) fn unsettled(path: &Path) -> LearnError {
    LearnError::Data {
        file: path.to_path_buf(),
        line: 1,
        reason: DataFault::Field {
            field: "settled".into(),
            reason: "absent: written by a version that did not mark the states its searches \
                     settled; collect it again with --fresh"
                .into(),
        },
    }
}

/// A dataset file as parsed: the header, the complete task lines, and the byte length of the
/// good part (where a resumed collection goes on writing).
struct DataFile {
    header: Header,
    tasks: Vec<TaskRecord>,
    good_bytes: u64,
}

impl DataFile {
    fn read(path: &Path) -> Result<Self, LearnError> {
        let bytes = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
        let ends_complete = bytes.last() == Some(&b'\n');
        let lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
        let lines = match ends_complete {
            true => &lines[..lines.len() - 1],
            false => &lines[..],
        };
        let bad = |line: usize, reason: DataFault| LearnError::Data {
            file: path.to_path_buf(),
            line,
            reason,
        };
        let first = lines.first().ok_or_else(|| bad(1, DataFault::Empty))?;
        let header: Header = serde_json::from_slice(first).map_err(|e| bad(1, e.into()))?;
        if header.format != DATA_FORMAT {
            let found = header.format.clone();
            let reads = DATA_FORMAT;
            return Err(bad(1, DataFault::OtherFormat { found, reads }));
        }
        let mut good_bytes = first.len() as u64 + 1;
        let mut tasks = Vec::new();
        let count = lines.len();
        for (i, line) in lines.iter().enumerate().skip(1) {
            if line.is_empty() {
                continue;
            }
            match serde_json::from_slice::<TaskRecord>(line) {
                Ok(t) => {
                    t.check().map_err(|(field, reason)| {
                        bad(i + 1, DataFault::Field { field, reason })
                    })?;
                    tasks.push(t);
                    good_bytes += line.len() as u64 + 1;
                }
                // A last line without its newline is a write that was cut off.
                Err(_) if i + 1 == count && !ends_complete => break,
                Err(e) if i + 1 == count => return Err(bad(i + 1, DataFault::BadLastLine(e))),
                Err(e) => return Err(bad(i + 1, e.into())),
            }
        }
        Ok(Self {
            header,
            tasks,
            good_bytes,
        })
    }
}

/// Replaces the first line of a dataset file (atomically: an interrupted rewrite of a large
/// dataset must not lose it).
fn rewrite_header(path: &Path, header: &Header) -> Result<(), LearnError> {
    let text = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    let rest = text
        .iter()
        .position(|&b| b == b'\n')
        .map_or(&[][..], |i| &text[i + 1..]);
    let mut out = serde_json::to_vec(header).expect("the header serialises");
    out.push(b'\n');
    out.extend_from_slice(rest);
    crate::atomic::write(path, out).map_err(|e| LearnError::io(path, e))
}

/// The best reward of an evaluated sequence through a state, and the next mode it takes.
#[derive(Debug, Clone, Copy)]
struct BestThrough {
    /// The reward (0: none feasible).
    reward: f64,
    /// Action index of the mode the sequence takes next.
    next: usize,
}

/// [`BestThrough`] of every prefix of the evaluated sequences.
fn best_through<'o>(
    outcome: &'o SearchOutcome,
    space: &ActionSpace,
) -> HashMap<&'o [Mode], BestThrough> {
    let mut best: HashMap<&[Mode], BestThrough> = HashMap::new();
    for e in &outcome.evaluated {
        let (seq, r) = (&e.sequence, &e.reward);
        for k in 0..seq.modes.len() {
            let next = space.index(&seq.modes[k]).unwrap_or(0);
            let e = best
                .entry(&seq.modes[..k])
                .or_insert(BestThrough { reward: 0.0, next });
            if *r > e.reward {
                *e = BestThrough { reward: *r, next };
            }
        }
    }
    best
}

/// The sample of one expanded node; `None` if a mode is outside the action space.
fn sample_of(
    problem: &Problem,
    node: &NodeRecord,
    best: &HashMap<&[Mode], BestThrough>,
    space: &ActionSpace,
) -> Option<Sample> {
    let modes = space.indices(&node.chosen)?;
    let BestThrough { reward, next } =
        best.get(node.chosen.as_slice())
            .copied()
            .unwrap_or(BestThrough {
                reward: 0.0,
                next: 0,
            });
    let total: f64 = node.child_visits.iter().sum();
    let policy = if total > 0.0 {
        node.child_visits
            .iter()
            .map(|v| (v / total) as f32)
            .collect()
    } else if reward > 0.0 {
        node.legal
            .iter()
            .map(|&a| if a == next { 1.0 } else { 0.0 })
            .collect()
    } else {
        Vec::new()
    };
    let value = if node.visits > 0.0 {
        (node.value_sum / node.visits).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let horizon = problem.settings().mcts.goal_horizon;
    let goal = intermediate_goal(&problem.task, node.chosen.len(), horizon);
    Some(Sample {
        modes: modes.iter().map(|&m| m as u8).collect(),
        goal: goal_features(&goal),
        legal: node.legal.iter().map(|&a| a as u8).collect(),
        policy,
        value: value as f32,
        reward: reward as f32,
        exhausted: node.exhausted,
    })
}

/// The samples of one search: every expanded node and, with `paths`, every other state on a
/// feasible evaluated sequence ([`CollectSettings::paths`]).
fn samples_of(problem: &Problem, search: &Search, space: &ActionSpace, paths: bool) -> Vec<Sample> {
    let outcome = search.outcome();
    let best = best_through(&outcome, space);
    let nodes = search.expanded_nodes();
    let mut samples: Vec<Sample> = (nodes.iter())
        .filter_map(|node| sample_of(problem, node, &best, space))
        .collect();
    if paths {
        let mut seen: HashSet<&[Mode]> = nodes.iter().map(|n| n.chosen.as_slice()).collect();
        for e in outcome.evaluated.iter().filter(|e| e.feasible) {
            let modes = &e.sequence.modes;
            for k in 1..modes.len() {
                if seen.insert(&modes[..k]) {
                    samples.extend(path_sample(problem, search, &modes[..k], &best, space));
                }
            }
        }
    }
    samples
}

/// The sample of a state on a feasible evaluated sequence that the tree did not expand;
/// `None` if a mode is outside the action space.
fn path_sample(
    problem: &Problem,
    search: &Search,
    chosen: &[Mode],
    best: &HashMap<&[Mode], BestThrough>,
    space: &ActionSpace,
) -> Option<Sample> {
    let BestThrough { reward, next } = *best.get(chosen)?;
    let node = NodeRecord {
        chosen: chosen.to_vec(),
        legal: search.legal_known(chosen),
        child_visits: Vec::new(),
        visits: 0.0,
        value_sum: 0.0,
        exhausted: false,
    };
    (reward > 0.0 && node.legal.contains(&next))
        .then(|| sample_of(problem, &node, best, space))
        .flatten()
}

/// Runs the training-mode search on task `index` guided by `guide` and returns its samples.
pub fn collect_task(
    settings: &CollectSettings,
    index: usize,
    guide: &dyn PolicyValue,
) -> Result<TaskRecord, LearnError> {
    let seed = settings.seed.wrapping_add(index as u64);
    let problem = composite_task(
        &settings.scenario,
        settings.mix(),
        settings.segments_of(index),
        seed,
    )?;
    let task = &problem.task;
    let space = ActionSpace::new(task.fingers.len(), task.regions.len());
    let mcts = MctsSettings {
        budget: settings.budget,
        seed,
        threads: 1,
        ..problem.settings().mcts.clone()
    };
    let t0 = Instant::now();
    let mut search = Search::new(&problem, guide, mcts)
        .with_exploration(Exploration::Softmax {
            temperature: settings.temperature,
        })
        .evaluation_only();
    while search.next_feasible().is_some() {}
    let time_s = t0.elapsed().as_secs_f64();
    Ok(TaskRecord {
        index,
        steps: task.trajectory.len(),
        fingers: task.fingers.len(),
        regions: task.regions.len(),
        goal_horizon: problem.settings().mcts.goal_horizon,
        evaluations: search.outcome().evaluations,
        feasible: search.feasible_found(),
        time_s,
        samples: samples_of(&problem, &search, &space, settings.paths),
    })
}

/// The dataset file a collection appends to, and the tasks it holds already.
struct Appender<'p> {
    path: &'p Path,
    file: File,
    have: BTreeSet<usize>,
}

impl<'p> Appender<'p> {
    /// Opens `path` for `settings`: resumes it when it exists (and not `fresh`), else starts
    /// it with the header.
    fn open(settings: &CollectSettings, path: &'p Path, fresh: bool) -> Result<Self, LearnError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
        }
        let inputs = Inputs::of(&settings.scenario, settings.model.as_deref())
            .map_err(|e| LearnError::io(settings.model.as_deref().unwrap_or(Path::new("")), e))?;
        let header = Header {
            format: DATA_FORMAT.into(),
            settings: settings.clone(),
            inputs: Some(inputs),
            settled: true,
        };
        if path.exists() && !fresh {
            return Self::resume(path, &header);
        }
        let mut file = File::create(path).map_err(|e| LearnError::io(path, e))?;
        let line = serde_json::to_string(&header).expect("the header serialises");
        writeln!(file, "{line}").map_err(|e| LearnError::io(path, e))?;
        Ok(Self {
            path,
            file,
            have: BTreeSet::new(),
        })
    }

    /// Keeps the complete tasks of a file collected with the same settings (the number of
    /// tasks may grow), drops a cut-off last line, and goes on at the end.
    fn resume(path: &'p Path, header: &Header) -> Result<Self, LearnError> {
        let old = DataFile::read(path)?;
        let same = CollectSettings {
            tasks: header.settings.tasks,
            ..old.header.settings.clone()
        };
        if same != header.settings {
            return Err(LearnError::Data {
                file: path.to_path_buf(),
                line: 1,
                reason: DataFault::OtherSettings,
            });
        }
        let changed = match (&old.header.inputs, &header.inputs) {
            (Some(then), Some(now)) => now.changed(then),
            _ => Some("inputs it did not record (an earlier dexplan)"),
        };
        if let Some(changed) = changed {
            return Err(LearnError::Data {
                file: path.to_path_buf(),
                line: 1,
                reason: DataFault::OtherInputs(changed),
            });
        }
        if old.header.settled != header.settled {
            // Its tasks would be a mix of marked and unmarked samples.
            return Err(unsettled(path));
        }
        if old.header.settings.tasks != header.settings.tasks {
            // Rewrite the header so the file says how many tasks it was asked for.
            rewrite_header(path, header)?;
        }
        let have = old.tasks.iter().map(|t| t.index).collect();
        let good_bytes = DataFile::read(path)?.good_bytes;
        let io = |e| LearnError::io(path, e);
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        file.set_len(good_bytes).map_err(io)?;
        file.seek(std::io::SeekFrom::End(0)).map_err(io)?;
        Ok(Self { path, file, have })
    }

    /// Writes one task's line in one write and flushes it to disk.
    fn append(&mut self, record: &TaskRecord) -> Result<(), LearnError> {
        let line = serde_json::to_string(record).expect("a task record serialises");
        self.file
            .write_all(format!("{line}\n").as_bytes())
            .and_then(|_| self.file.sync_data())
            .map_err(|e| LearnError::io(self.path, e))
    }
}

/// The guide of the searches: the settings' model (checked against the first task) or the
/// untrained one.
fn collection_guide(settings: &CollectSettings) -> Result<Option<Learned>, LearnError> {
    let Some(path) = &settings.model else {
        return Ok(None);
    };
    let probe = composite_task(
        &settings.scenario,
        settings.mix(),
        settings.segments,
        settings.seed,
    )?;
    load_guide(path, &[&probe]).map(Some)
}

/// Collects `settings.tasks` tasks into `out` with `workers` searches in parallel, calling
/// `done` after each task is written. An existing file with the same settings (the number of
/// tasks aside) is resumed: its tasks are kept and skipped, a cut-off last line dropped; with
/// other settings it is refused unless `fresh`. Returns the number of tasks collected by this
/// call.
pub fn collect(
    settings: &CollectSettings,
    out: &Path,
    workers: usize,
    fresh: bool,
    done: &mut dyn FnMut(&TaskRecord),
) -> Result<usize, LearnError> {
    settings.validate()?;
    let mut appender = Appender::open(settings, out, fresh)?;
    let learned = collection_guide(settings)?;
    let guide: &dyn PolicyValue = match &learned {
        Some(l) => l,
        None => &Uniform,
    };
    let todo: Vec<usize> = (0..settings.tasks)
        .filter(|i| !appender.have.contains(i))
        .collect();
    let mut written = 0;
    let work = |&index: &usize| collect_task(settings, index, guide);
    pool::run(&todo, workers, work, |_, result| {
        let record = result?;
        appender.append(&record)?;
        done(&record);
        written += 1;
        Ok::<(), LearnError>(())
    })?;
    Ok(written)
}
