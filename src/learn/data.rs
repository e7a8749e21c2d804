//! Self-play data collection (paper III-A-5, SPEC §5): PVMCTS in training mode (guided by the
//! untrained guide, or by a model in a later round) on random SC composites, every expanded node of each tree one sample, written as a versioned JSON-lines
//! file that a collection cut short resumes.
//!
//! A sample is the state (modes chosen so far), its goal λ_n, its legal actions, the policy
//! target (the children's visit counts, normalised), the value target (the node's mean backed-up
//! value Q) and the reward: the best reward of any evaluated sequence through the state. A
//! sample is positive when that reward is above zero, i.e. the state has a feasible completion.

use super::LearnError;
use super::features::{ActionSpace, GOAL_FEATURES, goal_features};
use super::model::{Learned, Model};
use super::tasks::{TEST_SEED_BASE, composite_task};
use crate::plan::Problem;
use crate::plan::mcts::{Exploration, MctsSettings, Search};
use crate::plan::modes::Mode;
use crate::plan::policy::{PolicyValue, Uniform, intermediate_goal};
use crate::settings::{Invalid, at_least_one, positive};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// The dataset format this version writes and reads.
pub const DATA_FORMAT: &str = "dexplan.data/1";

/// What a collection does; stored in the dataset's first line (a resumed collection must match).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectSettings {
    /// The base scenario (only its motion is replaced).
    pub scenario: PathBuf,
    /// Number of tasks; task i uses the motion seed `seed + i`.
    pub tasks: usize,
    /// SC segments per task (2 gives the paper's T = 96).
    pub segments: usize,
    /// Evaluations per search (SPEC: 200).
    pub budget: usize,
    /// First motion seed; also the search seed of task i is `seed + i`.
    pub seed: u64,
    /// Temperature τ of the softmax(U/τ) selection (the authors' 0.1).
    pub temperature: f64,
    /// The model guiding the searches (a later self-play round); none: the untrained guide.
    #[serde(default)]
    pub model: Option<PathBuf>,
}

impl Default for CollectSettings {
    fn default() -> Self {
        Self {
            scenario: PathBuf::from(super::tasks::COLLECT_SCENARIO),
            tasks: 300,
            segments: 2,
            budget: 200,
            seed: 0,
            temperature: 0.1,
            model: None,
        }
    }
}

impl CollectSettings {
    /// Checks every value; on failure the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        at_least_one("tasks", self.tasks)?;
        at_least_one("segments", self.segments)?;
        at_least_one("budget", self.budget)?;
        positive("temperature", self.temperature)?;
        if self.seed.saturating_add(self.tasks as u64) > TEST_SEED_BASE {
            return Err(Invalid::new(
                "seed",
                format!("seeds from {TEST_SEED_BASE} on are kept for test tasks"),
            ));
        }
        Ok(())
    }
}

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
}

impl Sample {
    /// Whether the state has a known feasible completion.
    pub fn positive(&self) -> bool {
        self.reward > 0.0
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    settings: CollectSettings,
}

/// A dataset read back: its settings and the tasks in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// How it was collected.
    pub settings: CollectSettings,
    /// The tasks collected so far.
    pub tasks: Vec<TaskRecord>,
}

impl Dataset {
    /// Reads a dataset file; a cut-off last line (a collection killed while writing) is
    /// ignored, any other bad line is an error naming the line.
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let (header, tasks, _) = read_lines(path)?;
        let mut tasks = tasks;
        tasks.sort_by_key(|t| t.index);
        Ok(Self {
            settings: header.settings,
            tasks,
        })
    }

    /// Every sample with the motion seed of its task.
    pub fn samples(&self) -> impl Iterator<Item = (u64, &Sample)> + Clone {
        let seed = self.settings.seed;
        self.tasks
            .iter()
            .flat_map(move |t| t.samples.iter().map(move |s| (seed + t.index as u64, s)))
    }
}

/// Parses a dataset file: the header, the complete task lines, and the byte length of the
/// good part (where a resumed collection goes on writing).
fn read_lines(path: &Path) -> Result<(Header, Vec<TaskRecord>, u64), LearnError> {
    let file = std::fs::File::open(path).map_err(|e| LearnError::io(path, e))?;
    let reader = std::io::BufReader::new(file);
    let mut lines = Vec::new();
    for line in reader.split(b'\n') {
        lines.push(line.map_err(|e| LearnError::io(path, e))?);
    }
    let bad = |line: usize, reason: String| LearnError::Data {
        file: path.to_path_buf(),
        line,
        reason,
    };
    let first = lines
        .first()
        .ok_or_else(|| bad(1, "empty file: no header".into()))?;
    let header: Header = serde_json::from_slice(first).map_err(|e| bad(1, e.to_string()))?;
    if header.format != DATA_FORMAT {
        return Err(bad(
            1,
            format!(
                "format `{}`, this dexplan reads `{DATA_FORMAT}`",
                header.format
            ),
        ));
    }
    let mut good = first.len() as u64 + 1;
    let mut tasks = Vec::new();
    let count = lines.len();
    for (i, line) in lines.iter().enumerate().skip(1) {
        if line.is_empty() {
            continue;
        }
        match serde_json::from_slice::<TaskRecord>(line) {
            Ok(t) => {
                tasks.push(t);
                good += line.len() as u64 + 1;
            }
            // A last line without its newline is a write that was cut off.
            Err(_) if i + 1 == count => break,
            Err(e) => return Err(bad(i + 1, e.to_string())),
        }
    }
    Ok((header, tasks, good))
}

/// Replaces the first line of a dataset file.
fn rewrite_header(path: &Path, header: &Header) -> Result<(), LearnError> {
    let text = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    let rest = text
        .iter()
        .position(|&b| b == b'\n')
        .map_or(&[][..], |i| &text[i + 1..]);
    let mut out = serde_json::to_vec(header).expect("the header serialises");
    out.push(b'\n');
    out.extend_from_slice(rest);
    std::fs::write(path, out).map_err(|e| LearnError::io(path, e))
}

/// The samples of one search: every expanded node.
fn samples_of(problem: &Problem, search: &Search, space: &ActionSpace) -> Vec<Sample> {
    let task = &problem.task;
    let outcome = search.outcome();
    // Best reward of an evaluated sequence through each prefix, and the next mode it takes.
    let mut best: HashMap<&[Mode], (f64, usize)> = HashMap::new();
    for e in &outcome.evaluated {
        let (seq, r) = (&e.sequence, &e.reward);
        for k in 0..seq.modes.len() {
            let next = space.index(&seq.modes[k]).unwrap_or(0);
            let e = best.entry(&seq.modes[..k]).or_insert((0.0, next));
            if *r > e.0 {
                *e = (*r, next);
            }
        }
    }
    let horizon = problem.settings().mcts.goal_horizon;
    search
        .expanded_nodes()
        .into_iter()
        .filter_map(|node| {
            let modes = space.indices(&node.chosen)?;
            let (reward, next) = best
                .get(node.chosen.as_slice())
                .copied()
                .unwrap_or((0.0, 0));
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
            Some(Sample {
                modes: modes.iter().map(|&m| m as u8).collect(),
                goal: goal_features(&intermediate_goal(task, node.chosen.len(), horizon)),
                legal: node.legal.iter().map(|&a| a as u8).collect(),
                policy,
                value: value as f32,
                reward: reward as f32,
            })
        })
        .collect()
}

/// Runs the training-mode search on task `index` guided by `guide` and returns its samples.
pub fn collect_task(
    settings: &CollectSettings,
    index: usize,
    guide: &dyn PolicyValue,
) -> Result<TaskRecord, LearnError> {
    let seed = settings.seed + index as u64;
    let problem = composite_task(&settings.scenario, settings.segments, seed)?;
    let task = &problem.task;
    let space = ActionSpace::new(task.fingers.len(), task.regions.len());
    let mcts = MctsSettings {
        budget: settings.budget,
        seed,
        threads: 1,
        ..problem.settings().mcts.clone()
    };
    let t0 = Instant::now();
    let mut search = Search::new(&problem, guide, mcts).with_exploration(Exploration::Softmax {
        temperature: settings.temperature,
    });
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
        samples: samples_of(&problem, &search, &space),
    })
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
    settings
        .validate()
        .map_err(|Invalid { field, reason }| LearnError::Settings { field, reason })?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    }
    let header = Header {
        format: DATA_FORMAT.into(),
        settings: settings.clone(),
    };
    let mut have = BTreeSet::new();
    let mut file = if out.exists() && !fresh {
        let (old, tasks, _) = read_lines(out)?;
        // The number of tasks may grow; everything else must match.
        let same = CollectSettings {
            tasks: settings.tasks,
            ..old.settings.clone()
        };
        if same != *settings {
            return Err(LearnError::Data {
                file: out.to_path_buf(),
                line: 1,
                reason: "collected with other settings; pass --fresh to start over".into(),
            });
        }
        if old.settings.tasks != settings.tasks {
            // Rewrite the header so the file says how many tasks it was asked for.
            rewrite_header(out, &header)?;
        }
        have.extend(tasks.iter().map(|t| t.index));
        let (_, _, good) = read_lines(out)?;
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(|e| LearnError::io(out, e))?;
        f.set_len(good).map_err(|e| LearnError::io(out, e))?;
        let mut f = f;
        use std::io::Seek;
        f.seek(std::io::SeekFrom::End(0))
            .map_err(|e| LearnError::io(out, e))?;
        f
    } else {
        let mut f = std::fs::File::create(out).map_err(|e| LearnError::io(out, e))?;
        let line = serde_json::to_string(&header).expect("the header serialises");
        writeln!(f, "{line}").map_err(|e| LearnError::io(out, e))?;
        f
    };
    let learned = match &settings.model {
        Some(path) => {
            let model = Model::load(path)?;
            let probe = composite_task(&settings.scenario, settings.segments, settings.seed)?;
            model.check_task(&probe, path)?;
            Some(Learned::new(model, "trained")?)
        }
        None => None,
    };
    let guide: &dyn PolicyValue = match &learned {
        Some(l) => l,
        None => &Uniform,
    };
    let todo: Vec<usize> = (0..settings.tasks).filter(|i| !have.contains(i)).collect();
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (send, receive) = std::sync::mpsc::channel();
    let mut written = 0;
    std::thread::scope(|scope| -> Result<(), LearnError> {
        for _ in 0..workers.max(1) {
            let send = send.clone();
            let (todo, next, stop) = (&todo, &next, &stop);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = todo.get(k) else { break };
                    if send.send(collect_task(settings, index, guide)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(send);
        for result in receive {
            let record = match result {
                Ok(r) => r,
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            };
            let line = serde_json::to_string(&record).expect("a task record serialises");
            let write = writeln!(file, "{line}").and_then(|_| file.flush());
            if let Err(e) = write {
                stop.store(true, Ordering::Relaxed);
                return Err(LearnError::io(out, e));
            }
            written += 1;
            done(&record);
        }
        Ok(())
    })?;
    Ok(written)
}
