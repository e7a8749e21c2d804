//! Paper Table I rendered: the runs of [`crate::experiment::table1`] next to the paper's
//! numbers.

use super::paper::{PaperTables, Table1Row};
use super::plots::{Panel, PlotError, draw};
use super::table3::pair;
use crate::experiment::table1::{Table1Run, Table1Settings, TestTasks};
use crate::experiment::{Run, Summary};
use crate::learn::tasks::{SC_ONLY, TEST_SEED_BASE};
use crate::motion::Primitive;
use crate::plan::mcts::SearchStatus;
use plotters::style::RGBColor;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The Markdown report: one row per length and guide, the paper's row beside it.
pub fn markdown(
    runs: &[Table1Run],
    sets: &[TestTasks],
    settings: &Table1Settings,
    notes: &str,
    command: &str,
) -> String {
    let paper = PaperTables::load();
    // The paper's Table I is of SC composites only; a mixed table has nothing beside it.
    let sc_only = settings.primitives == SC_ONLY;
    let mut s = String::new();
    let _ = if sc_only {
        writeln!(
            s,
            "# Table I reproduced: learned vs untrained search on random SC composites\n"
        )
    } else {
        writeln!(
            s,
            "# Table I's runs on mixed composites: learned vs untrained search, segments drawn from {}\n",
            mix_name(&settings.primitives)
        )
    };
    let _ = writeln!(s, "{}", method(settings));
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    if !notes.is_empty() {
        let _ = writeln!(s, "{notes}\n");
    }
    let _ = writeln!(
        s,
        "| T | guide | success | proved infeasible | paper | evals avg / worst | paper | evals avg of successes | time avg / worst [s] | paper [s] | error avg [cm, °] | paper | error worst [cm, °] | paper | IK [s] | seeds passed over |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut groups: Vec<(usize, String)> = Vec::new();
    for r in runs {
        let key = (r.steps, r.model.clone());
        if !groups.contains(&key) {
            groups.push(key);
        }
    }
    groups.sort_by_key(|(t, m)| (*t, m != "untrained"));
    for (t, model) in groups {
        let these: Vec<&Table1Run> = runs
            .iter()
            .filter(|r| r.steps == t && r.model == model)
            .collect();
        let plain: Vec<Run> = these.iter().map(|r| r.run.clone()).collect();
        let ik = these.iter().map(|r| r.ik_s).sum::<f64>() / these.len().max(1) as f64;
        let kind = if model == "untrained" {
            "untrained"
        } else {
            "trained"
        };
        let skipped = sets
            .iter()
            .find(|set| {
                set.tasks
                    .first()
                    .is_some_and(|x| x.problem.task.trajectory.len() == t)
            })
            .map_or(0, |set| set.skipped);
        let proved = these
            .iter()
            .filter(|r| r.run.status == SearchStatus::NoLegalSequence)
            .count();
        let found: Vec<usize> = (these.iter())
            .filter(|r| r.run.status == SearchStatus::Found)
            .map(|r| r.run.evaluations)
            .collect();
        let cells = RowCells {
            t,
            model: &model,
            ik,
            skipped,
            proved,
            found_evals: found.iter().sum::<usize>() as f64 / found.len().max(1) as f64,
        };
        let p = paper
            .table1
            .iter()
            .find(|p| sc_only && p.t == t && p.model == kind);
        let _ = writeln!(s, "{}", row(&cells, &Summary::of(&plain), p));
    }
    s.push_str(&paired(runs));
    s
}

/// Resamples of the paired bootstrap.
const RESAMPLES: usize = 10_000;

/// The learned search against the untrained one run by run: for each T, the runs of the same
/// task and search seed with both guides, how many the learned one needed fewer, as many and
/// more evaluations for (a run out of budget counts the budget, as in the evals column), and
/// the mean difference with a 95 % percentile-bootstrap interval over the tasks (fixed seed).
fn paired(runs: &[Table1Run]) -> String {
    let (base, new): (Vec<&Table1Run>, Vec<&Table1Run>) =
        runs.iter().partition(|r| r.model == "untrained");
    let rows = paired_rows(&base, &new);
    if rows.is_empty() {
        return rows;
    }
    format!(
        "\nThe learned search against the untrained one, run by run (the same task and search \
         seed with both guides; a run out of budget counts the budget): the runs where it needed \
         fewer, as many and more evaluations, and the mean difference in evaluations (learned − \
         untrained) with its 95 % percentile-bootstrap interval over the tasks ({RESAMPLES} \
         resamples, seed 0, each drawing tasks with replacement with all their search seeds: \
         the runs of one task are not independent). An interval that holds 0 does not tell the \
         guides apart.\n\n\
         {PAIRED_HEADER}{rows}"
    )
}

/// The head of a table of [`paired_rows`].
const PAIRED_HEADER: &str = "| T | pairs | fewer / as many / more | mean difference | 95 % interval |\n\
                             |---|---|---|---|---|\n";

/// One row per T of the runs `new` against the runs `base` of the same T, motion seed, search
/// seed and task name (an SC and a mixed composite of one seed are not the same task): the pairs, how many `new` needed fewer, as many and more evaluations for, the
/// mean difference (new − base) and its 95 % percentile-bootstrap interval over the tasks;
/// none without pairs.
fn paired_rows(base: &[&Table1Run], new: &[&Table1Run]) -> String {
    let key = |r: &Table1Run| (r.steps, r.motion_seed, r.run.seed, r.run.task.clone());
    let mut lengths: Vec<usize> = new.iter().map(|r| r.steps).collect();
    lengths.sort_unstable();
    lengths.dedup();
    let mut out = String::new();
    for t in lengths {
        // The differences grouped by task, in the order the tasks first appear.
        let mut tasks: Vec<((u64, &str), Vec<f64>)> = Vec::new();
        for n in new.iter().filter(|r| r.steps == t) {
            let Some(b) = base.iter().find(|b| key(b) == key(n)) else {
                continue;
            };
            let d = n.run.evaluations as f64 - b.run.evaluations as f64;
            let task = (n.motion_seed, n.run.task.as_str());
            match tasks.iter_mut().find(|(k, _)| *k == task) {
                Some((_, ds)) => ds.push(d),
                None => tasks.push((task, vec![d])),
            }
        }
        let groups: Vec<Vec<f64>> = tasks.into_iter().map(|(_, ds)| ds).collect();
        let diffs: Vec<f64> = groups.concat();
        if diffs.is_empty() {
            continue;
        }
        let count = |f: fn(f64) -> bool| diffs.iter().filter(|&&d| f(d)).count();
        let [lo, hi] = bootstrap_mean_interval(&groups, RESAMPLES, 0);
        let _ = writeln!(
            out,
            "| {t} | {} | {} / {} / {} | {:+.2} | [{lo:+.2}, {hi:+.2}] |",
            diffs.len(),
            count(|d| d < 0.0),
            count(|d| d == 0.0),
            count(|d| d > 0.0),
            mean(&diffs),
        );
    }
    out
}

/// The learned runs of one runs file (`new`, read from `new_file`) against each guide's runs of
/// another (`base`) on the same tasks and search seeds: per guide of `base`, the table of
/// [`paired_rows`]; none when no run pairs. Made for judging a model with `table1 --learned-only` against an earlier report, whose untrained runs do not
/// depend on the model.
pub fn runs_compared(
    base_file: &Path,
    base: &[Table1Run],
    new_file: &Path,
    new: &[Table1Run],
) -> Option<String> {
    let learned: Vec<&Table1Run> = new.iter().filter(|r| r.model != "untrained").collect();
    let mut guides: Vec<&str> = base.iter().map(|r| r.model.as_str()).collect();
    guides.sort_unstable();
    guides.dedup();
    let mut s = format!(
        "# The learned runs of `{}` against the runs of `{}`\n\nRun by run, the same T, motion \
         seed and search seed (a run out of budget counts the budget; both files must come from \
         the same table settings): the runs where the learned search of the first file needed \
         fewer, as many and more evaluations than the guide of the second, and the mean \
         difference (first − second) with its 95 % percentile-bootstrap interval over the tasks \
         ({RESAMPLES} resamples, seed 0, each drawing tasks with replacement with all their \
         search seeds).\n",
        new_file.display(),
        base_file.display()
    );
    let mut paired = false;
    for guide in guides {
        let theirs: Vec<&Table1Run> = base.iter().filter(|r| r.model == guide).collect();
        let rows = paired_rows(&theirs, &learned);
        if !rows.is_empty() {
            paired = true;
            let _ = write!(s, "\nAgainst its `{guide}` runs:\n\n{PAIRED_HEADER}{rows}");
        }
    }
    paired.then_some(s)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// The 2.5 % and 97.5 % quantiles of the mean over `resamples` resamples drawn from `seed`,
/// each drawing as many groups as there are with replacement and taking every value of each
/// (a cluster bootstrap: a task's runs with several search seeds are not independent draws of
/// the tasks, so resampling the runs alone makes the interval too narrow). With one value per
/// group it is the bootstrap of the values.
fn bootstrap_mean_interval(groups: &[Vec<f64>], resamples: usize, seed: u64) -> [f64; 2] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| {
            let (mut sum, mut n) = (0.0, 0);
            for _ in 0..groups.len() {
                let g = &groups[rng.gen_range(0..groups.len())];
                sum += g.iter().sum::<f64>();
                n += g.len();
            }
            sum / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * resamples as f64) as usize).min(resamples - 1)];
    [at(0.025), at(0.975)]
}

/// The paragraph that says how the table was made.
fn method(settings: &Table1Settings) -> String {
    let what = if settings.primitives == SC_ONLY {
        "SC composite".to_string()
    } else {
        format!(
            "mixed composite (each segment's primitive drawn uniformly from {}, drawn again where \
             it would put the object through the ground)",
            mix_name(&settings.primitives)
        )
    };
    format!(
        "{} random {what} tasks per length (motion seeds {} + 1000·segments + i from i = {}, never a \
         training seed; a seed whose task has no complete legal sequence, because the \
         composite wanders where the fingers reach no region for some mode, is passed over and \
         counted in the last column), each planned by the untrained search (uniform prior, value 0) and \
         by the learned one, budget {}, {}, one evaluation at a time, {} tasks \
         in parallel, {}, the other search settings the base scenario's (by default the \
         first rollout of a search takes the likeliest mode at every step, later ones draw \
         from the prior). Success: a feasible sequence (D ≤ 0.03) within the budget. Proved infeasible: the search \
         ended with no legal sequence left, every one evaluated or through a mode that failed \
         one of the ADMM's per-mode tests (no sequence through it can be feasible). Errors are the \
         plan's integrated final pose error (SPEC §3), averaged over successful runs as in the \
         paper. Times exclude the reachability IK, solved once per task before both searches \
         (its mean is given per length). Paper figures: its Table I (Python, the authors' \
         machine); it has no T = 288 or 384.\n",
        settings.tasks,
        TEST_SEED_BASE,
        settings.first_task,
        settings.budget,
        match settings.search_seeds {
            0 | 1 => "search seed 0 (one run per task and guide)".to_string(),
            n => format!(
                "search seeds 0–{} (`--search-seeds {n}`: {n} runs per task and guide, each \
                 counted in the success, infeasible and average columns)",
                n - 1
            ),
        },
        settings.workers,
        match settings.stage_segments {
            Some(0) => "the whole motion searched at once".to_string(),
            Some(k) => format!("searched in stages of {k} segments (`--stage-segments {k}`)"),
            None => "staged as the base scenario says".to_string(),
        }
    ) + &match settings.admm_restarts {
        Some(k) => format!(
            " ADMM restarts: up to {k} runs from other contact locations after a run the score \
             finds infeasible (`--admm-restarts {k}`).\n"
        ),
        None => String::new(),
    }
}

/// Draws the table's evaluations and successes against T, the untrained search beside the
/// learned one (average evaluations per task, budget-exhausted runs counted at the budget;
/// successes in % of the tasks), into `file` (PNG).
pub fn plot(runs: &[Table1Run], file: &Path) -> Result<PathBuf, PlotError> {
    let mut lengths: Vec<usize> = runs.iter().map(|r| r.steps).collect();
    lengths.sort_unstable();
    lengths.dedup();
    let of = |t: usize, learned: bool| {
        let these: Vec<Run> = runs
            .iter()
            .filter(|r| r.steps == t && (r.model != "untrained") == learned)
            .map(|r| r.run.clone())
            .collect();
        Summary::of(&these)
    };
    let panel = |title: &str, learned: bool, value: &dyn Fn(&Summary) -> f64, color| Panel {
        title: title.to_string(),
        values: lengths.iter().map(|&t| value(&of(t, learned))).collect(),
        color,
    };
    let evals = |m: &Summary| m.evals_avg;
    let success = |m: &Summary| 100.0 * m.success as f64 / m.runs.max(1) as f64;
    let (grey, blue) = (RGBColor(140, 140, 140), RGBColor(50, 110, 200));
    let names: Vec<String> = lengths.iter().map(|t| format!("T={t}")).collect();
    draw(
        file,
        (1000, 700),
        &[
            panel("untrained: evaluations (average)", false, &evals, grey),
            panel("learned: evaluations (average)", true, &evals, blue),
            panel("untrained: success [%]", false, &success, grey),
            panel("learned: success [%]", true, &success, blue),
        ],
        &names,
        2,
    )
}

/// "S, SC, R" of a list of primitives.
fn mix_name(mix: &[Primitive]) -> String {
    mix.iter()
        .map(|p| format!("{p:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The cells of a row that are not aggregates of the runs.
struct RowCells<'a> {
    t: usize,
    model: &'a str,
    ik: f64,
    skipped: usize,
    /// Runs that ended with no sequence left that could be feasible.
    proved: usize,
    /// Average evaluations of the successful runs (0 without one).
    found_evals: f64,
}

/// One length and guide's row.
fn row(c: &RowCells, m: &Summary, p: Option<&Table1Row>) -> String {
    let na = || "–".to_string();
    format!(
        "| {} | {} | {}/{} | {} | {} | {:.2} / {} | {} | {:.2} | {:.2} / {:.2} | {} | {:.2}, {:.2} | {} | {:.2}, {:.2} | {} | {:.2} | {} |",
        c.t,
        c.model,
        m.success,
        m.runs,
        c.proved,
        p.map_or_else(na, |p| format!("{}/20", p.success)),
        m.evals_avg,
        m.evals_worst,
        p.map_or_else(na, |p| format!(
            "{} / {}",
            p.metrics.evals_avg, p.metrics.evals_worst
        )),
        c.found_evals,
        m.time_avg,
        m.time_worst,
        p.map_or_else(na, |p| format!(
            "{:.2} / {:.2}",
            p.metrics.time_avg, p.metrics.time_worst
        )),
        m.error_avg.cm,
        m.error_avg.deg,
        p.map_or_else(na, |p| pair(p.metrics.error_avg)),
        m.error_worst.cm,
        m.error_worst.deg,
        p.map_or_else(na, |p| pair(p.metrics.error_worst)),
        c.ik,
        c.skipped,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::Constraints;

    fn run(status: SearchStatus, evaluations: usize) -> Table1Run {
        Table1Run {
            segments: 2,
            steps: 96,
            model: "untrained".into(),
            motion_seed: 0,
            ik_s: 0.0,
            run: Run {
                constraints: Constraints::Scenario,
                task: "t".into(),
                seed: 0,
                status,
                evaluations,
                time_s: 0.1,
                error_cm: 0.1,
                error_deg: 0.1,
            },
        }
    }

    #[test]
    fn the_paired_comparison_counts_each_pair_and_its_interval_holds_the_mean() {
        // Four tasks: the learned search needs 1 fewer, as many, 2 more and 1 more.
        let mut runs = Vec::new();
        for (seed, (u, l)) in [(3, 2), (1, 1), (1, 3), (2, 3)].into_iter().enumerate() {
            let mut a = run(SearchStatus::Found, u);
            a.motion_seed = seed as u64;
            let mut b = run(SearchStatus::Found, l);
            b.motion_seed = seed as u64;
            b.model = "sc96".into();
            runs.extend([a, b]);
        }
        let text = paired(&runs);
        let row = text.lines().find(|l| l.starts_with("| 96 |")).unwrap();
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert_eq!(cells[2], "4");
        assert_eq!(cells[3], "1 / 1 / 2");
        // The mean difference is the difference of the two guides' averages, 9/4 − 7/4.
        assert_eq!(cells[4], "+0.50");
        let one_each: Vec<Vec<f64>> = [-1.0, 0.0, 2.0, 1.0].iter().map(|&d| vec![d]).collect();
        let [lo, hi] = bootstrap_mean_interval(&one_each, RESAMPLES, 0);
        assert!(lo < 0.5 && 0.5 < hi && lo >= -1.0 && hi <= 2.0, "{lo} {hi}");
        // Every pair alike: the interval is that one value.
        assert_eq!(
            bootstrap_mean_interval(&vec![vec![2.0]; 5], 100, 1),
            [2.0, 2.0]
        );
        // Two tasks of ten runs each, +5 and −5 at every run: a resample draws both, one
        // twice or the other twice (means 0, +5, −5 with probabilities 1/2, 1/4, 1/4), so the
        // interval is [−5, +5], where resampling the twenty runs alone would give about ±2.2.
        let two = [vec![5.0; 10], vec![-5.0; 10]];
        assert_eq!(bootstrap_mean_interval(&two, RESAMPLES, 0), [-5.0, 5.0]);
    }

    #[test]
    fn the_successes_column_averages_found_runs_only() {
        // Found in 1 and 3, proved infeasible in 0, out of budget at 50: all four average 13.50,
        // the two found 2.00.
        let runs = [
            run(SearchStatus::Found, 1),
            run(SearchStatus::Found, 3),
            run(SearchStatus::NoLegalSequence, 0),
            run(SearchStatus::BudgetExhausted, 50),
        ];
        let text = markdown(&runs, &[], &Table1Settings::default(), "", "test");
        let row = text.lines().find(|l| l.starts_with("| 96 |")).unwrap();
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert_eq!(cells[3], "2/4");
        assert_eq!(cells[4], "1", "proved infeasible");
        assert_eq!(cells[6], "13.50 / 50");
        assert_eq!(cells[8], "2.00", "{row}");
    }
}
