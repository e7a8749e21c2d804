//! `suite`, with a progress bar over the scenarios.

use super::{command_line, progress_bar};
use dexplan::commands::suite::{SuiteCommand, suite};
use dexplan::scenario::Suite;
use dexplan::sim::Backend;
use dexplan::suite::SuiteEvent;
use std::path::PathBuf;
use std::process::ExitCode;

/// `dexplan suite`.
#[derive(clap::Args)]
pub struct SuiteArgs {
    /// Suite file.
    suite: PathBuf,
    /// Scenarios run in parallel.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Output folder: results.jsonl, summary.md, PNG plots, recordings.
    #[arg(long, default_value = "out/suite")]
    out: PathBuf,
    /// Simulator backend.
    #[arg(long, value_enum, default_value_t = Backend::Rapier)]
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
}

impl SuiteArgs {
    /// Exit code 1 when a scenario could not be run.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let command = SuiteCommand {
            suite: self.suite,
            threads: self.threads,
            out: self.out,
            backend: self.backend,
            record: self.record,
            fresh: self.fresh,
            bless: self.bless,
            model: self.model,
            command_line: command_line(),
        };
        let scenarios = Suite::load(&command.suite)?.scenarios.len();
        let bar = progress_bar(scenarios, "{msg}");
        let results_file = command.out.join("results.jsonl");
        let report = suite(&command, &mut |event| {
            let line = match event {
                SuiteEvent::Resumed(r) => {
                    format!("{r} (resumed from {})", results_file.display())
                }
                SuiteEvent::Done(r) => r.to_string(),
                SuiteEvent::Failed(path, e) => format!("{}: failed: {e}", path.display()),
                SuiteEvent::TornLine(file) => {
                    bar.suspend(|| {
                        println!(
                            "{}: the last line was cut short (a run killed while writing it) \
                             and was dropped; its task runs again",
                            file.display()
                        )
                    });
                    return;
                }
            };
            bar.suspend(|| println!("{line}"));
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        print!("{report}");
        Ok(match report.failures {
            0 => ExitCode::SUCCESS,
            _ => ExitCode::from(1),
        })
    }
}
