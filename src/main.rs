//! The `dexplan` command line: inspect, evaluate, plan, run (plan + simulate), execute, suite,
//! table3. `main` parses the arguments; `run` does the work.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dexplan::inspect::InspectReport;
use dexplan::plan::contact_plan::{ContactPlan, evaluate};
use dexplan::plan::mcts::{MctsSettings, SearchOutcome, SearchStatus, plan};
use dexplan::plan::policy::Uniform;
use dexplan::plan::sequence::ContactSequence;
use dexplan::record::Recorder;
use dexplan::report::baseline::Baseline;
use dexplan::report::table3;
use dexplan::report::{cross, plots, summary};
use dexplan::scenario::Suite;
use dexplan::sim::Backend;
use dexplan::suite::{SuiteEvent, SuiteOptions, TaskResult, execute_plan, run_suite, run_task};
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
        #[command(flatten)]
        output: PlanOutputArgs,
    },
    /// Search for a feasible contact sequence with PVMCTS and print the plan found.
    Plan {
        /// Scenario file.
        scenario: PathBuf,
        #[command(flatten)]
        search: SearchArgs,
        #[command(flatten)]
        output: PlanOutputArgs,
    },
    /// Plan a scenario, then execute the plan open-loop in physics simulation.
    Run {
        /// Scenario file.
        scenario: PathBuf,
        #[command(flatten)]
        search: SearchArgs,
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Execute a saved plan file open-loop in physics simulation.
    Execute {
        /// Scenario file the plan was made for.
        scenario: PathBuf,
        /// Plan file (dexplan.plan/1).
        #[arg(long)]
        plan: PathBuf,
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Plan and execute every scenario of a suite; results go to DIR as they finish.
    Suite {
        /// Suite file.
        suite: PathBuf,
        /// Scenarios run in parallel.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Output folder: results.jsonl, summary.md, PNG plots, recordings.
        #[arg(long, default_value = "out/suite")]
        out: PathBuf,
        /// Simulator backend.
        #[arg(long, default_value = "rapier")]
        backend: String,
        /// Write one Rerun recording per task into the output folder.
        #[arg(long)]
        record: bool,
        /// Start afresh instead of resuming from DIR/results.jsonl.
        #[arg(long)]
        fresh: bool,
        /// Write the simulated pose errors as the new regression baseline to this file.
        #[arg(long)]
        bless: Option<PathBuf>,
    },
    /// Plans every scenario of a suite (in the loop on Rapier) and executes each plan on every
    /// backend of this build; writes the errors and speeds side by side.
    Compare {
        /// Suite file.
        #[arg(default_value = "scenarios/primitives/suite.toml")]
        suite: PathBuf,
        /// Markdown report to write.
        #[arg(long, default_value = "reports/cross_backend.md")]
        out: PathBuf,
    },
    /// Runs the untrained search over a suite with several seeds and writes paper Table III side
    /// by side with the measurements.
    Table3 {
        /// Suite of primitive scenarios.
        #[arg(long, default_value = "scenarios/primitives/suite.toml")]
        suite: PathBuf,
        /// Seeds per task (0..N).
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        /// Markdown report to write.
        #[arg(long, default_value = "reports/table3.md")]
        out: PathBuf,
    },
}

/// What a planning command writes.
#[derive(clap::Args)]
struct PlanOutputArgs {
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

/// How to simulate and what to write.
#[derive(clap::Args)]
struct SimArgs {
    /// Simulator backend.
    #[arg(long, default_value = "rapier")]
    backend: String,
    /// Write a Rerun recording (plan and execution) here (.rrd).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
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
    // Die quietly when the reader of our output goes away (`dexplan … | head`).
    // SAFETY: restoring the default disposition of SIGPIPE before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Runs a command; `plan` exits with 1 when it finds no feasible plan.
fn run(cli: Cli) -> Result<ExitCode> {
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
            output: PlanOutputArgs { json, out, record },
        } => {
            let task = Task::load(&scenario)?;
            let seq = ContactSequence::parse(&sequence, task.fingers.len())
                .and_then(|s| s.check(&task).map(|()| s))
                .with_context(|| format!("--sequence {sequence:?}"))?;
            let plan = evaluate(&task, &seq)?;
            if let Some(path) = &out {
                write_plan(path, &plan)?;
            }
            record_plan(record.as_deref(), &task, &plan)?;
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
            output: PlanOutputArgs { json, out, record },
        } => {
            let task = Task::load(&scenario)?;
            let settings = search.settings(&task)?;
            let outcome = plan(&task, &Uniform, &settings);
            if let Some(p) = &outcome.plan {
                if let Some(path) = &out {
                    write_plan(path, p)?;
                }
                record_plan(record.as_deref(), &task, p)?;
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&outcome)?);
            } else {
                print_outcome(&task, &outcome, out.as_deref());
            }
            if outcome.status != SearchStatus::Found {
                return Ok(ExitCode::from(1));
            }
        }
        Command::Run {
            scenario,
            search,
            sim:
                SimArgs {
                    backend,
                    record,
                    json,
                },
        } => {
            let backend = Backend::parse(&backend).context("--backend")?;
            let mut task = Task::load(&scenario)?;
            task.planner.mcts = search.settings(&task)?;
            let output = run_task(&task, &scenario, &Uniform, backend, record.as_deref())?;
            if json {
                let value = serde_json::json!({
                    "result": output.result,
                    "plan": output.plan,
                    "execution": output.execution,
                });
                println!("{}", serde_json::to_string_pretty(&value)?);
            } else {
                print_result(&output.result);
            }
        }
        Command::Execute {
            scenario,
            plan: plan_file,
            sim:
                SimArgs {
                    backend,
                    record,
                    json,
                },
        } => {
            let backend = Backend::parse(&backend).context("--backend")?;
            let task = Task::load(&scenario)?;
            let plan = ContactPlan::load(&plan_file)?;
            plan.check_matches(&task).map_err(|why| {
                anyhow::anyhow!(
                    "{}: the plan does not match {}: {why}",
                    plan_file.display(),
                    scenario.display()
                )
            })?;
            let mut recorder = record
                .as_deref()
                .map(|p| Recorder::create(p, &task))
                .transpose()?;
            if let Some(r) = recorder.as_mut() {
                r.plan(&plan);
            }
            let execution = execute_plan(&task, &plan, backend, recorder.as_mut())?;
            let recording = recorder.map(Recorder::finish).transpose()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&execution)?);
            } else {
                println!(
                    "{}: executed on {}: final error {:.2} cm, {:.2} deg{}{} | tracking RMS {:.1} mm | {:.2} s wall, {:.0}x real time",
                    task.name,
                    execution.backend,
                    execution.error_cm,
                    execution.error_deg,
                    if execution.dropped { ", dropped" } else { "" },
                    if execution.knocked_over {
                        ", knocked over"
                    } else {
                        ""
                    },
                    execution.tracking_rms_m * 1e3,
                    execution.wall_time_s,
                    execution.realtime_factor
                );
                if let Some(path) = recording {
                    println!("  recording written to {}", path.display());
                }
            }
        }
        Command::Suite {
            suite,
            threads,
            out,
            backend,
            record,
            fresh,
            bless,
        } => {
            let backend = Backend::parse(&backend).context("--backend")?;
            if threads == 0 {
                anyhow::bail!("--threads must be at least 1");
            }
            let suite_def = Suite::load(&suite)?;
            let results_file = out.join("results.jsonl");
            if fresh && results_file.exists() {
                std::fs::remove_file(&results_file)
                    .with_context(|| format!("{}: cannot remove", results_file.display()))?;
            }
            let started = std::time::Instant::now();
            let bar = indicatif::ProgressBar::new(suite_def.scenarios.len() as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
                    .expect("a valid template"),
            );
            let options = SuiteOptions {
                backend,
                threads,
                out: out.clone(),
                record,
            };
            let mut failures = 0;
            let say = |line: String| bar.suspend(|| println!("{line}"));
            let results = run_suite(&suite_def.scenarios, &Uniform, &options, &mut |event| {
                match event {
                    SuiteEvent::Resumed(r) => say(format!(
                        "{} (resumed from {})",
                        result_line(r),
                        results_file.display()
                    )),
                    SuiteEvent::Done(r) => say(result_line(r)),
                    SuiteEvent::Failed(path, e) => {
                        failures += 1;
                        say(format!("{}: failed: {e}", path.display()));
                    }
                }
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            let command = std::env::args().collect::<Vec<_>>().join(" ");
            let md = summary::suite_markdown(
                &suite_def.name,
                &results,
                started.elapsed().as_secs_f64(),
                &command,
            );
            let md_path = out.join("summary.md");
            std::fs::write(&md_path, md)
                .with_context(|| format!("{}: cannot write", md_path.display()))?;
            let pngs = plots::suite_plots(&results, &out)?;
            println!(
                "{} of {} tasks done in {:.1} s; summary {}, plots {}",
                results.len(),
                suite_def.scenarios.len(),
                started.elapsed().as_secs_f64(),
                md_path.display(),
                pngs.iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if let Some(path) = bless {
                Baseline::from_results(&results).save(&path)?;
                println!("baseline written to {}", path.display());
            }
            if failures > 0 {
                return Ok(ExitCode::from(1));
            }
        }
        Command::Compare { suite, out } => {
            let backends = Backend::available();
            if backends.len() < 2 {
                eprintln!(
                    "note: only {backends:?} in this build; build with --features mujoco to compare"
                );
            }
            let suite_def = Suite::load(&suite)?;
            let mut rows = Vec::new();
            for path in &suite_def.scenarios {
                let task = Task::load(path)?;
                match cross::compare_task(&task, path, &Uniform, &backends)? {
                    Some(row) => {
                        let cells: Vec<String> = row
                            .errors
                            .iter()
                            .map(|(b, e, speed)| {
                                format!("{b:?} {:.2} cm {:.2} deg ({speed:.0} steps/s)", e[0], e[1])
                            })
                            .collect();
                        println!("{}: {} | {}", row.task, row.sequence, cells.join(" | "));
                        rows.push(row);
                    }
                    None => println!("{}: no plan", task.name),
                }
            }
            let command = format!(
                "cargo run --features mujoco -- compare {} --out {}",
                suite.display(),
                out.display()
            );
            std::fs::write(&out, cross::markdown(&rows, &command))
                .with_context(|| format!("{}: cannot write", out.display()))?;
            println!("report written to {}", out.display());
        }
        Command::Table3 { suite, seeds, out } => {
            if seeds == 0 {
                anyhow::bail!("--seeds must be at least 1");
            }
            let suite_def = Suite::load(&suite)?;
            let mut runs = Vec::new();
            for constraints in table3::Constraints::ALL {
                println!("{}:", constraints.label());
                for path in &suite_def.scenarios {
                    let task = Task::load(path)?;
                    let mine = table3::run_seeds(&task, constraints, &Uniform, seeds);
                    let s = table3::Summary::of(&mine);
                    println!(
                        "  {}: {}/{} found, {:.1} evaluations on average ({} worst), {:.3} s on average",
                        task.name, s.success, s.runs, s.evals.0, s.evals.1, s.time.0
                    );
                    runs.extend(mine);
                }
            }
            let command = format!(
                "cargo run -- table3 --suite {} --seeds {seeds} --out {}",
                suite.display(),
                out.display()
            );
            let md = table3::markdown(&runs, seeds, &command);
            std::fs::write(&out, &md)
                .with_context(|| format!("{}: cannot write", out.display()))?;
            let raw = out.with_extension("jsonl");
            let lines: Vec<String> = runs
                .iter()
                .map(serde_json::to_string)
                .collect::<Result<_, _>>()?;
            std::fs::write(&raw, lines.join("\n") + "\n")
                .with_context(|| format!("{}: cannot write", raw.display()))?;
            println!(
                "report written to {} (runs in {})",
                out.display(),
                raw.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn record_plan(path: Option<&Path>, task: &Task, plan: &ContactPlan) -> Result<()> {
    if let Some(path) = path {
        let mut r = Recorder::create(path, task)?;
        r.plan(plan);
        let file = r.finish()?;
        println!("recording written to {}", file.display());
    }
    Ok(())
}

fn result_line(r: &TaskResult) -> String {
    format!(
        "{}: {:?} after {} evaluations ({:.2} s), {} plan(s) executed, kept {}: plan error {:.2} cm, {:.2} deg; simulated ({:?}) {:.2} cm, {:.2} deg{}{}{}",
        r.task,
        r.status,
        r.evaluations,
        r.plan_time_s,
        r.plans_executed,
        r.sequence.as_deref().unwrap_or("none"),
        r.plan_error[0],
        r.plan_error[1],
        r.backend,
        r.sim_error[0],
        r.sim_error[1],
        if r.dropped { ", dropped" } else { "" },
        if r.knocked_over { ", knocked over" } else { "" },
        if r.accepted { "" } else { " (not accepted)" }
    )
}

fn print_result(r: &TaskResult) {
    println!("{}", result_line(r));
    println!(
        "  execution {:.2} s wall, {:.0}x real time, tracking RMS {:.1} mm",
        r.sim_time_s,
        r.realtime_factor,
        r.tracking_rms_m * 1e3
    );
    if let Some(p) = &r.recording {
        println!("  recording written to {}", p.display());
    }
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
