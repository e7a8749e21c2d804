//! `campaign` and `merge`: a campaign's variants run (all, one shard, or one variant alone),
//! their lines kept as they finish, then the report, its plots and the worst variants'
//! recordings; shards of one campaign joined into one report.

use super::{CommandError, guide, load_problems, write_file};
use crate::campaign::run::{
    CAMPAIGN_FORMAT, RunOptions, Shard, VariantLine, campaign_key, line_of, merge_lines,
    run_campaign, run_variant,
};
use crate::campaign::{Campaign, Variant};
use crate::plan::policy::PolicyValue;
use crate::report::campaign::{Header, markdown, plots, worst};
use crate::report::machine_line;
use crate::scenario::ScenarioError;
use crate::settings::Invalid;
use crate::sim::Backend;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `campaign` does.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignCommand {
    /// The campaign file.
    pub file: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// Variants per base scenario instead of the file's `count`.
    pub count: Option<usize>,
    /// Variants run at once.
    pub threads: usize,
    /// The simulator.
    pub backend: Backend,
    /// Run only this shard's variants (and write no report: `merge` does).
    pub shard: Option<Shard>,
    /// Start afresh instead of resuming from this shard's lines.
    pub fresh: bool,
    /// A trained model to guide the searches.
    pub model: Option<PathBuf>,
    /// Worst variants recorded (`worst-I.rrd`) after a whole campaign.
    pub record_worst: usize,
    /// The command line, written into the report.
    pub command_line: String,
}

/// What a campaign's output folder says about the campaign, for `merge` (`campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignInfo {
    /// [`CAMPAIGN_FORMAT`].
    pub format: String,
    /// The campaign's name.
    pub name: String,
    /// The campaign file as given.
    pub file: PathBuf,
    /// Variants in the campaign.
    pub variants: usize,
    /// The digest of its inputs (see [`campaign_key`]).
    pub key: String,
    /// The arguments that select the same variants.
    pub args: String,
}

/// A finished campaign run.
#[derive(Debug, Clone)]
pub struct CampaignReport {
    /// The lines of this run's shard (or of the whole campaign), by index.
    pub lines: Vec<VariantLine>,
    /// Variants this run was to hold.
    pub wanted: usize,
    /// Wall time [s].
    pub wall_s: f64,
    /// The lines file.
    pub lines_file: PathBuf,
    /// The report (none for a shard).
    pub report: Option<PathBuf>,
    /// The plots.
    pub plots: Vec<PathBuf>,
    /// The worst variants' recordings.
    pub recordings: Vec<PathBuf>,
}

/// Loads the campaign with `--count` applied.
fn load(file: &Path, count: Option<usize>) -> Result<Campaign, CommandError> {
    let mut c = Campaign::load(file)?;
    if let Some(n) = count {
        super::at_least_one("count", n)?;
        c.count = n;
    }
    Ok(c)
}

/// The arguments after the campaign file that select the same variants and settings.
fn selecting_args(c: &Campaign, backend: Backend, model: Option<&Path>) -> String {
    let mut args = format!(" --count {}", c.count);
    if backend != Backend::default() {
        args += &format!(" --backend {}", format!("{backend:?}").to_lowercase());
    }
    if let Some(m) = model {
        args += &format!(" --model {}", m.display());
    }
    args
}

/// The guide, checked against every base scenario.
fn campaign_guide(
    c: &Campaign,
    model: Option<&Path>,
) -> Result<Box<dyn PolicyValue>, CommandError> {
    let bases = match model {
        Some(_) => load_problems(&c.bases)?,
        None => Vec::new(),
    };
    let problems: Vec<_> = bases.iter().collect();
    guide(model, &problems)
}

/// The campaign's key (see [`campaign_key`]); a file it cannot read is named.
fn key_of(c: &Campaign, backend: Backend, model: Option<&Path>) -> Result<String, CommandError> {
    campaign_key(c, backend, model).map_err(|source| CommandError::Read {
        path: c.file.clone(),
        source,
    })
}

fn remove(file: &Path) -> Result<(), CommandError> {
    match std::fs::remove_file(file) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(CommandError::Write {
            file: file.to_path_buf(),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// Runs the campaign's variants (this shard's, resuming unless `fresh`); for a whole campaign
/// then writes `report.md`, the plots and the worst variants' recordings. `each` sees every
/// line, with whether it was resumed.
pub fn campaign(
    c: &CampaignCommand,
    each: &mut dyn FnMut(&VariantLine, bool),
) -> Result<CampaignReport, CommandError> {
    super::at_least_one("threads", c.threads)?;
    let campaign = load(&c.file, c.count)?;
    let policy = campaign_guide(&campaign, c.model.as_deref())?;
    let key = key_of(&campaign, c.backend, c.model.as_deref())?;
    std::fs::create_dir_all(&c.out).map_err(|source| CommandError::Write {
        file: c.out.clone(),
        source,
    })?;
    let info = CampaignInfo {
        format: CAMPAIGN_FORMAT.into(),
        name: campaign.name.clone(),
        file: c.file.clone(),
        variants: campaign.len(),
        key: key.clone(),
        args: selecting_args(&campaign, c.backend, c.model.as_deref()),
    };
    write_file(
        &c.out.join("campaign.json"),
        &serde_json::to_string_pretty(&info).expect("campaign info serialises"),
    )?;
    let lines_file = c.out.join(Shard::file_name(c.shard));
    if c.fresh {
        remove(&lines_file)?;
    }
    let options = RunOptions {
        backend: c.backend,
        threads: c.threads,
        lines: lines_file.clone(),
        shard: c.shard,
        key,
    };
    let started = Instant::now();
    let lines = run_campaign(&campaign, policy.as_ref(), &options, each).map_err(campaign_error)?;
    let wall_s = started.elapsed().as_secs_f64();
    let shard = c.shard.unwrap_or(Shard { k: 0, n: 1 });
    let wanted = (0..campaign.len())
        .filter(|i| i % shard.n == shard.k)
        .count();
    let mut report = CampaignReport {
        lines,
        wanted,
        wall_s,
        lines_file,
        report: None,
        plots: Vec::new(),
        recordings: Vec::new(),
    };
    if c.shard.is_none() {
        let (file, plots) =
            write_report(&info, &report.lines, &c.out, Some(wall_s), &c.command_line)?;
        report.report = Some(file);
        report.plots = plots;
        for l in worst(&report.lines, c.record_worst) {
            let v = campaign.variant(l.index)?;
            let file = c.out.join(format!("worst-{}.rrd", l.index));
            run_variant(&v, policy.as_ref(), c.backend, Some(&file))?;
            report.recordings.push(file);
        }
    }
    Ok(report)
}

fn campaign_error(e: crate::campaign::run::CampaignError) -> CommandError {
    CommandError::Campaign(Box::new(e))
}

/// Writes `report.md` and the plots into `out`.
fn write_report(
    info: &CampaignInfo,
    lines: &[VariantLine],
    out: &Path,
    wall_s: Option<f64>,
    command_line: &str,
) -> Result<(PathBuf, Vec<PathBuf>), CommandError> {
    let header = Header {
        name: info.name.clone(),
        file: info.file.clone(),
        variants: info.variants,
        args: info.args.clone(),
        machine: machine_line(),
        command_line: command_line.to_string(),
        wall_s,
    };
    let plots = plots(lines, out)?;
    let file = out.join("report.md");
    write_file(&file, &markdown(&header, lines, &plots))?;
    Ok((file, plots))
}

impl fmt::Display for CampaignReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ok = self.lines.iter().filter(|l| l.outcome.planned()).count();
        writeln!(
            f,
            "{} of {} variants done in {:.1} s ({ok} with a feasible plan); lines {}",
            self.lines.len(),
            self.wanted,
            self.wall_s,
            self.lines_file.display()
        )?;
        match &self.report {
            Some(r) => writeln!(f, "report {}", r.display())?,
            None => writeln!(
                f,
                "a shard writes no report: join the shards with `dexplan merge`"
            )?,
        }
        for r in &self.recordings {
            writeln!(f, "recording {}", r.display())?;
        }
        Ok(())
    }
}

/// What `merge` does.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeCommand {
    /// The shards' output folders.
    pub dirs: Vec<PathBuf>,
    /// Where the merged lines and report go.
    pub out: PathBuf,
    /// The command line, written into the report.
    pub command_line: String,
}

/// A merged campaign.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// Variants merged.
    pub lines: usize,
    /// Variants in the campaign.
    pub variants: usize,
    /// The merged lines file.
    pub lines_file: PathBuf,
    /// The report.
    pub report: PathBuf,
}

/// Joins the lines of shards of one campaign (their folders' `campaign.json` must agree) into
/// `out/variants.jsonl` and writes the report of them.
pub fn merge(m: &MergeCommand) -> Result<MergeReport, CommandError> {
    let mut info: Option<CampaignInfo> = None;
    for dir in &m.dirs {
        let file = dir.join("campaign.json");
        let text = std::fs::read_to_string(&file).map_err(|source| CommandError::Read {
            path: file.clone(),
            source,
        })?;
        let this: CampaignInfo = serde_json::from_str(&text)
            .map_err(|e| ScenarioError::invalid(&file, "campaign.json", e.to_string()))?;
        if this.format != CAMPAIGN_FORMAT {
            let why = format!("`{}`, this dexplan reads `{CAMPAIGN_FORMAT}`", this.format);
            return Err(ScenarioError::invalid(&file, "format", why).into());
        }
        if let Some(first) = &info
            && first.key != this.key
        {
            let why = format!("another campaign than {}", m.dirs[0].display());
            return Err(ScenarioError::invalid(&file, "key", why).into());
        }
        info.get_or_insert(this);
    }
    let Some(info) = info else {
        return Err(CommandError::Option(Invalid::new(
            "merge",
            "give at least one folder",
        )));
    };
    let lines = merge_lines(&m.dirs).map_err(campaign_error)?;
    std::fs::create_dir_all(&m.out).map_err(|source| CommandError::Write {
        file: m.out.clone(),
        source,
    })?;
    write_file(
        &m.out.join("campaign.json"),
        &serde_json::to_string_pretty(&info).expect("campaign info serialises"),
    )?;
    let lines_file = m.out.join(Shard::file_name(None));
    let text: String = lines
        .iter()
        .map(|l| serde_json::to_string(l).expect("a variant line serialises") + "\n")
        .collect();
    write_file(&lines_file, &text)?;
    let (report, _) = write_report(&info, &lines, &m.out, None, &m.command_line)?;
    Ok(MergeReport {
        lines: lines.len(),
        variants: info.variants,
        lines_file,
        report,
    })
}

impl fmt::Display for MergeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} of {} variants merged into {}; report {}",
            self.lines,
            self.variants,
            self.lines_file.display(),
            self.report.display()
        )
    }
}

/// What `campaign FILE --variant I` does.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantCommand {
    /// The campaign file.
    pub file: PathBuf,
    /// Variants per base scenario instead of the file's `count`.
    pub count: Option<usize>,
    /// The variant.
    pub index: usize,
    /// The simulator.
    pub backend: Backend,
    /// A trained model to guide the search.
    pub model: Option<PathBuf>,
    /// Record the kept execution here.
    pub record: Option<PathBuf>,
}

/// One variant run alone.
#[derive(Debug, Clone)]
pub struct VariantReport {
    /// Its line (what `campaign` writes for it).
    pub line: VariantLine,
    /// The recording written, if asked for.
    pub recording: Option<PathBuf>,
}

/// Runs variant `index` alone, exactly as the campaign runs it.
pub fn variant(c: &VariantCommand) -> Result<VariantReport, CommandError> {
    let campaign = load(&c.file, c.count)?;
    if c.index >= campaign.len() {
        let why = format!("the campaign has variants 0..{}", campaign.len());
        return Err(CommandError::Option(Invalid::new("variant", &why)));
    }
    let policy = campaign_guide(&campaign, c.model.as_deref())?;
    let key = key_of(&campaign, c.backend, c.model.as_deref())?;
    let v: Variant = campaign.variant(c.index)?;
    let out = run_variant(&v, policy.as_ref(), c.backend, c.record.as_deref())?;
    Ok(VariantReport {
        line: line_of(&v, &out, &key),
        recording: out.result.recording.clone(),
    })
}

impl fmt::Display for VariantReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let l = &self.line;
        writeln!(
            f,
            "variant {} of {}: {:?}",
            l.index,
            l.base.display(),
            l.outcome
        )?;
        for (k, v) in &l.params {
            writeln!(f, "  {k} = {v}")?;
        }
        if let Some(r) = &l.result {
            writeln!(f, "{r}")?;
        }
        if let Some([cm, deg]) = l.sim_error() {
            writeln!(f, "simulated error {cm:.2} cm {deg:.1}°")?;
        }
        if let Some(p) = &self.recording {
            writeln!(f, "recording {}", p.display())?;
        }
        Ok(())
    }
}
