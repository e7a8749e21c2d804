//! Running a campaign's variants: each planned with what it believes and executed in its own
//! world, one JSON line per variant as it finishes (resumed when the campaign's inputs are the
//! same), and split into shards by index for many processes or machines.

use super::{Campaign, Variant};
use crate::plan::Problem;
use crate::plan::mcts::SearchStatus;
use crate::plan::modes::ModeRules;
use crate::plan::policy::PolicyValue;
use crate::pool;
use crate::scenario::Inputs;
use crate::scenario::Loaded;
use crate::sim::Backend;
use crate::suite::{RunError, RunOutput, TaskResult, run_goal_in_world, run_in_world};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The format tag of campaign lines.
pub const CAMPAIGN_FORMAT: &str = "dexplan.campaign/1";

/// How a variant ended, checked in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The variant's scenario could not be built, planned or simulated (the reason is in
    /// `why`).
    Invalid,
    /// No sequence the search rules allow reaches the end of the motion (`why` says where
    /// and why).
    NoLegalSequence,
    /// The search found no feasible plan (its best plan was executed once).
    NoFeasiblePlan,
    /// Ended within the scenario's acceptance (`[sim] accept_cm`, `accept_deg`).
    Ok,
    /// The object's up axis ended tilted more than `[sim] tipped_deg` from the goal's.
    Tipped,
    /// The object ended more than `[sim] drop_m` below its goal height.
    Dropped,
    /// A joint torque was at its effort limit in over a quarter of the planned contact time:
    /// the fingers could not push as planned.
    Saturated,
    /// A finger the plan has touching was off the object over a quarter of that time.
    LostContact,
    /// A touching tip ended over 2 cm from its planned point on the object: it slid over it or
    /// out of the grasp.
    Slid,
    /// The object went less than half of the way to the goal (in D).
    NotMoved,
    /// It moved most of the way but ended outside the acceptance.
    OffTarget,
}

impl Outcome {
    /// Every outcome, in report order.
    pub const ALL: [Outcome; 11] = [
        Outcome::Ok,
        Outcome::OffTarget,
        Outcome::NotMoved,
        Outcome::Slid,
        Outcome::LostContact,
        Outcome::Saturated,
        Outcome::Tipped,
        Outcome::Dropped,
        Outcome::NoFeasiblePlan,
        Outcome::NoLegalSequence,
        Outcome::Invalid,
    ];

    /// Whether the search found a feasible plan (the variants the acceptance rates count).
    pub fn planned(self) -> bool {
        !matches!(
            self,
            Outcome::Invalid | Outcome::NoLegalSequence | Outcome::NoFeasiblePlan
        )
    }
}

/// A variant's line in a campaign's JSON-lines file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantLine {
    /// [`CAMPAIGN_FORMAT`].
    pub format: String,
    /// Digest of everything the campaign's results depend on (see [`campaign_key`]).
    pub key: String,
    /// The variant's index.
    pub index: usize,
    /// Its base scenario.
    pub base: PathBuf,
    /// The value drawn for every varied parameter.
    pub params: BTreeMap<String, f64>,
    /// How it ended.
    pub outcome: Outcome,
    /// Why an invalid variant is (none otherwise).
    pub why: Option<String>,
    /// The suite-style result (none for an invalid variant).
    pub result: Option<TaskResult>,
    /// The first executed plan's simulated error [cm, deg].
    pub first_sim_error: Option<[f64; 2]>,
    /// The kept execution's up-axis tilt [deg].
    pub tilt_deg: Option<f64>,
    /// The kept execution's progress toward the goal (1 − D_final / D_start).
    pub progress: Option<f64>,
    /// Its shares of planned contact time with a finger off the object and with a joint at
    /// its effort limit, and the largest drift of a touching tip over the object [m].
    pub contact: Option<[f64; 3]>,
}

impl VariantLine {
    /// The kept execution ended within 1 cm and 5°.
    pub fn tight(&self) -> bool {
        self.sim_error()
            .is_some_and(|[cm, deg]| cm <= 1.0 && deg <= 5.0)
    }

    /// The kept execution's simulated error [cm, deg].
    pub fn sim_error(&self) -> Option<[f64; 2]> {
        self.result.as_ref().and_then(|r| r.sim_error)
    }
}

/// Which variants a process runs: those whose index is `k` modulo `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub k: usize,
    /// Shards in all.
    pub n: usize,
}

impl Shard {
    /// `K/N` (0 ≤ K < N).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("`{text}` is not K/N"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|e| format!("`{text}`: {e}"))
        };
        let shard = Shard {
            k: parse(k)?,
            n: parse(n)?,
        };
        match shard.k < shard.n {
            true => Ok(shard),
            false => Err(format!("`{text}`: K must be below N (K counts from 0)")),
        }
    }

    /// The shard a job array gives: Slurm's `SLURM_ARRAY_TASK_ID` (less
    /// `SLURM_ARRAY_TASK_MIN`) of `SLURM_ARRAY_TASK_COUNT`, or Kubernetes'
    /// `JOB_COMPLETION_INDEX` of `count` (an Indexed Job's completions).
    pub fn from_env(
        var: impl Fn(&str) -> Option<String>,
        count: Option<usize>,
    ) -> Result<Option<Self>, String> {
        let number = |name: &str| -> Result<Option<usize>, String> {
            var(name)
                .map(|v| v.trim().parse().map_err(|e| format!("{name}={v}: {e}")))
                .transpose()
        };
        let slurm = (
            number("SLURM_ARRAY_TASK_ID")?,
            number("SLURM_ARRAY_TASK_COUNT")?,
        );
        if let (Some(id), Some(n)) = slurm {
            let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let k = id
                .checked_sub(min)
                .ok_or("SLURM_ARRAY_TASK_ID below its minimum")?;
            return Shard::parse(&format!("{k}/{n}")).map(Some);
        }
        match (number("JOB_COMPLETION_INDEX")?, count) {
            (Some(k), Some(n)) => Shard::parse(&format!("{k}/{n}")).map(Some),
            (Some(_), None) => Err("JOB_COMPLETION_INDEX is set: give --shards N".into()),
            _ => Ok(None),
        }
    }

    /// The lines file of this shard.
    pub fn file_name(shard: Option<Shard>) -> String {
        match shard {
            Some(s) => format!("variants-{}-of-{}.jsonl", s.k, s.n),
            None => "variants.jsonl".into(),
        }
    }
}

/// The digest of everything a campaign's lines depend on besides the code: the campaign file,
/// each base scenario's bytes (with its finger model), the variants per base, the model file
/// and the backend.
pub fn campaign_key(
    c: &Campaign,
    backend: Backend,
    model: Option<&Path>,
) -> std::io::Result<String> {
    let mut hash = Sha256::new();
    hash.update(std::fs::read(&c.file)?);
    for base in &c.bases {
        let inputs = Inputs::of(base, model)?;
        hash.update(format!("\0{}\0{:?}", inputs.scenario, inputs.model));
    }
    hash.update(format!("\0{}\0{backend:?}", c.count));
    Ok(hash.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// How to run a campaign.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Backend to execute on.
    pub backend: Backend,
    /// Variants run at once.
    pub threads: usize,
    /// The lines file.
    pub lines: PathBuf,
    /// Which variants (all when none).
    pub shard: Option<Shard>,
    /// The key of the lines (see [`campaign_key`]).
    pub key: String,
}

/// Plans variant `v` with `policy` and proves the plans on what it believes, then runs the
/// kept plan in its world (when the campaign varies the world at all).
pub fn run_variant(
    v: &Variant,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
) -> Result<RunOutput, RunError> {
    let mismatch = v.params.keys().any(|k| k.starts_with("world."));
    match (&v.believed, &v.world) {
        (Loaded::Motion(believed), Loaded::Motion(world)) => {
            let world = mismatch.then_some(world.as_ref());
            run_in_world(believed, world, &v.base, policy, backend, record)
        }
        (Loaded::Goal(believed), Loaded::Goal(world)) => {
            let world = mismatch.then_some(world.as_ref());
            run_goal_in_world(believed, world, policy, backend, record, None, &|_| {})
        }
        _ => unreachable!("a variant's belief and world come from one file"),
    }
}

/// Share of the planned contact time above which saturation or lost contact is the cause.
const CAUSE_SHARE: f64 = 0.25;
/// Drift of a touching tip over the object above which it slid [m].
const SLID_M: f64 = 0.02;

/// The line of a variant that was run.
pub fn line_of(v: &Variant, out: &RunOutput, key: &str) -> VariantLine {
    let r = &out.result;
    let e = out.execution.as_ref();
    // A search that ran out of legal sequences either had none (a dead end of the mode rules)
    // or evaluated every one and found none feasible.
    let dead_end = match r.status {
        SearchStatus::NoLegalSequence => match &v.believed {
            Loaded::Motion(s) => no_legal_sequence(&s.problem),
            Loaded::Goal(_) => r.motion.as_ref().and_then(|m| m.unreachable.clone()),
        },
        _ => None,
    };
    let outcome = match (&dead_end, r.feasible_plans, e) {
        (Some(_), 0, _) => Outcome::NoLegalSequence,
        (_, 0, _) | (_, _, None) => Outcome::NoFeasiblePlan,
        (_, _, Some(_)) if r.accepted => Outcome::Ok,
        (_, _, Some(e)) if e.tipped => Outcome::Tipped,
        (_, _, Some(e)) if e.dropped => Outcome::Dropped,
        (_, _, Some(e)) if e.saturated > CAUSE_SHARE => Outcome::Saturated,
        (_, _, Some(e)) if e.contact_lost > CAUSE_SHARE => Outcome::LostContact,
        (_, _, Some(e)) if e.contact_drift_m > SLID_M => Outcome::Slid,
        (_, _, Some(e)) if e.progress < 0.5 => Outcome::NotMoved,
        _ => Outcome::OffTarget,
    };
    VariantLine {
        format: CAMPAIGN_FORMAT.into(),
        key: key.into(),
        index: v.index,
        base: v.base.clone(),
        params: v.params.clone(),
        outcome,
        why: dead_end,
        result: Some(r.clone()),
        first_sim_error: out.first_sim_error,
        tilt_deg: e.map(|e| e.tilt_deg),
        progress: e.map(|e| e.progress),
        contact: e.map(|e| [e.contact_lost, e.saturated, e.contact_drift_m]),
    }
}

/// Why a problem has no legal sequence, where the mode rules tell.
fn no_legal_sequence(problem: &Problem) -> Option<String> {
    let reach = problem.reachability();
    let rules = ModeRules::new(&problem.task, reach);
    rules.dead_end().map(|end| rules.explain(&end, reach))
}

/// Why a campaign run stopped.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// A line that is not a variant line, or one of another campaign.
    #[error("{file}: line {line}: {why}; pass --fresh to start again, or choose another --out")]
    Line {
        /// The lines file.
        file: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// Reading or writing a file failed.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// The complete lines of a lines file (none when there is none); with `cut_torn` a torn last
/// line is cut off the file (its variant runs again); a line of another key than `key` is an
/// error.
pub fn read_lines(
    path: &Path,
    key: Option<&str>,
    cut_torn: bool,
) -> Result<Vec<VariantLine>, CampaignError> {
    let io = |source| CampaignError::Io {
        file: path.to_path_buf(),
        source,
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(e)),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    if complete < text.len() && cut_torn {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        f.set_len(complete as u64).map_err(io)?;
    }
    let bad = |line: usize, why: String| CampaignError::Line {
        file: path.to_path_buf(),
        line,
        why,
    };
    let mut lines = Vec::new();
    for (i, text) in text[..complete].lines().enumerate() {
        let l: VariantLine = serde_json::from_str(text).map_err(|e| bad(i + 1, e.to_string()))?;
        if l.format != CAMPAIGN_FORMAT {
            return Err(bad(
                i + 1,
                format!(
                    "format `{}`, this dexplan reads `{CAMPAIGN_FORMAT}`",
                    l.format
                ),
            ));
        }
        if key.is_some_and(|k| k != l.key) {
            return Err(bad(
                i + 1,
                "made by another campaign file, base scenario, model, count or backend".into(),
            ));
        }
        lines.push(l);
    }
    Ok(lines)
}

fn append(path: &Path, line: &VariantLine) -> Result<(), CampaignError> {
    let text = serde_json::to_string(line).expect("a variant line serialises");
    crate::atomic::append_line(path, &text).map_err(|source| CampaignError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Runs every variant of `campaign` in the shard that `lines` does not hold yet, appending each
/// line as it finishes; `each` sees every line (resumed ones first). Returns all the lines of
/// the file, by index.
pub fn run_campaign(
    campaign: &Campaign,
    policy: &dyn PolicyValue,
    o: &RunOptions,
    each: &mut dyn FnMut(&VariantLine, bool),
) -> Result<Vec<VariantLine>, CampaignError> {
    let mut lines = read_lines(&o.lines, Some(&o.key), true)?;
    lines.sort_by_key(|l| l.index);
    lines.dedup_by_key(|l| l.index);
    for l in &lines {
        each(l, true);
    }
    let shard = o.shard.unwrap_or(Shard { k: 0, n: 1 });
    let todo: Vec<usize> = (0..campaign.len())
        .filter(|i| i % shard.n == shard.k)
        .filter(|i| lines.binary_search_by_key(i, |l| l.index).is_err())
        .collect();
    let work = |&index: &usize| -> Result<VariantLine, CampaignError> {
        let v = match campaign.variant(index) {
            Ok(v) => v,
            Err(e) => return Ok(invalid_line(campaign, index, &o.key, e.to_string())),
        };
        Ok(match run_variant(&v, policy, o.backend, None) {
            Ok(out) => line_of(&v, &out, &o.key),
            Err(e) => VariantLine {
                params: v.params.clone(),
                ..invalid_line(campaign, index, &o.key, e.to_string())
            },
        })
    };
    pool::run(&todo, o.threads, work, |_, line| {
        let line = line?;
        append(&o.lines, &line)?;
        each(&line, false);
        lines.push(line);
        Ok::<(), CampaignError>(())
    })?;
    lines.sort_by_key(|l| l.index);
    Ok(lines)
}

fn invalid_line(c: &Campaign, index: usize, key: &str, why: String) -> VariantLine {
    VariantLine {
        format: CAMPAIGN_FORMAT.into(),
        key: key.into(),
        index,
        base: c.bases[(index / c.count).min(c.bases.len() - 1)].clone(),
        params: BTreeMap::new(),
        outcome: Outcome::Invalid,
        why: Some(why),
        result: None,
        first_sim_error: None,
        tilt_deg: None,
        progress: None,
        contact: None,
    }
}

/// The lines of every `variants*.jsonl` in `dirs`, one per index (shards of one campaign); lines
/// of different keys are an error naming the file.
pub fn merge_lines(dirs: &[PathBuf]) -> Result<Vec<VariantLine>, CampaignError> {
    let mut all: BTreeMap<usize, VariantLine> = BTreeMap::new();
    let mut key: Option<String> = None;
    for dir in dirs {
        let io = |source| CampaignError::Io {
            file: dir.clone(),
            source,
        };
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(io)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().is_some_and(|n| {
                    let n = n.to_string_lossy();
                    n.starts_with("variants") && n.ends_with(".jsonl")
                })
            })
            .collect();
        files.sort();
        for file in files {
            for l in read_lines(&file, key.as_deref(), false)? {
                key.get_or_insert_with(|| l.key.clone());
                all.entry(l.index).or_insert(l);
            }
        }
    }
    Ok(all.into_values().collect())
}
