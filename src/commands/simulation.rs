//! `run`, `execute` and `compare`: plans proved in simulation, a saved plan executed, and the
//! same plans on every backend.

use super::{CommandError, SearchOptions, guide, write_file};
use crate::experiment::cross::{CrossRow, compare_scenario};
use crate::plan::plan_file::ContactPlan;
use crate::plan::policy::Uniform;
use crate::record::Recorder;
use crate::report::cross;
use crate::scenario::{Loaded, Scenario, Suite};
use crate::sim::Backend;
use crate::sim::execute::Execution;
use crate::suite::{RunOutput, TaskResult, execute_plan, run_goal_in_world, run_scenario};
use std::fmt;
use std::path::{Path, PathBuf};

/// What `run` does: plan a scenario and prove the plan in simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Search overrides and guide.
    pub search: SearchOptions,
    /// The simulator.
    pub backend: Backend,
    /// A Rerun recording of the kept plan and its execution.
    pub record: Option<PathBuf>,
    /// Where a goal-only scenario's found motion is written as an ordinary scenario.
    pub motion_out: Option<PathBuf>,
}

/// Plans with the search (settings overridden as asked) and executes the feasible plans until
/// one is accepted (see [`run_scenario`]); a goal-only scenario's motion is searched first
/// (see [`run_goal_in_world`]).
pub fn run(o: &RunOptions) -> Result<RunOutput, CommandError> {
    match Loaded::load(&o.scenario)? {
        Loaded::Motion(mut scenario) => {
            let settings = o.search.settings(&scenario.problem)?;
            scenario.problem.settings_mut().mcts = settings;
            let policy = guide(o.search.model.as_deref(), &[&scenario.problem])?;
            Ok(run_scenario(
                &scenario,
                &o.scenario,
                policy.as_ref(),
                o.backend,
                o.record.as_deref(),
            )?)
        }
        Loaded::Goal(goal) => {
            let settings = o.search.overridden(&goal.planner().mcts)?;
            let policy = guide(o.search.model.as_deref(), &[goal.probe()])?;
            let tune = |s: &mut Scenario| s.problem.settings_mut().mcts = settings.clone();
            Ok(run_goal_in_world(
                &goal,
                None,
                policy.as_ref(),
                o.backend,
                o.record.as_deref(),
                o.motion_out.as_deref(),
                &tune,
            )?)
        }
    }
}

/// The lines `run` and `suite` print for a task.
impl fmt::Display for TaskResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {:?} after {} evaluations ({:.2} s), {} plan(s) executed, kept {}: plan error {}; simulated ({:?}) {}{}{}{}",
            self.task,
            self.status,
            self.evaluations,
            self.plan_time_s,
            self.plans_executed,
            self.sequence.as_deref().unwrap_or("none"),
            in_units(self.plan_error),
            self.backend,
            in_units(self.sim_error),
            if self.dropped { ", dropped" } else { "" },
            if self.tipped { ", tipped over" } else { "" },
            if self.accepted { "" } else { " (not accepted)" }
        )?;
        if let Some(why) = &self.why {
            write!(f, "\n  why: {why}")?;
        }
        if let Some(m) = &self.motion {
            write!(f, "\n  {}", m.summary())?;
        }
        match &self.motion_file {
            Some(p) => write!(f, "\n  motion written to {}", p.display()),
            None => Ok(()),
        }
    }
}

/// An error pair as `X cm, Y deg`, or `none`.
fn in_units(e: Option<[f64; 2]>) -> String {
    e.map_or_else(
        || "none".to_string(),
        |[cm, deg]| format!("{cm:.2} cm, {deg:.2} deg"),
    )
}

impl fmt::Display for RunOutput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.result;
        writeln!(f, "{r}")?;
        match r.tracking_rms_m {
            Some(rms) => writeln!(
                f,
                "  execution {:.2} s wall, {:.0}x real time, tracking RMS {:.1} mm",
                r.sim_time_s,
                r.realtime_factor,
                rms * 1e3
            )?,
            None => writeln!(f, "  no plan to execute")?,
        }
        match &r.recording {
            Some(p) => writeln!(f, "  recording written to {}", p.display()),
            None => Ok(()),
        }
    }
}

/// What `execute` does: run a saved plan file once.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecuteOptions {
    /// The scenario the plan was made for.
    pub scenario: PathBuf,
    /// The plan file.
    pub plan: PathBuf,
    /// The simulator.
    pub backend: Backend,
    /// A Rerun recording of the plan and its execution.
    pub record: Option<PathBuf>,
}

/// An executed plan file.
#[derive(Debug, Clone)]
pub struct ExecuteReport {
    /// Task name.
    pub task: String,
    /// The execution.
    pub execution: Execution,
    /// The recording written.
    pub recording: Option<PathBuf>,
}

/// Executes a plan file open-loop; a plan made for another scenario is refused.
pub fn execute(o: &ExecuteOptions) -> Result<ExecuteReport, CommandError> {
    let (scenario, plan) = load_plan(&o.scenario, &o.plan)?;
    let mut recorder = o
        .record
        .as_deref()
        .map(|p| Recorder::create(p, scenario.task()))
        .transpose()?;
    if let Some(r) = recorder.as_mut() {
        r.plan(&plan);
    }
    let execution = execute_plan(&scenario, &plan, o.backend, recorder.as_mut())?;
    Ok(ExecuteReport {
        task: scenario.task().name.clone(),
        execution,
        recording: recorder.map(Recorder::finish).transpose()?,
    })
}

/// A scenario and a plan file checked against it, step by step: what `execute` runs.
pub fn load_plan(scenario: &Path, plan: &Path) -> Result<(Scenario, ContactPlan), CommandError> {
    let loaded = Scenario::load(scenario)?;
    let contact_plan = ContactPlan::load(plan)?;
    contact_plan
        .check_matches(loaded.task())
        .map_err(|why| CommandError::PlanMismatch {
            plan: plan.to_path_buf(),
            scenario: scenario.to_path_buf(),
            why,
        })?;
    Ok((loaded, contact_plan))
}

impl fmt::Display for ExecuteReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = &self.execution;
        writeln!(
            f,
            "{}: executed on {}: final error {:.2} cm, {:.2} deg{}{} | tracking RMS {:.1} mm | {:.2} s wall, {:.0}x real time",
            self.task,
            e.backend,
            e.error_cm,
            e.error_deg,
            if e.dropped { ", dropped" } else { "" },
            if e.tipped { ", tipped over" } else { "" },
            e.tracking_rms_m * 1e3,
            e.wall_time_s,
            e.realtime_factor
        )?;
        match &self.recording {
            Some(p) => writeln!(f, "  recording written to {}", p.display()),
            None => Ok(()),
        }
    }
}

/// What `compare` does: every scenario of a suite planned on Rapier, its plan executed on
/// every backend of this build.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// The suite file.
    pub suite: PathBuf,
    /// The Markdown report to write.
    pub out: PathBuf,
    /// The command line that regenerates the report (written into it).
    pub command_line: String,
}

/// One scenario of a comparison.
#[derive(Debug, Clone)]
pub enum CompareEvent {
    /// Its plan on every backend.
    Compared(CrossRow),
    /// The search found no plan.
    NoPlan(String),
}

impl fmt::Display for CompareEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CompareEvent::NoPlan(task) => write!(f, "{task}: no plan"),
            CompareEvent::Compared(row) => {
                write!(f, "{}: {}", row.task, row.sequence)?;
                for b in &row.runs {
                    write!(
                        f,
                        " | {:?} {:.2} cm {:.2} deg ({:.0} steps/s)",
                        b.backend, b.error.cm, b.error.deg, b.steps_per_s
                    )?;
                }
                Ok(())
            }
        }
    }
}

/// Compares the backends on every scenario of the suite and writes the report; `each` sees
/// every scenario as it is done. Returns the rows.
pub fn compare(
    o: &CompareOptions,
    each: &mut dyn FnMut(&CompareEvent),
) -> Result<Vec<CrossRow>, CommandError> {
    let backends = Backend::available();
    let suite = Suite::load(&o.suite)?;
    let mut rows = Vec::new();
    for path in &suite.scenarios {
        let scenario = Scenario::load(path)?;
        let event = match compare_scenario(&scenario, path, &Uniform, &backends)? {
            Some(row) => CompareEvent::Compared(row),
            None => CompareEvent::NoPlan(scenario.task().name.clone()),
        };
        each(&event);
        if let CompareEvent::Compared(row) = event {
            rows.push(row);
        }
    }
    write_file(&o.out, &cross::markdown(&rows, &o.command_line))?;
    Ok(rows)
}
