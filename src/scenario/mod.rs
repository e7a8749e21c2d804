//! Scenario files: the TOML schema of a task, its defaults (SPEC §1, §6), validation with errors
//! that name the file and the field, suite files that list scenarios, and the digests of a
//! scenario's files that resumed results are keyed on.

mod goal;
mod inputs;
mod schema;
mod suite;

pub use goal::{Candidate, GoalSpec, GoalTask, Judgement, Kept, MotionSearch, MotionTried};
pub use inputs::{Inputs, file_digest};
pub use schema::{
    FingerBaseSpec, FingersSpec, GroundSpec, MAX_STEPS, MotionSpec, ObjectSpec, RandomMotionSpec,
    RegionsSpec, ScenarioFile, SegmentSpec,
};
pub use suite::Suite;

use crate::plan::Problem;
use crate::sim::SimSettings;
use crate::task::Task;
use std::path::{Path, PathBuf};

/// A validated scenario: the planning problem (task and planner settings) and the settings of
/// its simulated execution (which the planner never reads).
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The task with the planner's settings.
    pub problem: Problem,
    /// Simulation and execution settings.
    pub sim: SimSettings,
}

impl Scenario {
    /// Reads, validates and builds a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        ScenarioFile::read(path)?.into_scenario(path)
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.problem.task
    }
}

/// A scenario file as loaded: with a motion, or only a goal whose motion is to be searched.
#[derive(Debug, Clone)]
pub enum Loaded {
    /// `[[motion.segment]]` or `[motion.random]`.
    Motion(Box<Scenario>),
    /// `[motion.goal]`.
    Goal(Box<GoalTask>),
}

impl Loaded {
    /// Reads and validates a scenario file of either kind.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::from_file(ScenarioFile::read(path)?, path)
    }

    /// Validates a read scenario file of either kind; `path` names it in errors.
    pub fn from_file(file: ScenarioFile, path: &Path) -> Result<Self, ScenarioError> {
        match file.motion.goal.is_some() {
            true => Ok(Self::Goal(Box::new(
                file.into_goal_task(path)?.expect("the file has a goal"),
            ))),
            false => Ok(Self::Motion(Box::new(file.into_scenario(path)?))),
        }
    }
}

impl Loaded {
    /// The scenario, if it has a motion.
    pub fn scenario(&self) -> Option<&Scenario> {
        match self {
            Loaded::Motion(s) => Some(s),
            Loaded::Goal(_) => None,
        }
    }
}

/// Why a scenario or suite file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Not valid TOML, a value of the wrong type, or an unknown field.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// The TOML parser's message (it names the key, the line and the column).
        message: String,
    },
    /// A value that parses but cannot be used.
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the field, e.g. `object.mass_kg`.
        field: String,
        /// Why the value is refused.
        reason: String,
    },
    /// The finger model named by the scenario could not be used.
    #[error("{file}: field `fingers.model`: {source}")]
    Model {
        /// The scenario file.
        file: PathBuf,
        /// The model's own error.
        source: crate::world::urdf::ModelError,
    },
}

impl ScenarioError {
    /// An [`ScenarioError::Invalid`] for `field` of `file`.
    pub fn invalid(file: &Path, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            file: file.to_path_buf(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Reads and parses a TOML file into `T`, refusing unknown fields.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        file: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}
