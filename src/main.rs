//! The `dexplan` command line: `inspect` a scenario or suite (more commands come with the
//! planner and the simulator).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dexplan::inspect::InspectReport;
use dexplan::plan::contact_plan::evaluate;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Suite;
use dexplan::task::Task;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dexplan",
    version,
    about = "Contact planning with PVMCTS and ADMM"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a task mode by mode: static or moving, ground contacts, desired wrench range,
    /// and which regions each finger can reach.
    Inspect {
        /// Scenario files, or suite files (a TOML file with a `scenarios` list).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Print JSON (one report per line) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Solve the contact optimisation for one contact sequence and score it.
    Evaluate {
        /// Scenario file.
        scenario: PathBuf,
        /// One `a,b` pair of region numbers per mode (0 = free), e.g. "0,0 3,0 3,0 3,0 3,0 3,0".
        #[arg(long)]
        sequence: String,
        /// Print the whole plan as JSON instead of a summary.
        #[arg(long)]
        json: bool,
        /// Write the plan file (dexplan.plan/1) here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Expands suite files into their scenarios; plain scenario files pass through.
fn scenario_paths(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if is_suite(p)? {
            out.extend(Suite::load(p)?.scenarios);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn is_suite(path: &Path) -> Result<bool> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(text
        .parse::<toml::Table>()
        .map(|t| t.contains_key("scenarios"))
        .unwrap_or(false))
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect { paths, json } => {
            for path in scenario_paths(&paths)? {
                let task = Task::load(&path)?;
                let report = InspectReport::new(&task);
                if json {
                    println!("{}", serde_json::to_string(&report)?);
                } else {
                    print!("{}", report.to_text());
                }
            }
        }
        Command::Evaluate {
            scenario,
            sequence,
            json,
            out,
        } => {
            let task = Task::load(&scenario)?;
            let seq = ContactSequence::parse(&sequence, task.fingers.len())
                .and_then(|s| s.check(&task).map(|()| s))
                .with_context(|| format!("--sequence {sequence:?}"))?;
            let plan = evaluate(&task, &seq)?;
            if let Some(path) = &out {
                std::fs::write(path, serde_json::to_string_pretty(&plan)?)
                    .with_context(|| format!("{}: cannot write the plan", path.display()))?;
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&plan)?);
            } else {
                let e = &plan.evaluation;
                println!(
                    "{}: {} | ADMM {:?} after {} iterations, torque residual {:.1e} N·m, force residual {:.1e} N",
                    task.name,
                    seq.to_text(),
                    e.admm_status,
                    e.admm_iterations,
                    e.torque_residual,
                    e.force_residual
                );
                println!(
                    "  final pose error {:.3} cm, {:.3} deg, D = {:.5} -> reward {:.4}, {} | {:.1} ms (ADMM {:.1} ms)",
                    e.error_cm,
                    e.error_deg,
                    e.distance,
                    e.reward,
                    if e.feasible { "feasible" } else { "infeasible" },
                    e.wall_time_s * 1e3,
                    e.admm_time_s * 1e3
                );
                if let Some(path) = &out {
                    println!("  plan written to {}", path.display());
                }
            }
        }
    }
    Ok(())
}
