//! Why a learning step failed: the error of the `learn` area and the typed reasons it carries.

use crate::settings::Invalid;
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
        /// Line number (1-based; 0 when the fault is in a task found after reading).
        line: usize,
        /// Why.
        reason: DataFault,
    },
    /// A model file that cannot be used: corrupt, another format, or not for this task.
    #[error("{file}: field `{field}`: {reason}")]
    Model {
        /// The model file.
        file: PathBuf,
        /// The field of the model file at fault.
        field: &'static str,
        /// Why.
        reason: ModelFault,
    },
    /// A setting that cannot be used.
    #[error("setting `{}`: {}", .0.field, .0.reason)]
    Settings(#[from] Invalid),
    /// Training was given datasets without a single task.
    #[error("{}: no task line after line 1 (the header): no tasks collected yet", files_named(.0))]
    NoTasks(Vec<PathBuf>),
    /// A classifier was to be trained on labels files without a state of known label.
    #[error("{}: no state with a known label (feasible or infeasible)", files_named(.0))]
    NoLabels(Vec<PathBuf>),
    /// The base scenario of the tasks.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A tensor operation failed (a bug, not bad input).
    #[error("tensor operation: {0}")]
    Tensor(#[from] candle_core::Error),
}

/// Files as a list for a message.
fn files_named(files: &[PathBuf]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    names.join(", ")
}

impl LearnError {
    /// A failed read or write of `file`.
    pub(crate) fn io(file: &Path, source: std::io::Error) -> Self {
        Self::Io {
            file: file.to_path_buf(),
            source,
        }
    }
}

/// Why a dataset line cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum DataFault {
    /// The file has no header line.
    #[error("empty file: no header")]
    Empty,
    /// A line that is not the JSON it should be.
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    /// A dataset of another format version.
    #[error("format `{found}`, this dexplan reads `{reads}`")]
    OtherFormat {
        /// The file's format.
        found: String,
        /// The format this version reads.
        reads: &'static str,
    },
    /// A collection resumed from other base scenario or model bytes than the file's.
    #[error("collected with {0}; pass --fresh to start over")]
    OtherInputs(&'static str),
    /// A collection resumed with other settings than the file's.
    #[error("collected with other settings; pass --fresh to start over")]
    OtherSettings,
    /// A value of a task line that cannot be: out of range, not finite, or inconsistent with
    /// the task's other values.
    #[error("field `{field}`: {reason}")]
    Field {
        /// The field, e.g. `samples[3].legal[0]`.
        field: String,
        /// Why.
        reason: String,
    },
    /// A complete last line (it ends with a newline) that is not a task: not a cut-off write.
    #[error("a complete line that is not a task: {0}")]
    BadLastLine(serde_json::Error),
    /// A task whose hand, regions or goal horizon differ from the first task's.
    #[error("task {0} has another hand, regions or goal horizon than the first task")]
    MixedTasks(usize),
}

/// Why a model file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelFault {
    /// The text is not a JSON object with a format.
    #[error("not a model file: {0}")]
    NotAModel(serde_json::Error),
    /// The JSON has no format field.
    #[error("missing: not a model file")]
    NoFormat,
    /// A model of another format version.
    #[error("`{found}`, this dexplan reads `{reads}`")]
    OtherFormat {
        /// The file's format.
        found: String,
        /// The format this version reads.
        reads: &'static str,
    },
    /// The file has the format but not the fields it promises.
    #[error("corrupt: {0}")]
    Corrupt(serde_json::Error),
    /// The goal normalisation does not have one value per goal feature.
    #[error("needs one mean and one deviation per goal feature")]
    Normalization,
    /// A mean that is not finite, or a deviation that is not a finite number of at least 1e-6.
    #[error("feature {feature}: mean {mean}, deviation {std} (finite, deviation at least 1e-6)")]
    NormalizationValue {
        /// The goal feature.
        feature: usize,
        /// Its mean.
        mean: f64,
        /// Its deviation.
        std: f64,
    },
    /// A count or size outside what a model can have.
    #[error("{value} is outside {min}..={max}")]
    OutOfRange {
        /// The value in the file.
        value: u64,
        /// The smallest allowed.
        min: u64,
        /// The largest allowed.
        max: u64,
    },
    /// More contact modes than a sample can name (its mode indices are one byte).
    #[error("{fingers} fingers on {regions} regions make {modes} contact modes, at most {max} fit")]
    TooManyModes {
        /// Fingers.
        fingers: usize,
        /// Regions.
        regions: usize,
        /// Their modes (saturating).
        modes: u64,
        /// The most a model may have.
        max: u64,
    },
    /// A probability outside [0, 1] (or [0, 1) for dropout), or not a number.
    #[error("{0} is not a probability")]
    NotAProbability(f64),
    /// The weights of one network do not fit its layer sizes.
    #[error(transparent)]
    Parameters(Box<ParameterFault>),
    /// The model was trained for another hand, object or goal horizon than a task.
    #[error("the model was trained for {model} {what}, task `{task}` has {task_value}")]
    OtherTask {
        /// The model's count.
        model: usize,
        /// What is counted (`fingers`, `regions`, `goal-horizon steps`).
        what: &'static str,
        /// The task's name.
        task: String,
        /// The task's count.
        task_value: usize,
    },
    /// A start model of training trained for another hand, object or goal horizon than the
    /// data.
    #[error("the model was trained for {model} {what}, the data `{data}` have {data_value}")]
    OtherData {
        /// The model's count.
        model: usize,
        /// What is counted.
        what: &'static str,
        /// The first data file.
        data: String,
        /// The data's count.
        data_value: usize,
    },
    /// A start model's own data files given only in part or in another version, so that the
    /// motions it was validated on cannot be held out as it held them out.
    #[error(
        "it was trained on {files} ({tasks} tasks, {samples} samples); the data given hold {given_tasks} tasks and {given_samples} samples of those files: give all of them, as they were, or none"
    )]
    OtherStartData {
        /// Its data files.
        files: String,
        /// Their tasks as it records them.
        tasks: usize,
        /// Their samples as it records them.
        samples: usize,
        /// Tasks of those files in the data given.
        given_tasks: usize,
        /// Samples of those files in the data given.
        given_samples: usize,
    },
}

/// Why stored parameters do not make a network of the given layer sizes.
#[derive(Debug, thiserror::Error)]
pub enum ParameterFault {
    /// A parameter the layer sizes need is not stored.
    #[error("parameter `{0}` is missing")]
    Missing(String),
    /// A parameter of another shape than the layer sizes give.
    #[error("parameter `{name}` has shape {shape:?} and {values} values, expected {expected:?}")]
    Shape {
        /// The parameter.
        name: String,
        /// Its stored shape.
        shape: Vec<usize>,
        /// Its number of stored values.
        values: usize,
        /// The shape the layer sizes give.
        expected: Vec<usize>,
    },
    /// A parameter with a NaN or infinite value.
    #[error("parameter `{0}` holds a non-finite value")]
    NonFinite(String),
    /// More parameters stored than the layer sizes use.
    #[error("{stored} parameters where the layer sizes give {expected}")]
    Count {
        /// Parameters stored.
        stored: usize,
        /// Parameters the layer sizes give.
        expected: usize,
    },
    /// A tensor operation failed while building the network (a bug, not bad input).
    #[error("tensor operation: {0}")]
    Tensor(candle_core::Error),
}
