//! `run`, `execute` and `compare`.

use super::command_line;
use super::planning::SearchArgs;
use dexplan::commands::simulation::{
    CompareOptions, ExecuteOptions, RunOptions, compare, execute, run,
};
use dexplan::sim::Backend;
use std::path::PathBuf;
use std::process::ExitCode;

/// How to simulate and what to write.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Simulator backend.
    #[arg(long, value_enum, default_value_t = Backend::Rapier)]
    backend: Backend,
    /// Write a Rerun recording (plan and execution) here (.rrd).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
}

/// `dexplan run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Scenario file.
    scenario: PathBuf,
    #[command(flatten)]
    search: SearchArgs,
    #[command(flatten)]
    sim: SimArgs,
    /// For a goal-only scenario: write the motion found here, as an ordinary scenario file.
    #[arg(long)]
    motion_out: Option<PathBuf>,
}

impl RunArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let output = run(&RunOptions {
            scenario: self.scenario,
            search: self.search.options(),
            backend: self.sim.backend,
            record: self.sim.record,
            motion_out: self.motion_out,
        })?;
        if self.sim.json {
            // A goal-only task's motion search is in `result.motion`.
            let value = serde_json::json!({
                "result": output.result,
                "plan": output.plan,
                "execution": output.execution,
            });
            println!("{}", serde_json::to_string_pretty(&value)?);
        } else {
            print!("{output}");
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan execute`.
#[derive(clap::Args)]
pub struct ExecuteArgs {
    /// Scenario file the plan was made for.
    scenario: PathBuf,
    /// Plan file (dexplan.plan/1).
    #[arg(long)]
    plan: PathBuf,
    #[command(flatten)]
    sim: SimArgs,
}

impl ExecuteArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let report = execute(&ExecuteOptions {
            scenario: self.scenario,
            plan: self.plan,
            backend: self.sim.backend,
            record: self.sim.record,
        })?;
        if self.sim.json {
            println!("{}", serde_json::to_string_pretty(&report.execution)?);
        } else {
            print!("{report}");
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan compare`.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// Suite file.
    #[arg(default_value = "scenarios/primitives/suite.toml")]
    suite: PathBuf,
    /// Markdown report to write.
    #[arg(long, default_value = "reports/cross_backend.md")]
    out: PathBuf,
}

impl CompareArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let backends = Backend::available();
        if backends.len() < 2 {
            eprintln!(
                "note: only {backends:?} in this build; build with --features mujoco to compare"
            );
        }
        let options = CompareOptions {
            suite: self.suite,
            out: self.out,
            command_line: command_line(),
        };
        compare(&options, &mut |event| println!("{event}"))?;
        println!("report written to {}", options.out.display());
        Ok(ExitCode::SUCCESS)
    }
}
