//! Learning to search (paper III-A-5, III-A-6, IV-D; SPEC §5): self-play data from PVMCTS, the
//! goal-conditioned policy-value network and the value classifier (candle, CPU), their training,
//! model files, and the learned [`crate::plan::policy::PolicyValue`].

pub mod data;
pub mod features;
pub mod infer;
pub mod model;
pub mod net;
pub mod tasks;
pub mod train;

pub use data::{CollectSettings, Dataset, Sample, TaskRecord, collect};
pub use model::{Learned, Model, load_guide};
pub use net::NetConfig;
pub use train::{EpochLog, TrainSettings, train};

use std::path::{Path, PathBuf};

/// Why a learning step failed.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A dataset line that cannot be used.
    #[error("{file}: line {line}: {reason}")]
    Data {
        /// The dataset file.
        file: PathBuf,
        /// Line number (1-based).
        line: usize,
        /// Why.
        reason: String,
    },
    /// A model file that cannot be used: corrupt, another format, or not for this task.
    #[error("{file}: field `{field}`: {reason}")]
    Model {
        /// The model file.
        file: PathBuf,
        /// The field of the model file at fault.
        field: String,
        /// Why.
        reason: String,
    },
    /// A setting that cannot be used.
    #[error("setting `{field}`: {reason}")]
    Settings {
        /// The setting.
        field: String,
        /// Why.
        reason: String,
    },
    /// The base scenario of the tasks.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A tensor operation failed (a bug, not bad input).
    #[error("tensor operation: {0}")]
    Tensor(#[from] candle_core::Error),
}

impl LearnError {
    fn io(file: &Path, source: std::io::Error) -> Self {
        Self::Io {
            file: file.to_path_buf(),
            source,
        }
    }
}
