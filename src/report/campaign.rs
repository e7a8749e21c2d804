//! The campaign report: success rates with 95 % Wilson intervals per base task and overall,
//! first-plan success, how the variants ended, the worst variants with the command that
//! reproduces each, and success and error against every varied parameter (PNG).

use crate::campaign::run::{Outcome, VariantLine};
use crate::report::plots::{Panel, PlotError, draw};
use plotters::style::RGBColor;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The 95 % Wilson score interval of `k` successes in `n` trials ([0, 1] when `n` is 0).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (z, n, p) = (1.959_963_984_540_054, n as f64, k as f64 / n as f64);
    let denominator = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denominator;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Ended within `cm` and `deg`.
fn within(error: Option<[f64; 2]>, cm: f64, deg: f64) -> bool {
    error.is_some_and(|[c, d]| c <= cm && d <= deg)
}

/// A variant's base task: its base scenario's file stem.
pub fn task_of(line: &VariantLine) -> String {
    line.base
        .file_stem()
        .map_or("?".into(), |s| s.to_string_lossy().into_owned())
}

/// What the report says about where it came from.
#[derive(Debug, Clone)]
pub struct Header {
    /// The campaign's name.
    pub name: String,
    /// The campaign file as given on the command line.
    pub file: PathBuf,
    /// Variants in the campaign.
    pub variants: usize,
    /// The extra arguments that select the same variants (`--count`, `--backend`, `--model`).
    pub args: String,
    /// Machine and date.
    pub machine: String,
    /// The command that made the report.
    pub command_line: String,
    /// Wall time of the run [s] (none for a merged report).
    pub wall_s: Option<f64>,
}

impl Header {
    /// The command that reruns variant `index` alone and records it.
    pub fn reproduce(&self, index: usize) -> String {
        format!(
            "dexplan campaign {} --variant {index}{} --record worst-{index}.rrd",
            self.file.display(),
            self.args
        )
    }
}

/// Counts of one group of variants.
#[derive(Debug, Default, Clone, Copy)]
struct Rates {
    all: usize,
    planned: usize,
    loose: usize,
    tight: usize,
    first: usize,
}

impl Rates {
    fn add(&mut self, l: &VariantLine) {
        self.all += 1;
        if l.outcome.planned() {
            self.planned += 1;
            self.loose += within(l.sim_error(), 2.0, 10.0) as usize;
            self.tight += within(l.sim_error(), 1.0, 5.0) as usize;
            self.first += within(l.first_sim_error, 2.0, 10.0) as usize;
        }
    }
}

/// `k/n (p %, [lo, hi] %)`.
fn rate(k: usize, n: usize) -> String {
    if n == 0 {
        return "–".into();
    }
    let [lo, hi] = wilson(k, n);
    format!(
        "{k}/{n} ({:.1} %, [{:.1}, {:.1}])",
        100.0 * k as f64 / n as f64,
        100.0 * lo,
        100.0 * hi
    )
}

/// How bad a planned variant's ending is: its error relative to 2 cm and 10°.
fn badness(l: &VariantLine) -> f64 {
    l.sim_error()
        .map_or(f64::INFINITY, |[cm, deg]| (cm / 2.0).max(deg / 10.0))
}

/// The `n` planned variants that ended farthest from their goals, worst first.
pub fn worst(lines: &[VariantLine], n: usize) -> Vec<&VariantLine> {
    let mut failed: Vec<&VariantLine> = lines
        .iter()
        .filter(|l| l.outcome.planned() && l.outcome != Outcome::Ok)
        .collect();
    failed.sort_by(|a, b| {
        badness(b)
            .total_cmp(&badness(a))
            .then(a.index.cmp(&b.index))
    });
    failed.truncate(n);
    failed
}

fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Ok => "within the acceptance",
        Outcome::OffTarget => "moved, ended off target",
        Outcome::NotMoved => "not moved or turned (under half the way)",
        Outcome::Tipped => "tipped (up axis tilted)",
        Outcome::Dropped => "dropped",
        Outcome::Saturated => "tracking saturated (torque limits)",
        Outcome::LostContact => "lost contact",
        Outcome::Slid => "slid over or out of the grasp",
        Outcome::NoFeasiblePlan => "no feasible plan",
        Outcome::NoLegalSequence => "no legal sequence",
        Outcome::Invalid => "could not be built or run",
    }
}

/// The report of a campaign's lines (every line of the campaign, or those run so far).
pub fn markdown(h: &Header, lines: &[VariantLine], plots: &[PathBuf]) -> String {
    let mut md = String::new();
    let mut by_task: BTreeMap<String, Rates> = BTreeMap::new();
    let mut all = Rates::default();
    for l in lines {
        by_task.entry(task_of(l)).or_default().add(l);
        all.add(l);
    }
    let _ = writeln!(md, "# Campaign `{}`\n", h.name);
    let _ = writeln!(
        md,
        "{} of {} variants of `{}`. {}.{}\n",
        lines.len(),
        h.variants,
        h.file.display(),
        h.machine,
        h.wall_s.map_or(String::new(), |s| format!(
            " This run took {s:.0} s (variants resumed from an earlier run not counted)."
        ))
    );
    let _ = writeln!(md, "Regenerate: `{}`\n", h.command_line);
    md.push_str(
        "Rates are of the variants with a feasible plan, with their 95 % Wilson interval; \
         \"of all\" counts every variant. \"First plan\" is the first plan the search \
         executed (before any other was tried).\n\n",
    );
    md.push_str("## Success\n\n");
    md.push_str(
        "| task | variants | feasible plan | ≤ 2 cm, 10° | ≤ 1 cm, 5° | first plan ≤ 2 cm, 10° \
         | ≤ 2 cm, 10° of all |\n|---|---|---|---|---|---|---|\n",
    );
    let rows = by_task.iter().map(|(t, r)| (t.as_str(), r));
    for (task, r) in rows.chain([("all", &all)]) {
        let _ = writeln!(
            md,
            "| {task} | {} | {} | {} | {} | {} | {} |",
            r.all,
            rate(r.planned, r.all),
            rate(r.loose, r.planned),
            rate(r.tight, r.planned),
            rate(r.first, r.planned),
            rate(r.loose, r.all),
        );
    }
    md.push_str("\n## How the variants ended\n\n| outcome |");
    for task in by_task.keys() {
        let _ = write!(md, " {task} |");
    }
    md.push_str(" all |\n|---|");
    md.push_str(&"---|".repeat(by_task.len() + 1));
    md.push('\n');
    for o in Outcome::ALL {
        let count = |task: Option<&str>| {
            lines
                .iter()
                .filter(|l| l.outcome == o && task.is_none_or(|t| task_of(l) == t))
                .count()
        };
        let _ = write!(md, "| {} |", outcome_name(o));
        for task in by_task.keys() {
            let _ = write!(md, " {} |", count(Some(task)));
        }
        let _ = writeln!(md, " {} |", count(None));
    }
    // A variant's own reason (invalid, a dead end of the rules), else its search's.
    let reasons = lines.iter().filter_map(|l| {
        let search = l.result.as_ref().and_then(|r| r.why.as_ref());
        Some((l.index, l.why.as_ref().or(search)?))
    });
    let reasons: Vec<String> = reasons
        .take(10)
        .map(|(i, why)| format!("- variant {i}: {why}"))
        .collect();
    if !reasons.is_empty() {
        let _ = writeln!(
            md,
            "\nWhy, for the first ten without a plan or that could not be run:\n\n{}",
            reasons.join("\n")
        );
    }
    md.push_str("\n## Worst variants\n\n");
    let worst = worst(lines, 10);
    if worst.is_empty() {
        md.push_str("Every variant with a feasible plan ended within the acceptance.\n");
    } else {
        md.push_str(
            "| variant | task | outcome | sim error [cm, °] | tilt [°] | progress | contact \
             lost, saturated, drift [cm] | drawn | reproduce |\n|---|---|---|---|---|---|---|---|---|\n",
        );
    }
    for l in worst {
        let [cm, deg] = l.sim_error().unwrap_or([f64::NAN; 2]);
        let params: Vec<String> = l
            .params
            .iter()
            .map(|(k, v)| format!("{k} = {v:.3}"))
            .collect();
        let [lost, saturated, drift] = l.contact.unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {cm:.2}, {deg:.1} | {:.1} | {:.2} | {:.0} %, {:.0} %, {:.1} | {} | `{}` |",
            l.index,
            task_of(l),
            outcome_name(l.outcome),
            l.tilt_deg.unwrap_or(f64::NAN),
            l.progress.unwrap_or(f64::NAN),
            100.0 * lost,
            100.0 * saturated,
            100.0 * drift,
            params.join(", "),
            h.reproduce(l.index),
        );
    }
    if !plots.is_empty() {
        md.push_str("\n## Against each varied parameter\n\n");
        for p in plots {
            let name = p.file_name().map_or("?".into(), |n| n.to_string_lossy());
            let _ = writeln!(md, "![{name}]({name})");
        }
    }
    md
}

/// Bins of a parameter: up to 5 of equal width over the values drawn, or one per value where
/// there are at most 8 distinct values. Each bin is its label and its `[lo, hi)` (the last one
/// and single values closed: `[lo, hi]`).
fn bins(values: &[f64]) -> Vec<(String, [f64; 2])> {
    let mut distinct: Vec<f64> = values.to_vec();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if distinct.len() <= 8 {
        return distinct
            .iter()
            .map(|v| (format!("{v:.3}"), [*v, *v]))
            .collect();
    }
    let (lo, hi) = (distinct[0], distinct[distinct.len() - 1]);
    let width = (hi - lo) / 5.0;
    (0..5)
        .map(|b| {
            let (a, z) = (lo + width * b as f64, lo + width * (b + 1) as f64);
            (format!("{a:.3}–{z:.3}"), [a, if b == 4 { hi } else { z }])
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Writes `by_<parameter>.png` into `dir` for each varied parameter: of the variants with a
/// feasible plan in each bin of the parameter, the share within 2 cm and 10° and the median
/// simulated position and angle errors. Returns the files written.
pub fn plots(lines: &[VariantLine], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let planned: Vec<&VariantLine> = lines.iter().filter(|l| l.outcome.planned()).collect();
    let mut names: Vec<&String> = planned.iter().flat_map(|l| l.params.keys()).collect();
    names.sort();
    names.dedup();
    let mut files = Vec::new();
    for name in names {
        let values: Vec<f64> = planned
            .iter()
            .filter_map(|l| l.params.get(name).copied())
            .collect();
        let bins = bins(&values);
        let last = bins.last().map_or(f64::NAN, |b| b.1[1]);
        let members = |[lo, hi]: [f64; 2]| -> Vec<&VariantLine> {
            let inside = |v: f64| v >= lo && (v < hi || v == last || lo == hi);
            planned
                .iter()
                .copied()
                .filter(|l| l.params.get(name).is_some_and(|v| inside(*v)))
                .collect()
        };
        let mut success = Vec::new();
        let mut cm = Vec::new();
        let mut deg = Vec::new();
        for (_, range) in &bins {
            let m = members(*range);
            let ok = m
                .iter()
                .filter(|l| within(l.sim_error(), 2.0, 10.0))
                .count();
            success.push(100.0 * ok as f64 / m.len().max(1) as f64);
            let errors: Vec<[f64; 2]> = m.iter().filter_map(|l| l.sim_error()).collect();
            cm.push(median(errors.iter().map(|e| e[0]).collect()));
            deg.push(median(errors.iter().map(|e| e[1]).collect()));
        }
        let panel = |title: String, values, color| Panel {
            title,
            values,
            color,
        };
        let file_name: String = name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let labels: Vec<String> = bins.into_iter().map(|(label, _)| label).collect();
        files.push(draw(
            &dir.join(format!("by_{}.png", file_name.trim_end_matches('_'))),
            (900, 900),
            &[
                panel(
                    format!("{name}: % within 2 cm, 10°"),
                    success,
                    RGBColor(60, 170, 90),
                ),
                panel(
                    format!("{name}: median position error [cm]"),
                    cm,
                    RGBColor(230, 130, 40),
                ),
                panel(
                    format!("{name}: median angle error [deg]"),
                    deg,
                    RGBColor(60, 120, 220),
                ),
            ],
            &labels,
            1,
        )?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wilson intervals against values computed by hand from the closed form
    /// (p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n), z = 1.96.
    #[test]
    fn wilson_matches_the_closed_form() {
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 5e-4 && (a[1] - b[1]).abs() < 5e-4;
        assert!(close(wilson(0, 10), [0.0, 0.2775]), "{:?}", wilson(0, 10));
        assert!(
            close(wilson(5, 10), [0.2366, 0.7634]),
            "{:?}",
            wilson(5, 10)
        );
        assert!(close(wilson(10, 10), [0.7225, 1.0]), "{:?}", wilson(10, 10));
        assert!(
            close(wilson(95, 100), [0.8882, 0.9785]),
            "{:?}",
            wilson(95, 100)
        );
        assert_eq!(wilson(0, 0), [0.0, 1.0]);
    }

    #[test]
    fn few_distinct_values_get_a_bin_each() {
        let b = bins(&[0.5, 1.0, 0.5, 1.0]);
        assert_eq!(b.len(), 2);
        let many: Vec<f64> = (0..20).map(|i| i as f64).collect();
        let b = bins(&many);
        assert_eq!(b.len(), 5);
        assert_eq!(b[0].1[0], 0.0);
        assert_eq!(b[4].1[1], 19.0);
    }
}
