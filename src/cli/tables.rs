//! `table3` and `table1`.

use super::command_line;
use dexplan::commands::tables::{
    PairRunsCommand, Table1Command, Table3Command, pair_runs, table1_command, table3_command,
};
use dexplan::experiment::table1::Table1Settings;
use dexplan::motion::Primitive;
use std::path::PathBuf;
use std::process::ExitCode;

/// `dexplan table3`.
#[derive(clap::Args)]
pub struct Table3Args {
    /// Suite of primitive scenarios.
    #[arg(long, default_value = "scenarios/primitives/suite.toml")]
    suite: PathBuf,
    /// Seeds per task (0..N).
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Markdown report to write.
    #[arg(long, default_value = "reports/table3.md")]
    out: PathBuf,
}

impl Table3Args {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = Table3Command {
            suite: self.suite,
            seeds: self.seeds,
            out: self.out,
            command_line: command_line(),
        };
        let files = table3_command(&command, &mut |e| println!("{e}"))?;
        print!("{files}");
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan table1`.
#[derive(clap::Args)]
pub struct Table1Args {
    /// Model file of the learned search.
    #[arg(long, default_value = "assets/models/sc_long.json")]
    model: PathBuf,
    /// Segments per task, comma-separated (T = 48 per segment).
    #[arg(long, default_value = "1,2,3,4,6,8", value_delimiter = ',')]
    segments: Vec<usize>,
    /// Tasks per length.
    #[arg(long, default_value_t = 20)]
    tasks: usize,
    /// Index i of the first motion seed tried per length (seeds 1000·segments + i on): e.g. 500
    /// for tasks held apart from the table's own, to judge a model on before the table.
    #[arg(long, default_value_t = 0)]
    first_task: usize,
    /// Primitives each segment is drawn from, comma-separated (default SC, the paper's table;
    /// e.g. S,SC,R,L,P for mixed composites).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "SC")]
    primitives: Vec<Primitive>,
    /// Evaluation budget.
    #[arg(long, default_value_t = 50)]
    budget: usize,
    /// Searches per task and guide, with search seeds 0, 1, … (each a run of the table).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    search_seeds: u16,
    /// Tasks planned in parallel.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Plan in stages of this many segments (0: the whole motion at once; default: the base
    /// scenario's `[planner.mcts] stage_segments`).
    #[arg(long)]
    stage_segments: Option<usize>,
    /// ADMM restarts from other contact locations after an infeasible run (default: the base
    /// scenario's `[planner.admm] restarts`).
    #[arg(long)]
    admm_restarts: Option<usize>,
    /// Plan with the learned search only (the untrained rows do not read the model).
    #[arg(long)]
    learned_only: bool,
    /// Markdown report to write (the runs go beside it as .jsonl).
    #[arg(long, default_value = "reports/table1.md")]
    out: PathBuf,
}

impl Table1Args {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = Table1Command {
            model: self.model,
            learned_only: self.learned_only,
            settings: Table1Settings {
                segments: self.segments,
                primitives: self.primitives,
                tasks: self.tasks,
                first_task: self.first_task,
                budget: self.budget,
                workers: self.workers,
                stage_segments: self.stage_segments,
                search_seeds: usize::from(self.search_seeds),
                admm_restarts: self.admm_restarts,
                ..Table1Settings::default()
            },
            out: self.out,
            command_line: command_line(),
        };
        let files = table1_command(&command, &mut |e| println!("{e}"))?;
        print!("{files}");
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan pair-runs`.
#[derive(clap::Args)]
pub struct PairRunsArgs {
    /// Runs file (`.jsonl` beside a `table1` report) whose learned runs are judged, e.g. of
    /// `table1 --learned-only --model NEW`.
    runs: PathBuf,
    /// Runs file of an earlier report with the same table settings, whose runs of each guide
    /// they are set against.
    base: PathBuf,
    /// Markdown file to write the comparison to as well.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl PairRunsArgs {
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = PairRunsCommand {
            runs: self.runs,
            base: self.base,
            out: self.out,
        };
        print!("{}", pair_runs(&command)?);
        Ok(ExitCode::SUCCESS)
    }
}
