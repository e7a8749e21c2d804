//! `campaign` (all variants, one shard, or one variant alone) and `merge`.

use super::{command_line, progress_bar};
use anyhow::Context;
use dexplan::campaign::Campaign;
use dexplan::campaign::run::{Outcome, Shard};
use dexplan::commands::campaign::{
    CampaignCommand, MergeCommand, VariantCommand, campaign, merge, variant,
};
use dexplan::report::campaign::task_of;
use dexplan::sim::Backend;
use std::path::PathBuf;
use std::process::ExitCode;

/// `dexplan campaign`.
#[derive(clap::Args)]
pub struct CampaignArgs {
    /// Campaign file (TOML: a base scenario or suite and the distributions of its variants).
    file: PathBuf,
    /// Output folder: variants.jsonl (or variants-K-of-N.jsonl), report.md, by_*.png,
    /// worst-I.rrd.
    #[arg(long, default_value = "out/campaign")]
    out: PathBuf,
    /// Variants per base scenario (default: the file's `count`).
    #[arg(long)]
    count: Option<usize>,
    /// Variants run in parallel.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Simulator backend.
    #[arg(long, value_enum, default_value_t = Backend::Rapier)]
    backend: Backend,
    /// Run only the variants whose index is K modulo N (K counts from 0); also taken from
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with --shards.
    #[arg(long, value_parser = Shard::parse, conflicts_with = "variant")]
    shard: Option<Shard>,
    /// Shards in all, for Kubernetes' JOB_COMPLETION_INDEX.
    #[arg(long)]
    shards: Option<usize>,
    /// Start afresh instead of resuming from the lines file.
    #[arg(long)]
    fresh: bool,
    /// Guide the searches with this trained model (default: the untrained search).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Worst variants recorded to worst-I.rrd after a whole campaign.
    #[arg(long, default_value_t = 3)]
    record_worst: usize,
    /// Run this variant alone (prints its draws and result; nothing is written but --record).
    #[arg(long)]
    variant: Option<usize>,
    /// With --variant: record its kept execution to this .rrd file.
    #[arg(long, requires = "variant")]
    record: Option<PathBuf>,
}

impl CampaignArgs {
    /// Exit code 1 when a variant alone did not end within its acceptance.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        if let Some(index) = self.variant {
            let report = variant(&VariantCommand {
                file: self.file,
                count: self.count,
                index,
                backend: self.backend,
                model: self.model,
                record: self.record,
            })?;
            print!("{report}");
            return Ok(match report.line.outcome {
                Outcome::Ok => ExitCode::SUCCESS,
                _ => ExitCode::from(1),
            });
        }
        let shard = match self.shard {
            Some(s) => Some(s),
            None => Shard::from_env(|v| std::env::var(v).ok(), self.shards)
                .map_err(anyhow::Error::msg)
                .context("--shard from the job array's environment")?,
        };
        let command = CampaignCommand {
            file: self.file,
            out: self.out,
            count: self.count,
            threads: self.threads,
            backend: self.backend,
            shard,
            fresh: self.fresh,
            model: self.model,
            record_worst: self.record_worst,
            command_line: command_line(),
        };
        let c = Campaign::load(&command.file)?;
        let all = command.count.unwrap_or(c.count) * c.bases.len();
        let s = shard.unwrap_or(Shard { k: 0, n: 1 });
        let bar = progress_bar((0..all).filter(|i| i % s.n == s.k).count(), "{msg}");
        let report = campaign(&command, &mut |line, resumed| {
            let error = line
                .sim_error()
                .map_or("–".into(), |[cm, deg]| format!("{cm:.2} cm {deg:.1}°"));
            let resumed = if resumed { " (resumed)" } else { "" };
            let text = format!(
                "variant {} {}: {:?}, {error}{resumed}",
                line.index,
                task_of(line),
                line.outcome
            );
            bar.suspend(|| println!("{text}"));
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        print!("{report}");
        Ok(ExitCode::SUCCESS)
    }
}

/// `dexplan merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Output folders of shards of one campaign.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where the merged variants.jsonl, report.md and plots go.
    #[arg(long, default_value = "out/campaign")]
    out: PathBuf,
}

impl MergeArgs {
    /// Always exit code 0 when the report was written.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        let report = merge(&MergeCommand {
            dirs: self.dirs,
            out: self.out,
            command_line: command_line(),
        })?;
        print!("{report}");
        Ok(ExitCode::SUCCESS)
    }
}
