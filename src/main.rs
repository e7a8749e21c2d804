//! The `dexplan` command line: `inspect` a scenario or suite (more commands come with the
//! planner and the simulator).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dexplan::inspect::InspectReport;
use dexplan::plan::contact_plan::evaluate;
use dexplan::plan::mcts::{MctsSettings, SearchOutcome, plan};
use dexplan::plan::policy::Uniform;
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
    /// Search for a feasible contact sequence with PVMCTS and print the plan found.
    Plan {
        /// Scenario file.
        scenario: PathBuf,
        #[command(flatten)]
        search: SearchArgs,
        /// Print the outcome (status, statistics, times, plan) as JSON.
        #[arg(long)]
        json: bool,
        /// Write the plan file (dexplan.plan/1) of the best plan here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Overrides of the scenario's `[planner.mcts]` settings.
#[derive(clap::Args)]
struct SearchArgs {
    /// Seed of the search (default: the scenario's, 0).
    #[arg(long)]
    seed: Option<u64>,
    /// Evaluation budget (default: the scenario's, 50).
    #[arg(long)]
    budget: Option<usize>,
    /// Evaluations run in parallel (default: the scenario's, 1).
    #[arg(long)]
    threads: Option<usize>,
}

impl SearchArgs {
    /// The task's search settings with these overrides, validated.
    fn settings(&self, task: &Task) -> Result<MctsSettings> {
        let mut s = task.planner.mcts.clone();
        if let Some(seed) = self.seed {
            s.seed = seed;
        }
        if let Some(b) = self.budget {
            s.budget = b;
        }
        if let Some(t) = self.threads {
            s.threads = t;
        }
        s.validate()
            .map_err(|(field, reason)| anyhow::anyhow!("--{field}: {reason}"))?;
        Ok(s)
    }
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
                write_plan(path, &plan)?;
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
        Command::Plan {
            scenario,
            search,
            json,
            out,
        } => {
            let task = Task::load(&scenario)?;
            let settings = search.settings(&task)?;
            let outcome = plan(&task, &Uniform, &settings);
            if let (Some(path), Some(p)) = (&out, &outcome.plan) {
                write_plan(path, p)?;
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&outcome)?);
            } else {
                print_outcome(&task, &outcome, out.as_deref());
            }
        }
    }
    Ok(())
}

fn write_plan(path: &Path, plan: &dexplan::plan::contact_plan::ContactPlan) -> Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(plan)?)
        .with_context(|| format!("{}: cannot write the plan", path.display()))
}

fn print_outcome(task: &Task, o: &SearchOutcome, out: Option<&Path>) {
    let t = &o.times;
    println!(
        "{}: {:?} after {} evaluations in {:.1} ms (IK {:.1} ms, evaluation {:.1} ms, search {:.1} ms)",
        task.name,
        o.status,
        o.evaluations,
        t.total * 1e3,
        t.ik * 1e3,
        t.evaluation * 1e3,
        t.search * 1e3
    );
    let s = &o.stats;
    println!(
        "  tree: {} nodes, {} expanded, {} dead ends, {} memo hits; legal actions per node {:.1} on average, {} at most",
        s.nodes, s.expanded, s.dead_ends, s.memo_hits, s.legal_actions_mean, s.legal_actions_max
    );
    if let Some(p) = &o.plan {
        let e = &p.evaluation;
        println!(
            "  {} plan: {} | error {:.3} cm, {:.3} deg, D = {:.5}, reward {:.4}",
            if e.feasible {
                "feasible"
            } else {
                "best (infeasible)"
            },
            p.contact_sequence().to_text(),
            e.error_cm,
            e.error_deg,
            e.distance,
            e.reward
        );
        if let Some(path) = out {
            println!("  plan written to {}", path.display());
        }
    }
}
