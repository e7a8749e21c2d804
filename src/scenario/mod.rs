//! Scenario files: the TOML schema of a task, its defaults (SPEC §1, §6), validation with errors
//! that name the file and the field, suite files that list scenarios, and the digests of a
//! scenario's files that resumed results are keyed on.

mod inputs;
mod schema;
mod suite;

pub use inputs::Inputs;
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
