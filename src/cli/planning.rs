//! `inspect`, `evaluate` and `plan`.

use dexplan::commands::SearchOptions;
use dexplan::commands::planning::{
    EvaluateManyOptions, EvaluateOptions, PlanOptions, PlanOutputs, evaluate, evaluate_many,
    inspect, plan_scenario,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// `dexplan inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// Scenario files, or suite files (a TOML file with a `scenarios` list).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Print JSON (one report per line) instead of text.
    #[arg(long)]
    json: bool,
}

impl InspectArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        for report in inspect(&self.paths)? {
            if self.json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{report}");
            }
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// What a planning command writes.
#[derive(clap::Args)]
pub struct PlanOutputArgs {
    /// Print everything as JSON instead of a summary.
    #[arg(long)]
    json: bool,
    /// Write the plan file (dexplan.plan/1) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a Rerun recording of the plan here (.rrd).
    #[arg(long)]
    record: Option<PathBuf>,
}

impl PlanOutputArgs {
    fn outputs(&self) -> PlanOutputs {
        PlanOutputs {
            plan: self.out.clone(),
            record: self.record.clone(),
        }
    }
}

/// Overrides of the scenario's `[planner.mcts]` settings.
#[derive(clap::Args)]
pub struct SearchArgs {
    /// Seed of the search (default: the scenario's, 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Evaluation budget (default: the scenario's, 50).
    #[arg(long)]
    budget: Option<usize>,
    /// Evaluations run in parallel (default: the scenario's, 1).
    #[arg(long)]
    threads: Option<usize>,
    /// Guide the search with this trained model (default: the untrained search).
    #[arg(long)]
    model: Option<PathBuf>,
}

impl SearchArgs {
    pub fn options(&self) -> SearchOptions {
        SearchOptions {
            seed: self.seed,
            budget: self.budget,
            threads: self.threads,
            model: self.model.clone(),
        }
    }
}

/// `dexplan evaluate`.
#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// Scenario file.
    scenario: PathBuf,
    /// One `a,b` pair of region numbers per mode (0 = free), e.g. "0,0 3,0 3,0 3,0 3,0 3,0".
    #[arg(long, required_unless_present = "sequences")]
    sequence: Option<String>,
    /// Score every sequence of this file (one per line, `#` comments) in order, in one process
    /// as a search would, and print one line per sequence (with --json one JSON object per
    /// line: sequence, reward, feasible, ADMM status and iterations, time).
    #[arg(long, conflicts_with_all = ["sequence", "out", "record"])]
    sequences: Option<PathBuf>,
    #[command(flatten)]
    output: PlanOutputArgs,
}

impl EvaluateArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let Some(sequence) = self.sequence else {
            return self.run_many();
        };
        let report = evaluate(&EvaluateOptions {
            scenario: self.scenario,
            sequence,
            outputs: self.output.outputs(),
        })?;
        if self.output.json {
            println!("{}", serde_json::to_string_pretty(&report.plan)?);
        } else {
            print!("{report}");
        }
        Ok(ExitCode::SUCCESS)
    }
}

impl EvaluateArgs {
    /// `evaluate --sequences FILE`.
    fn run_many(self) -> anyhow::Result<ExitCode> {
        let options = EvaluateManyOptions {
            scenario: self.scenario,
            sequences: self
                .sequences
                .expect("clap requires --sequence or --sequences"),
        };
        let json = self.output.json;
        let mut failed = None;
        evaluate_many(&options, &mut |e| {
            let line = match json {
                true => serde_json::to_string(e).map_err(anyhow::Error::from),
                false => Ok(format!(
                    "{} | {} | ADMM {:?} after {} iterations{} | reward {:.4} | {:.1} ms",
                    e.sequence.to_text(),
                    if e.feasible { "feasible" } else { "infeasible" },
                    e.admm_status,
                    e.admm_iterations,
                    match e.restart_runs {
                        0 => String::new(),
                        n => format!(" ({n} restarts, {} iterations)", e.restart_iterations),
                    },
                    e.reward,
                    e.time_s * 1e3
                )),
            };
            match line {
                Ok(l) => println!("{l}"),
                Err(err) => failed = Some(err),
            }
        })?;
        failed.map_or(Ok(ExitCode::SUCCESS), Err)
    }
}

/// `dexplan plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// Scenario file.
    scenario: PathBuf,
    #[command(flatten)]
    search: SearchArgs,
    #[command(flatten)]
    output: PlanOutputArgs,
    /// For a goal-only scenario: write the motion found here, as an ordinary scenario file.
    #[arg(long)]
    motion_out: Option<PathBuf>,
}

impl PlanArgs {
    /// Exit code 1 when no feasible plan was found.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let report = plan_scenario(&PlanOptions {
            scenario: self.scenario,
            search: self.search.options(),
            outputs: self.output.outputs(),
            motion_out: self.motion_out,
        })?;
        if !self.output.json {
            print!("{report}");
        } else if report.motion.is_some() {
            // A goal-only task: the motion search and the kept motion's outcome.
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            println!("{}", serde_json::to_string_pretty(&report.outcome)?);
        }
        Ok(match report.found() {
            true => ExitCode::SUCCESS,
            false => ExitCode::from(1),
        })
    }
}
