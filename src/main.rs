//! The `dexplan` command line: `inspect` a scenario or suite (more commands come with the
//! planner and the simulator).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dexplan::inspect::InspectReport;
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
    }
    Ok(())
}
