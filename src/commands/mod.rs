//! The work of every `dexplan` command as a library function with typed options, so a test or
//! another Rust program can run it; `src/cli/` only parses arguments into these options and
//! prints the results (each result type's `Display` is the text the command prints).

pub mod campaign;
pub mod learning;
pub mod planning;
pub mod simulation;
pub mod suite;
pub mod tables;

use crate::learn::LearnError;
use crate::plan::Problem;
use crate::plan::mcts::MctsSettings;
use crate::plan::plan_file::{ContactPlan, PlanFileError, PlanMismatch};
use crate::plan::policy::{PolicyValue, Uniform};
use crate::plan::sequence::SequenceError;
use crate::record::{RecordError, Recorder};
use crate::report::baseline::BaselineError;
use crate::report::plots::PlotError;
use crate::scenario::{Loaded, Scenario, ScenarioError, Suite};
use crate::settings::Invalid;
use crate::sim::SimError;
use crate::suite::RunError;
use std::path::{Path, PathBuf};

/// Why a command could not do its work.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// A scenario or suite file was refused.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A model or dataset file was refused, or learning failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// A plan file was refused.
    #[error(transparent)]
    PlanFile(#[from] PlanFileError),
    /// A plan made for another scenario.
    #[error("{plan}: the plan does not match {scenario}: {why}")]
    PlanMismatch {
        /// The plan file.
        plan: PathBuf,
        /// The scenario file.
        scenario: PathBuf,
        /// What differs.
        why: PlanMismatch,
    },
    /// A contact sequence that does not fit the task.
    #[error("--sequence {text:?}: {why}")]
    Sequence {
        /// The sequence as given.
        text: String,
        /// Why it does not fit.
        why: SequenceError,
    },
    /// A line of a sequences file that does not fit the task.
    #[error("{}:{line}: {why}", path.display())]
    SequenceLine {
        /// The sequences file.
        path: PathBuf,
        /// Its line (1-based).
        line: usize,
        /// Why it does not fit.
        why: SequenceError,
    },
    /// An input file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A command-line value that cannot be used.
    #[error("--{0}")]
    Option(Invalid),
    /// Planning or executing a scenario failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The simulator could not be made.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A recording could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The regression baseline could not be written.
    #[error(transparent)]
    Baseline(#[from] BaselineError),
    /// A campaign's lines file was refused or could not be written.
    #[error(transparent)]
    Campaign(Box<crate::campaign::run::CampaignError>),
    /// A line of a table's runs file that is not a run.
    #[error("{}:{line}: not a run of a table: {source}", path.display())]
    RunsLine {
        /// The runs file.
        path: PathBuf,
        /// Its line (1-based).
        line: usize,
        /// Why.
        source: serde_json::Error,
    },
    /// Two runs files without a run of the same T, task and search seed.
    #[error("{} and {}: no learned run of the first has a run of the same T, motion seed and search seed in the second", runs.display(), base.display())]
    NoPairs {
        /// The file of the learned runs.
        runs: PathBuf,
        /// The file compared against.
        base: PathBuf,
    },
    /// An output file could not be written or removed.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Overrides of a scenario's `[planner.mcts]` settings, and the guide of the search.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchOptions {
    /// Seed of the search (default: the scenario's).
    pub seed: Option<u64>,
    /// Evaluation budget (default: the scenario's).
    pub budget: Option<usize>,
    /// Evaluations run in parallel (default: the scenario's).
    pub threads: Option<usize>,
    /// A trained model to guide the search (default: the untrained search).
    pub model: Option<PathBuf>,
}

impl SearchOptions {
    /// The problem's search settings with these overrides, validated.
    pub fn settings(&self, problem: &Problem) -> Result<MctsSettings, CommandError> {
        self.overridden(&problem.settings().mcts)
    }

    /// `settings` with these overrides, validated.
    pub fn overridden(&self, settings: &MctsSettings) -> Result<MctsSettings, CommandError> {
        let mut s = settings.clone();
        if let Some(seed) = self.seed {
            s.seed = seed;
        }
        if let Some(b) = self.budget {
            s.budget = b;
        }
        if let Some(t) = self.threads {
            s.threads = t;
        }
        s.validate().map_err(CommandError::Option)?;
        Ok(s)
    }
}

/// The guide of a search: the model file's, checked against every problem, or the untrained
/// one.
pub fn guide(
    model: Option<&Path>,
    problems: &[&Problem],
) -> Result<Box<dyn PolicyValue>, CommandError> {
    match model {
        None => Ok(Box::new(Uniform)),
        Some(path) => Ok(Box::new(crate::learn::load_guide(path, problems)?)),
    }
}

/// Scenario files and suite files, expanded into the scenario files they list.
pub fn scenario_paths(paths: &[PathBuf]) -> Result<Vec<PathBuf>, CommandError> {
    let mut out = Vec::new();
    for p in paths {
        match Suite::load_if_suite(p)? {
            Some(suite) => out.extend(suite.scenarios),
            None => out.push(p.clone()),
        }
    }
    Ok(out)
}

/// The planning problem of every scenario of a list, to check a model against: a goal-only
/// scenario's is its task without a motion ([`crate::scenario::GoalTask::probe`]).
fn load_problems(paths: &[PathBuf]) -> Result<Vec<Problem>, CommandError> {
    paths
        .iter()
        .map(|p| match Loaded::load(p)? {
            Loaded::Motion(s) => Ok(s.problem),
            Loaded::Goal(g) => Ok(g.probe().clone()),
        })
        .collect()
}

/// Writes a whole output file (atomically: the old file or the new one, never a part).
pub fn write_file(path: &Path, contents: &str) -> Result<(), CommandError> {
    crate::atomic::write(path, contents).map_err(|source| CommandError::Write {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes a plan file.
pub fn write_plan(path: &Path, plan: &ContactPlan) -> Result<(), CommandError> {
    write_file(
        path,
        &serde_json::to_string_pretty(plan).expect("plans serialise"),
    )
}

/// Writes a Markdown report and its runs as JSON lines beside it (same name, `.jsonl`);
/// returns the runs file.
pub fn write_report<T: serde::Serialize>(
    out: &Path,
    markdown: &str,
    runs: &[T],
) -> Result<PathBuf, CommandError> {
    write_file(out, markdown)?;
    let raw = out.with_extension("jsonl");
    let lines: Vec<String> = runs
        .iter()
        .map(|r| serde_json::to_string(r).expect("runs serialise"))
        .collect();
    write_file(&raw, &(lines.join("\n") + "\n"))?;
    Ok(raw)
}

/// Records a plan alone (no execution) to `path`, if given; returns the file written.
pub fn record_plan(
    path: Option<&Path>,
    scenario: &Scenario,
    plan: &ContactPlan,
) -> Result<Option<PathBuf>, CommandError> {
    let Some(path) = path else {
        return Ok(None);
    };
    let mut r = Recorder::create(path, scenario.task())?;
    r.plan(plan);
    Ok(Some(r.finish()?))
}

/// A count option that must be at least 1.
fn at_least_one(option: &str, n: usize) -> Result<(), CommandError> {
    crate::settings::at_least_one(option, n).map_err(CommandError::Option)
}
