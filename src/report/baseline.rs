//! Pose-error regression baselines: the simulated final error of every task of a suite,
//! committed in `reports/`, and the check of a new run against them.

use crate::suite::TaskResult;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Allowed growth of the simulated position error over its baseline [cm].
pub const TOLERANCE_CM: f64 = 0.5;
/// Allowed growth of the simulated angle error over its baseline [deg].
pub const TOLERANCE_DEG: f64 = 2.5;

/// One task's baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineEntry {
    /// Task name.
    pub task: String,
    /// Simulated final error [cm, deg].
    pub sim_error: [f64; 2],
}

/// A suite's baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Tasks.
    pub tasks: Vec<BaselineEntry>,
}

/// Why a baseline could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct BaselineError {
    /// The file.
    pub file: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl Baseline {
    /// The baseline of a run: every task that was executed.
    pub fn from_results(results: &[TaskResult]) -> Self {
        Self {
            tasks: results
                .iter()
                .filter_map(|r| {
                    Some(BaselineEntry {
                        task: r.task.clone(),
                        sim_error: r.sim_error?,
                    })
                })
                .collect(),
        }
    }

    /// Reads a baseline file.
    pub fn load(path: &Path) -> Result<Self, BaselineError> {
        let err = |message: String| BaselineError {
            file: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| err(e.to_string()))
    }

    /// Writes the baseline file.
    pub fn save(&self, path: &Path) -> Result<(), BaselineError> {
        let text = serde_json::to_string_pretty(self).expect("baselines serialise");
        crate::atomic::write(path, text + "\n").map_err(|e| BaselineError {
            file: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Every task of `results` whose simulated error grew beyond its baseline by more than
    /// the tolerances (or that has no baseline, or no finite error), with the reason.
    pub fn regressions(&self, results: &[TaskResult]) -> Vec<String> {
        results
            .iter()
            .filter_map(|r| {
                let Some(b) = self.tasks.iter().find(|b| b.task == r.task) else {
                    return Some(format!("{}: no baseline", r.task));
                };
                let Some([cm, deg]) = r.sim_error else {
                    return Some(format!("{}: nothing was executed", r.task));
                };
                let within =
                    cm <= b.sim_error[0] + TOLERANCE_CM && deg <= b.sim_error[1] + TOLERANCE_DEG;
                (!within).then(|| {
                    format!(
                        "{}: simulated error {cm:.2} cm, {deg:.2} deg against baseline {:.2} cm, {:.2} deg (+{TOLERANCE_CM} cm, +{TOLERANCE_DEG} deg allowed)",
                        r.task, b.sim_error[0], b.sim_error[1]
                    )
                })
            })
            .collect()
    }
}
