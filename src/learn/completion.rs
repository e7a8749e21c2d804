//! Labels that mean the same at every task length: a state is positive when a search of its
//! completions finds a feasible one, negative when that search proves none exists.
//!
//! A dataset's own label (positive when the training-mode search happened to evaluate a
//! feasible sequence through the state) says as much about the budget as about the state: on a
//! long task 200 evaluations reach few of the states that have a feasible completion. Here a
//! few states of each task are drawn at random from those the training-mode search expanded
//! (the states the guide is asked about), and each state the training-mode search did not
//! settle (found no feasible sequence through, nor evaluated or pruned every completion of)
//! gets its own search: the untrained search over the modes after it, the task's settings, a budget of
//! its own. It ends `Found` (positive), with every completion evaluated or through a mode
//! that failed a per-mode test (negative: the search's own proof), or out of budget (unknown).

use super::data::{Dataset, Sample};
use super::error::{DataFault, LearnError};
use super::features::{ActionSpace, GOAL_FEATURES};
use super::model::Learned;
use super::tasks::composite_task;
use crate::plan::mcts::{Search, SearchStatus};
use crate::plan::policy::Uniform;
use crate::pool;
use crate::settings::{Invalid, at_least_one};
use rand::SeedableRng;
use rand::seq::index::sample as draw;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How many states are labelled and how hard each is searched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompletionSettings {
    /// States drawn from each task (all of a task's states when it has fewer).
    pub states_per_task: usize,
    /// Evaluations of each state's completion search.
    pub budget: usize,
    /// Seed of the draw (mixed with each task's motion seed) and of the searches.
    pub seed: u64,
    /// Searches run at once.
    pub workers: usize,
}

impl CompletionSettings {
    /// Checks every value; on failure the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        at_least_one("states_per_task", self.states_per_task)?;
        at_least_one("complete_budget", self.budget)?;
        at_least_one("workers", self.workers)
    }
}

/// What a completion search found of a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    /// A feasible completion exists (found by the training-mode search or by this one).
    Feasible,
    /// None exists: the completion search evaluated or pruned every one.
    Infeasible,
    /// The completion search's budget ran out first.
    Unknown,
}

/// One labelled state (a line of `calibrate --labels-out`, read by `train-classifier`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labelled {
    /// Index of its dataset among those given.
    pub dataset: usize,
    /// Motion seed of its task.
    pub motion: u64,
    /// Steps T of its task.
    pub steps: usize,
    /// The modes chosen before it, as action indices.
    pub modes: Vec<u8>,
    /// Its raw goal features (as a dataset sample's).
    pub goal: [f64; GOAL_FEATURES],
    /// The legal actions there, ascending.
    pub legal: Vec<u8>,
    /// Planning steps of its task (modes of a complete sequence).
    pub planning_steps: usize,
    /// The classifier's logit of the state.
    pub logit: f64,
    /// The dataset's own label.
    pub tree_positive: bool,
    /// The completion label.
    pub label: Label,
    /// Evaluations its completion search spent (0 when the dataset's search settled it).
    pub evaluations: usize,
    /// The feasible sequence its completion search found (the state's modes first), as
    /// action indices; none when it found none or the dataset's search settled the state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion: Option<Vec<u8>>,
}

impl Labelled {
    /// How far through its task the state is: modes chosen over the task's planning steps.
    pub fn progress(&self) -> f64 {
        self.modes.len() as f64 / self.planning_steps.max(1) as f64
    }

    /// The state as a classifier training sample (positive when feasible; no policy target),
    /// none when its label is unknown.
    pub fn sample(&self) -> Option<Sample> {
        let reward = match self.label {
            Label::Feasible => 1.0,
            Label::Infeasible => 0.0,
            Label::Unknown => return None,
        };
        Some(Sample {
            reward,
            ..self.bare_sample()
        })
    }

    /// The state as a sample with reward 0 (negative), whatever its label.
    fn bare_sample(&self) -> Sample {
        Sample {
            modes: self.modes.clone(),
            goal: self.goal,
            legal: self.legal.clone(),
            policy: Vec::new(),
            value: 0.0,
            reward: 0.0,
            exhausted: self.label == Label::Infeasible,
        }
    }
}

/// Reads a labels file (`calibrate --labels-out`), one state a line; a line that is not one
/// is an error naming the file and the line.
pub fn read_labels(path: &Path) -> Result<Vec<Labelled>, LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    (text.lines().enumerate())
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            let bad = |reason| LearnError::Data {
                file: path.to_path_buf(),
                line: i + 1,
                reason,
            };
            let l: Labelled = serde_json::from_str(line).map_err(|e| bad(DataFault::Json(e)))?;
            let state = l.bare_sample();
            // Any action index a line can hold passes here; the model's own count is checked
            // where a model reads the labels.
            state
                .check(usize::from(u8::MAX) + 1, l.planning_steps)
                .map_err(|(field, reason)| bad(DataFault::Field { field, reason }))?;
            Ok(l)
        })
        .collect()
}

/// One state to label: its dataset, task and sample.
struct Job<'d> {
    dataset: usize,
    data: &'d Dataset,
    task: usize,
    sample: &'d Sample,
}

/// Draws `settings.states_per_task` states of every task of `datasets` and labels each (see
/// the module); `done` is called as each label comes in. The classifier's logit is `model`'s.
pub fn label_states(
    model: &Learned,
    datasets: &[Dataset],
    settings: &CompletionSettings,
    done: &mut dyn FnMut(&Labelled),
) -> Result<Vec<Labelled>, LearnError> {
    settings.validate()?;
    let mut jobs = Vec::new();
    for (dataset, data) in datasets.iter().enumerate() {
        for (task, record) in data.tasks.iter().enumerate() {
            let motion = data.settings.seed.wrapping_add(record.index as u64);
            let mut rng = ChaCha8Rng::seed_from_u64(settings.seed ^ motion);
            let n = record.samples.len();
            let mut picked = draw(&mut rng, n, settings.states_per_task.min(n)).into_vec();
            picked.sort_unstable();
            jobs.extend(picked.into_iter().map(|k| Job {
                dataset,
                data,
                task,
                sample: &record.samples[k],
            }));
        }
    }
    let mut out = vec![None; jobs.len()];
    let work = |job: &Job| label_one(model, job, settings);
    pool::run(&jobs, settings.workers, work, |i, result| {
        let labelled = result?;
        done(&labelled);
        out[i] = Some(labelled);
        Ok::<(), LearnError>(())
    })?;
    Ok(out.into_iter().flatten().collect())
}

/// Labels one state: as the dataset's search settled it (feasible or infeasible), else by a
/// search of its completions.
fn label_one(
    model: &Learned,
    job: &Job,
    settings: &CompletionSettings,
) -> Result<Labelled, LearnError> {
    let record = &job.data.tasks[job.task];
    let collected = &job.data.settings;
    let motion = collected.seed.wrapping_add(record.index as u64);
    let sample = job.sample;
    let problem = composite_task(
        &collected.scenario,
        collected.mix(),
        collected.segments_of(record.index),
        motion,
    )?;
    let planning_steps = problem.task.trajectory.modes();
    let space = ActionSpace::new(record.fingers, record.regions);
    let prefix = sample
        .modes
        .iter()
        .map(|&m| space.modes[m as usize].clone())
        .collect();
    let (label, evaluations, completion) = match sample.label() {
        known @ (Label::Feasible | Label::Infeasible) => (known, 0, None),
        Label::Unknown => {
            let mcts = crate::plan::mcts::MctsSettings {
                budget: settings.budget,
                seed: settings.seed ^ motion,
                threads: 1,
                ..problem.settings().mcts.clone()
            };
            let outcome = Search::stage(&problem, &Uniform, mcts, prefix, usize::MAX)
                .evaluation_only()
                .run();
            let label = match outcome.status {
                SearchStatus::Found => Label::Feasible,
                SearchStatus::NoLegalSequence => Label::Infeasible,
                SearchStatus::BudgetExhausted => Label::Unknown,
            };
            let found = (outcome.plan.filter(|_| label == Label::Feasible))
                .and_then(|p| space.indices(&p.sequence))
                .map(|a| a.into_iter().map(|a| a as u8).collect());
            (label, outcome.evaluations, found)
        }
    };
    Ok(Labelled {
        dataset: job.dataset,
        motion,
        steps: record.steps,
        modes: sample.modes.clone(),
        goal: sample.goal,
        legal: sample.legal.clone(),
        planning_steps,
        logit: model.feasibility_logit(&sample.modes, &sample.goal, &sample.legal),
        tree_positive: sample.positive(),
        label,
        evaluations,
        completion,
    })
}
