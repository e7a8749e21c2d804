//! Suite files: a named list of scenario files, paths relative to the suite file.

use super::{ScenarioError, read_toml};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    name: Option<String>,
    description: Option<String>,
    scenarios: Vec<PathBuf>,
}

/// A list of scenarios to run together.
#[derive(Debug, Clone, PartialEq)]
pub struct Suite {
    /// Suite name (the file stem unless given).
    pub name: String,
    /// What the suite is for.
    pub description: String,
    /// Scenario files, resolved against the suite file's folder.
    pub scenarios: Vec<PathBuf>,
}

impl Suite {
    /// The suite in `path` if it is a suite file (a TOML table with a `scenarios` list), `None`
    /// if it is another file (a scenario).
    pub fn load_if_suite(path: &Path) -> Result<Option<Self>, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let is_suite = text
            .parse::<toml::Table>()
            .is_ok_and(|t| t.contains_key("scenarios"));
        is_suite.then(|| Self::load(path)).transpose()
    }

    /// Reads a suite file; every listed scenario must exist.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let raw: SuiteFile = read_toml(path)?;
        if raw.scenarios.is_empty() {
            return Err(ScenarioError::invalid(
                path,
                "scenarios",
                "lists no scenario",
            ));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut scenarios = Vec::new();
        for (i, s) in raw.scenarios.iter().enumerate() {
            let full = dir.join(s);
            if !full.is_file() {
                return Err(ScenarioError::invalid(
                    path,
                    format!("scenarios[{i}]"),
                    format!("{} is not a file", full.display()),
                ));
            }
            scenarios.push(full);
        }
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        Ok(Self {
            name: raw.name.or(stem).unwrap_or_else(|| "suite".into()),
            description: raw.description.unwrap_or_default(),
            scenarios,
        })
    }
}
