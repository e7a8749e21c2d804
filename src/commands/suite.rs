//! `suite`: every scenario of a suite planned and executed, results kept as they finish, then
//! the summary, the plots and (when asked) a new regression baseline.

use super::{CommandError, at_least_one, guide, load_problems, write_file};
use crate::report::baseline::Baseline;
use crate::report::{plots, summary};
use crate::scenario::Suite;
use crate::sim::Backend;
use crate::suite::{SuiteEvent, SuiteOptions, TaskResult, run_suite};
use std::fmt;
use std::path::PathBuf;
use std::time::Instant;

/// What `suite` does.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteCommand {
    /// The suite file.
    pub suite: PathBuf,
    /// Scenarios run at once.
    pub threads: usize,
    /// The output folder.
    pub out: PathBuf,
    /// The simulator.
    pub backend: Backend,
    /// Write one recording per task into the output folder.
    pub record: bool,
    /// Start afresh instead of resuming from `out/results.jsonl`.
    pub fresh: bool,
    /// Write the simulated errors as the new regression baseline to this file.
    pub bless: Option<PathBuf>,
    /// A trained model to guide the searches.
    pub model: Option<PathBuf>,
    /// The command line, written into the summary.
    pub command_line: String,
}

/// A finished suite.
#[derive(Debug, Clone)]
pub struct SuiteReport {
    /// The results, in suite order (failed scenarios have none).
    pub results: Vec<TaskResult>,
    /// Scenarios in the suite.
    pub scenarios: usize,
    /// Scenarios that could not be run.
    pub failures: usize,
    /// Wall time [s].
    pub wall_s: f64,
    /// The summary file.
    pub summary: PathBuf,
    /// The plots.
    pub plots: Vec<PathBuf>,
    /// The baseline written, if asked for.
    pub baseline: Option<PathBuf>,
}

/// Runs the suite (resuming unless `fresh`), then writes the summary, plots and baseline;
/// `each` sees every scenario as it is resumed, done or failed.
pub fn suite(
    c: &SuiteCommand,
    each: &mut dyn FnMut(&SuiteEvent),
) -> Result<SuiteReport, CommandError> {
    at_least_one("threads", c.threads)?;
    let suite = Suite::load(&c.suite)?;
    // A model is checked against every scenario first; without one, a scenario that cannot
    // be loaded fails alone and the suite goes on.
    let scenarios = match c.model {
        Some(_) => load_problems(&suite.scenarios)?,
        None => Vec::new(),
    };
    let problems: Vec<_> = scenarios.iter().collect();
    let policy = guide(c.model.as_deref(), &problems)?;
    start_afresh(c)?;
    let started = Instant::now();
    let options = SuiteOptions {
        backend: c.backend,
        threads: c.threads,
        out: c.out.clone(),
        record: c.record,
        model: c.model.clone(),
    };
    let mut failures = 0;
    let results = run_suite(&suite.scenarios, policy.as_ref(), &options, &mut |e| {
        failures += matches!(e, SuiteEvent::Failed(..)) as usize;
        each(e)
    })?;
    let wall_s = started.elapsed().as_secs_f64();
    let summary = c.out.join("summary.md");
    let md = summary::suite_markdown(&suite.name, &results, wall_s, &c.command_line);
    write_file(&summary, &md)?;
    let plots = plots::suite_plots(&results, &c.out)?;
    if let Some(path) = &c.bless {
        Baseline::from_results(&results).save(path)?;
    }
    Ok(SuiteReport {
        results,
        scenarios: suite.scenarios.len(),
        failures,
        wall_s,
        summary,
        plots,
        baseline: c.bless.clone(),
    })
}

/// With `fresh`, removes the results of an earlier run.
fn start_afresh(c: &SuiteCommand) -> Result<(), CommandError> {
    let results = c.out.join("results.jsonl");
    if c.fresh && results.exists() {
        std::fs::remove_file(&results).map_err(|source| CommandError::Write {
            file: results,
            source,
        })?;
    }
    Ok(())
}

impl fmt::Display for SuiteReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plots: Vec<String> = self.plots.iter().map(|p| p.display().to_string()).collect();
        writeln!(
            f,
            "{} of {} tasks done in {:.1} s; summary {}, plots {}",
            self.results.len(),
            self.scenarios,
            self.wall_s,
            self.summary.display(),
            plots.join(", ")
        )?;
        match &self.baseline {
            Some(p) => writeln!(f, "baseline written to {}", p.display()),
            None => Ok(()),
        }
    }
}
