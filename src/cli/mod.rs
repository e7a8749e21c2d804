//! The clap types of the `dexplan` command line, one file per command group; each command
//! turns its arguments into the typed options of a [`dexplan::commands`] function and prints
//! what it returns.

mod campaign;
mod learning;
mod planning;
mod simulation;
mod suite;
mod tables;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// `dexplan`: contact planning with PVMCTS and ADMM, proved in simulation.
#[derive(Parser)]
#[command(
    name = "dexplan",
    version,
    about = "Contact planning with PVMCTS and ADMM"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a task mode by mode: static or moving, ground contacts, desired wrench range,
    /// and which regions each finger can reach.
    Inspect(planning::InspectArgs),
    /// Solve the contact optimisation for one contact sequence and score it.
    Evaluate(planning::EvaluateArgs),
    /// Search for a feasible contact sequence with PVMCTS and print the plan found.
    Plan(planning::PlanArgs),
    /// Plan a scenario, then execute the plan open-loop in physics simulation.
    Run(simulation::RunArgs),
    /// Execute a saved plan file open-loop in physics simulation.
    Execute(simulation::ExecuteArgs),
    /// Plan and execute every scenario of a suite; results go to DIR as they finish.
    Suite(suite::SuiteArgs),
    /// Plans every scenario of a suite (in the loop on Rapier) and executes each plan on every
    /// backend of this build; writes the errors and speeds side by side.
    Compare(simulation::CompareArgs),
    /// Runs the untrained search over a suite with several seeds and writes paper Table III side
    /// by side with the measurements.
    Table3(tables::Table3Args),
    /// Collects self-play data: the search in training mode (softmax(U/τ) selection, run to the
    /// budget) on random composites (SC, or a mix of primitives), every expanded node a sample (JSON lines; resumed when
    /// the file exists with the same settings).
    Collect(learning::CollectArgs),
    /// Trains the value classifier and the policy-value network on a dataset and writes the
    /// model file, printing each epoch's losses and accuracy.
    Train(learning::TrainArgs),
    /// Trains a model's value classifier on from its weights on states whose label is known
    /// (completion labels from `calibrate --labels-out`, and the states a collection's search
    /// settled), sets its gate again and writes the model with its policy-value network as it
    /// was.
    TrainClassifier(learning::TrainClassifierArgs),
    /// Measures how well a model's value classifier matches searches it was not trained on:
    /// per data file and task length the positive share, mean probability, Brier score,
    /// calibration error, log loss and gate accuracy, then a reliability table
    Calibrate(learning::CalibrateArgs),
    /// Runs a campaign: variants of a base task or suite drawn from the campaign file's
    /// distributions (over the task and, apart, over the simulated world), each planned and
    /// executed; one JSON line per variant as it finishes, then the report with success rates
    /// and their 95 % Wilson intervals, plots and the worst variants' recordings.
    Campaign(campaign::CampaignArgs),
    /// Joins the output folders of a campaign's shards into one lines file and one report.
    Merge(campaign::MergeArgs),
    /// Runs paper Table I: random SC composites (or mixed ones, --primitives) of several
    /// lengths planned by the untrained and the learned search; writes the report with the
    /// paper's numbers beside.
    Table1(tables::Table1Args),
    /// Sets the learned runs of one `table1` runs file against each guide's runs of another on
    /// the same tasks and search seeds (e.g. a new model's `--learned-only` runs against an
    /// earlier report): per T the pairs, fewer / as many / more evaluations, the mean
    /// difference and its 95 % bootstrap interval.
    PairRuns(tables::PairRunsArgs),
}

impl Cli {
    /// Runs the command; exit code 1 where a command found no plan or a task failed.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        match self.command {
            Command::Inspect(a) => a.run(),
            Command::Evaluate(a) => a.run(),
            Command::Plan(a) => a.run(),
            Command::Run(a) => a.run(),
            Command::Execute(a) => a.run(),
            Command::Suite(a) => a.run(),
            Command::Compare(a) => a.run(),
            Command::Table3(a) => a.run(),
            Command::Collect(a) => a.run(),
            Command::Train(a) => a.run(),
            Command::TrainClassifier(a) => a.run(),
            Command::Calibrate(a) => a.run(),
            Command::Table1(a) => a.run(),
            Command::PairRuns(a) => a.run(),
            Command::Campaign(a) => a.run(),
            Command::Merge(a) => a.run(),
        }
    }
}

/// The command line that reproduces this run, for the "Regenerate" line of reports.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).map(|a| quoted(&a)).collect();
    let features = if cfg!(feature = "mujoco") {
        " --features mujoco"
    } else {
        ""
    };
    format!("cargo run{features} -- {}", args.join(" "))
}

/// An argument as a shell would need it.
fn quoted(arg: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c);
    if !arg.is_empty() && arg.chars().all(plain) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// A progress bar drawing `{bar} {pos}/{len}` and then `suffix`.
fn progress_bar(len: usize, suffix: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len as u64);
    let template = format!("{{bar:30}} {{pos}}/{{len}} {suffix}");
    bar.set_style(indicatif::ProgressStyle::with_template(&template).expect("a valid template"));
    bar
}
