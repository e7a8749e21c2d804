//! Paper Table III rendered: the runs of [`crate::experiment::table3`] next to the paper's
//! numbers.

use super::paper::{PaperTables, Table3Row};
use crate::experiment::{Constraints, Run, Summary};
use std::fmt::Write;

/// The Markdown report: one table per constraint setting, rows by task in first-seen order.
pub fn markdown(runs: &[Run], seeds: u64, command: &str) -> String {
    let paper = PaperTables::load();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table III reproduced: untrained PVMCTS on the primitive motions\n"
    );
    let _ = writeln!(
        s,
        "Each Table II primitive (T = 48) planned with seeds 0..{} by the untrained search \
         (uniform prior, value 0, budget 50, c = 0.5), one evaluation thread. Errors are the \
         plan's integrated final pose error (SPEC §3), averaged over successful runs as in the \
         paper. Paper figures are from its Table III (Python, the authors' machine). Times \
         include the reachability IK.\n",
        seeds - 1
    );
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    for constraints in Constraints::ALL {
        let mine: Vec<&Run> = runs
            .iter()
            .filter(|r| r.constraints == constraints)
            .collect();
        if mine.is_empty() {
            continue;
        }
        let _ = writeln!(s, "## {}\n", constraints.label());
        let _ = writeln!(
            s,
            "| task | success | evals avg / worst | paper | time avg / worst [s] | paper [s] | speed-up (avg) | error avg [cm, °] | paper | error worst [cm, °] | paper |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for task in first_seen(mine.iter().map(|r| r.task.as_str())) {
            let these: Vec<Run> = mine
                .iter()
                .filter(|r| r.task == task)
                .map(|r| (*r).clone())
                .collect();
            let _ = writeln!(
                s,
                "{}",
                row(task, &Summary::of(&these), paper.table3.get(task))
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// The distinct names in the order they first appear.
fn first_seen<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

/// One task's row.
fn row(task: &str, m: &Summary, p: Option<&Table3Row>) -> String {
    let na = || "–".to_string();
    format!(
        "| {task} | {}/{} | {:.1} / {} | {} | {:.3} / {:.3} | {} | {} | {:.2}, {:.2} | {} | {:.2}, {:.2} | {} |",
        m.success,
        m.runs,
        m.evals_avg,
        m.evals_worst,
        p.map_or_else(na, |p| format!("{} / {}", p.evals_avg, p.evals_worst)),
        m.time_avg,
        m.time_worst,
        p.map_or_else(na, |p| format!("{:.2} / {:.2}", p.time_avg, p.time_worst)),
        p.map_or_else(na, |p| format!("{:.0}×", p.time_avg / m.time_avg.max(1e-9))),
        m.error_avg.cm,
        m.error_avg.deg,
        p.map_or_else(na, |p| pair(p.error_avg)),
        m.error_worst.cm,
        m.error_worst.deg,
        p.map_or_else(na, |p| pair(p.error_worst)),
    )
}

/// A paper error pair, as the report prints it.
pub(crate) fn pair(e: [f64; 2]) -> String {
    format!("{:.2}, {:.2}", e[0], e[1])
}
