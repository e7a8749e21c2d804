//! The `dexplan` command line: inspect, evaluate, plan, run (plan + simulate), execute, suite,
//! compare, table3, and learning: collect, train, table1. `main` parses the arguments; `run` does the work.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dexplan::inspect::InspectReport;
use dexplan::learn::{self, CollectSettings, Learned, Model, TrainSettings};
use dexplan::plan::contact_plan::{ContactPlan, evaluate};
use dexplan::plan::mcts::{MctsSettings, SearchOutcome, SearchStatus, plan};
use dexplan::plan::policy::{PolicyValue, Uniform};
use dexplan::plan::sequence::ContactSequence;
use dexplan::record::Recorder;
use dexplan::report::baseline::Baseline;
use dexplan::report::{cross, plots, summary};
use dexplan::report::{table1, table3};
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
        #[arg(long, value_enum, default_value_t)]
        backend: Backend,
        /// Write one Rerun recording per task into the output folder.
        #[arg(long)]
        record: bool,
        /// Start afresh instead of resuming from DIR/results.jsonl.
        #[arg(long)]
        fresh: bool,
        /// Write the simulated pose errors as the new regression baseline to this file.
        #[arg(long)]
        bless: Option<PathBuf>,
        /// Guide the searches with this trained model (default: the untrained search).
        #[arg(long)]
        model: Option<PathBuf>,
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
    /// Collects self-play data: the search in training mode (softmax(U/τ) selection, run to the
    /// budget) on random SC composites, every expanded node a sample (JSON lines; resumed when
    /// the file exists with the same settings).
    Collect {
        /// Dataset file to write.
        #[arg(long, default_value = "data/sc96.jsonl")]
        out: PathBuf,
        /// Tasks (task i uses motion seed SEED + i).
        #[arg(long, default_value_t = CollectSettings::default().tasks)]
        tasks: usize,
        /// Evaluations per search.
        #[arg(long, default_value_t = CollectSettings::default().budget)]
        budget: usize,
        /// SC segments per task (T = 48 per segment).
        #[arg(long, default_value_t = CollectSettings::default().segments)]
        segments: usize,
        /// First motion seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Temperature τ of the selection.
        #[arg(long, default_value_t = CollectSettings::default().temperature)]
        temperature: f64,
        /// Searches run in parallel.
        #[arg(long, default_value_t = 2)]
        workers: usize,
        /// Base scenario (only its motion is replaced).
        #[arg(long, default_value = learn::tasks::COLLECT_SCENARIO)]
        scenario: PathBuf,
        /// Start afresh instead of resuming.
        #[arg(long)]
        fresh: bool,
        /// Guide the searches with this model (a second self-play round).
        #[arg(long)]
        model: Option<PathBuf>,
    },
    /// Trains the value classifier and the policy-value network on a dataset and writes the
    /// model file, printing each epoch's losses and accuracy.
    Train {
        /// Dataset files from `collect` (repeat or comma-separate for several).
        #[arg(long, default_value = "data/sc96.jsonl", value_delimiter = ',', num_args = 1..)]
        data: Vec<PathBuf>,
        /// Model file to write.
        #[arg(long, default_value = "assets/models/sc96.json")]
        out: PathBuf,
        /// Seed of weights, split, shuffling and dropout.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Most epochs per network.
        #[arg(long, default_value_t = TrainSettings::default().epochs)]
        epochs: usize,
        /// Epochs without a better validation loss before stopping.
        #[arg(long, default_value_t = TrainSettings::default().patience)]
        patience: usize,
        /// Mini-batch size.
        #[arg(long, default_value_t = TrainSettings::default().batch)]
        batch: usize,
        /// Adam step size.
        #[arg(long, default_value_t = TrainSettings::default().learning_rate)]
        learning_rate: f64,
        /// Precision the classifier's gate must reach on the validation samples.
        #[arg(long, default_value_t = TrainSettings::default().gate_precision)]
        gate_precision: f64,
        /// Print every epoch (default: only the improving ones and the first).
        #[arg(long)]
        verbose: bool,
    },
    /// Runs paper Table I: random SC composites of several lengths planned by the untrained and
    /// the learned search; writes the report with the paper's numbers beside.
    Table1 {
        /// Model file of the learned search.
        #[arg(long, default_value = "assets/models/sc96.json")]
        model: PathBuf,
        /// Segments per task, comma-separated (T = 48 per segment).
        #[arg(long, default_value = "1,2,3,4,6,8", value_delimiter = ',')]
        segments: Vec<usize>,
        /// Tasks per length.
        #[arg(long, default_value_t = 20)]
        tasks: usize,
        /// Evaluation budget.
        #[arg(long, default_value_t = 50)]
        budget: usize,
        /// Tasks planned in parallel.
        #[arg(long, default_value_t = 2)]
        workers: usize,
        /// Markdown report to write (the runs go beside it as .jsonl).
        #[arg(long, default_value = "reports/table1.md")]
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
    #[arg(long, value_enum, default_value_t)]
    backend: Backend,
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
    /// Guide the search with this trained model (default: the untrained search).
    #[arg(long)]
    model: Option<PathBuf>,
}

/// The guide of a search: the model file's, checked against the tasks, or the untrained one.
fn guide(model: Option<&Path>, tasks: &[&Task]) -> Result<Box<dyn PolicyValue>> {
    let Some(path) = model else {
        return Ok(Box::new(Uniform));
    };
    let m = Model::load(path)?;
    for task in tasks {
        m.check_task(task, path)?;
    }
    Ok(Box::new(Learned::new(m, "trained")?))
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
        s.validate().map_err(|e| anyhow::anyhow!("--{e}"))?;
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
    // candle's matrix products use RAYON_NUM_THREADS threads: one is the fastest for these small
    // networks (measured: 8.8 ms a training step with one, 16.7 ms with two) and leaves the
    // cores to the searches.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: no other thread exists yet.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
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
                    "  final pose error {:.3} cm, {:.3} deg, D = {:.5} (largest on the way {:.5}) -> reward {:.4}, {} | {:.1} ms (ADMM {:.1} ms)",
                    e.error_cm,
                    e.error_deg,
                    e.distance,
                    e.path_distance,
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
            let policy = guide(search.model.as_deref(), &[&task])?;
            let outcome = plan(&task, policy.as_ref(), &settings);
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
            let mut task = Task::load(&scenario)?;
            task.planner.mcts = search.settings(&task)?;
            let policy = guide(search.model.as_deref(), &[&task])?;
            let output = run_task(
                &task,
                &scenario,
                policy.as_ref(),
                backend,
                record.as_deref(),
            )?;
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
            model,
        } => {
            if threads == 0 {
                anyhow::bail!("--threads must be at least 1");
            }
            let suite_def = Suite::load(&suite)?;
            let policy = match &model {
                Some(_) => {
                    let tasks: Vec<Task> = suite_def
                        .scenarios
                        .iter()
                        .map(|p| Task::load(p))
                        .collect::<Result<_, _>>()?;
                    guide(model.as_deref(), &tasks.iter().collect::<Vec<_>>())?
                }
                None => Box::new(Uniform),
            };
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
            let results = run_suite(
                &suite_def.scenarios,
                policy.as_ref(),
                &options,
                &mut |event| {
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
                },
            )?;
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
            write_report(&out, &table3::markdown(&runs, seeds, &command), &runs)?;
        }
        Command::Collect {
            out,
            tasks,
            budget,
            segments,
            seed,
            temperature,
            workers,
            scenario,
            fresh,
            model,
        } => {
            let settings = CollectSettings {
                scenario,
                tasks,
                segments,
                budget,
                seed,
                temperature,
                model,
            };
            collect_data(&settings, &out, workers, fresh)?;
        }
        Command::Train {
            data,
            out,
            seed,
            epochs,
            patience,
            batch,
            learning_rate,
            gate_precision,
            verbose,
        } => {
            let settings = TrainSettings {
                seed,
                epochs,
                patience,
                batch,
                learning_rate,
                gate_precision,
                ..TrainSettings::default()
            };
            train_model(&data, &out, &settings, verbose)?;
        }
        Command::Table1 {
            model,
            segments,
            tasks,
            budget,
            workers,
            out,
        } => {
            let settings = table1::Table1Settings {
                segments,
                tasks,
                budget,
                workers,
                ..table1::Table1Settings::default()
            };
            run_table1(&settings, &model, &out)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `dexplan collect`: the collection with a progress bar and a closing line.
fn collect_data(settings: &CollectSettings, out: &Path, workers: usize, fresh: bool) -> Result<()> {
    let started = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(settings.tasks as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} tasks {elapsed} (ETA {eta}) {msg}",
        )
        .expect("a valid template"),
    );
    let (mut samples, mut positives, mut feasible) = (0, 0, 0);
    let written = learn::collect(settings, out, workers, fresh, &mut |r| {
        samples += r.samples.len();
        positives += r.samples.iter().filter(|s| s.positive()).count();
        feasible += (r.feasible > 0) as usize;
        bar.inc(1);
        bar.set_message(format!("{samples} samples, {positives} positive"));
    })?;
    bar.finish_and_clear();
    let data = learn::Dataset::load(out)?;
    println!(
        "{written} tasks collected in {:.1} s ({} in the file, {feasible} of the new ones with a feasible sequence); {samples} new samples, {positives} positive; written to {}",
        started.elapsed().as_secs_f64(),
        data.tasks.len(),
        out.display()
    );
    Ok(())
}

/// `dexplan train`: trains, prints the epochs, writes the model.
fn train_model(
    data: &[PathBuf],
    out: &Path,
    settings: &TrainSettings,
    verbose: bool,
) -> Result<()> {
    let started = std::time::Instant::now();
    let datasets = data
        .iter()
        .map(|p| Ok((p.clone(), learn::Dataset::load(p)?)))
        .collect::<Result<Vec<_>>>()?;
    let model = learn::train(&datasets, settings, &mut |e| {
        if verbose || e.best || e.epoch == 1 {
            println!(
                "{:?} epoch {:>3}: train loss {:.4}, validation loss {:.4}, accuracy {:.3} ({:.1} s){}",
                e.net,
                e.epoch,
                e.train_loss,
                e.validation_loss,
                e.validation_accuracy,
                e.seconds,
                if e.best { " *" } else { "" }
            );
        }
    })?;
    model.save(out)?;
    let i = &model.info;
    println!(
        "classifier: best epoch {} of {}, validation balanced accuracy {:.3} (positives weighted {:.2}), gate {:.3}; policy-value: best epoch {} of {}, validation top-1 {:.3}",
        i.classifier.best_epoch,
        i.classifier.epochs,
        i.classifier.validation_accuracy,
        i.classifier.positive_weight,
        i.gate,
        i.policy_value.best_epoch,
        i.policy_value.epochs,
        i.policy_value.validation_accuracy
    );
    println!(
        "trained on {} samples ({} positive) of {} tasks in {:.1} s; model written to {}",
        i.data.samples,
        i.data.positives,
        i.data.tasks,
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// `dexplan table1`: both searches on every test task, the report and the raw runs.
fn run_table1(settings: &table1::Table1Settings, model: &Path, out: &Path) -> Result<()> {
    let started = std::time::Instant::now();
    let learned = Learned::new(Model::load(model)?, "trained")?;
    let probe = learn::tasks::composite_task(&settings.scenario, 1, 0)?;
    learned.model().check_task(&probe, model)?;
    let guides: [(&str, &dyn PolicyValue); 2] = [("untrained", &Uniform), ("trained", &learned)];
    let sets = table1::test_tasks(settings)?;
    for set in &sets {
        println!(
            "{} segments: {} test tasks ({} seeds passed over: no complete legal sequence)",
            set.segments,
            set.tasks.len(),
            set.skipped
        );
    }
    let runs = table1::run_table1(settings, &sets, &guides, &|r| {
        println!(
            "T = {:>3} task {:>2} {:>9}: {:?} after {:>2} evaluations, {:.2} s",
            r.steps,
            r.motion_seed % 1000,
            r.model,
            r.run.status,
            r.run.evaluations,
            r.run.time_s
        );
    });
    let segments: Vec<String> = settings.segments.iter().map(|k| k.to_string()).collect();
    let command = format!(
        "cargo run -- table1 --model {} --segments {} --tasks {} --budget {} --workers {} --out {}",
        model.display(),
        segments.join(","),
        settings.tasks,
        settings.budget,
        settings.workers,
        out.display()
    );
    let i = &learned.model().info;
    let collected = i.data.settings.first().cloned().unwrap_or_default();
    let notes = format!(
        "Model `{}`: trained on {} task searches of {} SC segments from {} ({} samples, {} positive; collected with budget {}, τ = {}), classifier validation balanced accuracy {:.3} (gate {:.3}), policy top-1 {:.3}. Whole table: {:.0} s.",
        model.display(),
        i.data.tasks,
        collected.segments,
        i.data.files.join(" + "),
        i.data.samples,
        i.data.positives,
        collected.budget,
        collected.temperature,
        i.classifier.validation_accuracy,
        i.gate,
        i.policy_value.validation_accuracy,
        started.elapsed().as_secs_f64()
    );
    let md = table1::markdown(&runs, &sets, settings, &notes, &command);
    write_report(out, &md, &runs)
}

/// Writes a Markdown report and its runs as JSON lines beside it (same name, `.jsonl`).
fn write_report<T: serde::Serialize>(out: &Path, markdown: &str, runs: &[T]) -> Result<()> {
    std::fs::write(out, markdown).with_context(|| format!("{}: cannot write", out.display()))?;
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
    Ok(())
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
