//! `table3` and `table1`: the paper's tables reproduced and written next to its numbers.

use super::{CommandError, at_least_one, write_file, write_report};
use crate::experiment::table1::{
    NamedGuide, Table1Run, Table1Settings, TestTasks, run_table1, test_tasks,
};
use crate::experiment::table3::run_seeds;
use crate::experiment::{Constraints, Run, Summary};
use crate::learn::tasks::composite_task;
use crate::learn::{Learned, load_guide};
use crate::plan::policy::Uniform;
use crate::report::{table1, table3};
use crate::scenario::{Scenario, Suite};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `table3` does.
#[derive(Debug, Clone, PartialEq)]
pub struct Table3Command {
    /// The suite of primitive scenarios.
    pub suite: PathBuf,
    /// Seeds per task (0..seeds).
    pub seeds: u64,
    /// The Markdown report (the runs go beside it as `.jsonl`).
    pub out: PathBuf,
    /// The command line, written into the report.
    pub command_line: String,
}

/// Progress of `table3`.
#[derive(Debug, Clone)]
pub enum Table3Event {
    /// A constraint setting begins.
    Constraints(Constraints),
    /// A task's seeds are done.
    Task(Summary, String),
}

impl fmt::Display for Table3Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Table3Event::Constraints(c) => write!(f, "{}:", c.label()),
            Table3Event::Task(s, task) => write!(
                f,
                "  {task}: {}/{} found, {:.1} evaluations on average ({} worst), {:.3} s on average",
                s.success, s.runs, s.evals_avg, s.evals_worst, s.time_avg
            ),
        }
    }
}

/// The report files written.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// The Markdown report.
    pub report: PathBuf,
    /// The runs, as JSON lines.
    pub runs: PathBuf,
    /// A plot of the runs (`table1`'s evaluations and successes against T), if any.
    pub plot: Option<PathBuf>,
}

impl fmt::Display for ReportFiles {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "report written to {} (runs in {})",
            self.report.display(),
            self.runs.display()
        )?;
        if let Some(p) = &self.plot {
            writeln!(f, "plot written to {}", p.display())?;
        }
        Ok(())
    }
}

/// Plans every task of the suite with every seed under both constraint settings and writes
/// the report.
pub fn table3_command(
    c: &Table3Command,
    each: &mut dyn FnMut(&Table3Event),
) -> Result<ReportFiles, CommandError> {
    at_least_one("seeds", c.seeds as usize)?;
    let suite = Suite::load(&c.suite)?;
    let mut runs: Vec<Run> = Vec::new();
    for constraints in Constraints::ALL {
        each(&Table3Event::Constraints(constraints));
        for path in &suite.scenarios {
            let scenario = Scenario::load(path)?;
            let mine = run_seeds(&scenario.problem, constraints, &Uniform, c.seeds);
            let task = scenario.task().name.clone();
            each(&Table3Event::Task(Summary::of(&mine), task));
            runs.extend(mine);
        }
    }
    let md = table3::markdown(&runs, c.seeds, &c.command_line);
    let raw = write_report(&c.out, &md, &runs)?;
    Ok(ReportFiles {
        report: c.out.clone(),
        runs: raw,
        plot: None,
    })
}

/// What `table1` does.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Command {
    /// The model of the learned search.
    pub model: PathBuf,
    /// Plan with the learned search alone (the untrained runs do not read the model: an
    /// earlier report's stand).
    pub learned_only: bool,
    /// What to run.
    pub settings: Table1Settings,
    /// The Markdown report (the runs go beside it as `.jsonl`).
    pub out: PathBuf,
    /// The command line, written into the report.
    pub command_line: String,
}

/// Progress of `table1`.
pub enum Table1Event<'a> {
    /// The test tasks of one length are drawn.
    Tasks(&'a TestTasks),
    /// A task was planned by every guide.
    Runs(&'a [Table1Run]),
}

impl fmt::Display for Table1Event<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Table1Event::Tasks(set) => write!(
                f,
                "{} segments: {} test tasks ({} seeds passed over: no complete legal sequence)",
                set.segments,
                set.tasks.len(),
                set.skipped
            ),
            Table1Event::Runs(runs) => {
                let lines: Vec<String> = runs
                    .iter()
                    .map(|r| {
                        format!(
                            "T = {:>3} task {:>2} {:>9}: {:?} after {:>2} evaluations, {:.2} s",
                            r.steps,
                            r.motion_seed % 1000,
                            r.model,
                            r.run.status,
                            r.run.evaluations,
                            r.run.time_s
                        )
                    })
                    .collect();
                write!(f, "{}", lines.join("\n"))
            }
        }
    }
}

/// Draws the test tasks, plans each with the untrained and the learned search, and writes the
/// report.
pub fn table1_command(
    c: &Table1Command,
    each: &mut dyn FnMut(&Table1Event),
) -> Result<ReportFiles, CommandError> {
    let started = Instant::now();
    let probe = composite_task(&c.settings.scenario, &c.settings.primitives, 1, 0)?;
    let learned = load_guide(&c.model, &[&probe])?;
    let untrained = NamedGuide {
        name: "untrained",
        guide: &Uniform,
    };
    let trained = NamedGuide {
        name: "trained",
        guide: &learned,
    };
    let guides = match c.learned_only {
        true => vec![trained],
        false => vec![untrained, trained],
    };
    let sets = test_tasks(&c.settings)?;
    for set in &sets {
        each(&Table1Event::Tasks(set));
    }
    let runs = run_table1(&c.settings, &sets, &guides, &mut |r| {
        each(&Table1Event::Runs(r))
    });
    let notes = model_notes(c, &learned, started.elapsed().as_secs_f64());
    let md = table1::markdown(&runs, &sets, &c.settings, &notes, &c.command_line);
    let raw = write_report(&c.out, &md, &runs)?;
    let plot = table1::plot(&runs, &c.out.with_extension("png"))?;
    Ok(ReportFiles {
        report: c.out.clone(),
        runs: raw,
        plot: Some(plot),
    })
}

/// The report's paragraph on the model: each collection its data came from (lengths,
/// primitives, budget) and both networks' fit.
fn model_notes(c: &Table1Command, learned: &Learned, wall_s: f64) -> String {
    let i = &learned.model().info;
    let collected: Vec<String> = (i.data.settings.iter())
        .map(|s| {
            let mix: Vec<String> = s.mix().iter().map(|p| format!("{p:?}")).collect();
            let lengths = match s.max_segments > s.segments {
                true => format!("{}–{}", s.segments, s.max_segments),
                false => s.segments.to_string(),
            };
            format!(
                "{} tasks of {lengths} segments of {} (budget {}, τ = {})",
                s.tasks,
                mix.join(", "),
                s.budget,
                s.temperature
            )
        })
        .collect();
    format!(
        "Model `{}`: trained on {} task searches from {} ({} samples, {} positive; collected as {}), classifier validation balanced accuracy {:.3} (gate {:.3}), policy top-1 {:.3}. Whole table: {:.0} s.",
        c.model.display(),
        i.data.tasks,
        i.data.files.join(" + "),
        i.data.samples,
        i.data.positives,
        collected.join(" + "),
        i.classifier.validation_accuracy,
        i.gate,
        i.policy_value.validation_accuracy,
        wall_s
    )
}

/// What `pair-runs` does.
#[derive(Debug, Clone, PartialEq)]
pub struct PairRunsCommand {
    /// The runs file whose learned runs are judged (from `table1`, e.g. `--learned-only`).
    pub runs: PathBuf,
    /// The runs file they are set against (an earlier report's, of the same settings).
    pub base: PathBuf,
    /// Where to write the comparison (Markdown), if anywhere.
    pub out: Option<PathBuf>,
}

/// Reads both runs files and sets the learned runs of the one against every guide's runs of
/// the other, task by task and seed by seed; the Markdown, also written to `out`.
pub fn pair_runs(c: &PairRunsCommand) -> Result<String, CommandError> {
    let runs = read_runs(&c.runs)?;
    let base = read_runs(&c.base)?;
    let text = table1::runs_compared(&c.base, &base, &c.runs, &runs).ok_or_else(|| {
        CommandError::NoPairs {
            runs: c.runs.clone(),
            base: c.base.clone(),
        }
    })?;
    if let Some(out) = &c.out {
        write_file(out, &text)?;
    }
    Ok(text)
}

/// The runs of a table's runs file, one per non-empty line.
fn read_runs(path: &Path) -> Result<Vec<Table1Run>, CommandError> {
    let text = std::fs::read_to_string(path).map_err(|source| CommandError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    (text.lines().enumerate())
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|source| CommandError::RunsLine {
                path: path.to_path_buf(),
                line: i + 1,
                source,
            })
        })
        .collect()
}
