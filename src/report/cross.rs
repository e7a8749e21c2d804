//! The cross-backend report: the runs of [`crate::experiment::cross`] side by side.

use crate::experiment::ErrorPair;
use crate::experiment::cross::CrossRow;
use std::fmt::Write;

/// The Markdown table; rows whose backends differ by more than 1 cm or 5° are marked.
pub fn markdown(rows: &[CrossRow], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# The same plans on every simulator backend\n");
    let _ = writeln!(
        s,
        "Each primitive's plan is the one the simulation-in-the-loop run on Rapier kept; the \
         same plan file is then executed open-loop on each backend. Errors are the final \
         object pose error [cm, °]; speed is simulation steps (1 ms) per wall-clock second, \
         same plan, same machine, one run. Rows marked in the last column are discussed in \
         the README (\"Simulating plans\"): on Rapier the fingertips slip on the faces while \
         turning the cube, on MuJoCo (elliptic cones, impratio 10) they stick.\n"
    );
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    let names: Vec<String> = rows
        .first()
        .map(|r| r.runs.iter().map(|b| format!("{:?}", b.backend)).collect())
        .unwrap_or_default();
    let _ = write!(s, "| task | plan |");
    for n in &names {
        let _ = write!(s, " {n} error | {n} steps/s |");
    }
    let _ = writeln!(s, " differ > 1 cm or 5° |");
    let _ = writeln!(s, "|---|---|{}---|", "---|---|".repeat(names.len()));
    for r in rows {
        let _ = write!(s, "| {} | {} |", r.task, r.sequence);
        for b in &r.runs {
            let _ = write!(
                s,
                " {:.2}, {:.2} | {:.0} |",
                b.error.cm, b.error.deg, b.steps_per_s
            );
        }
        let spread = |of: fn(&ErrorPair) -> f64| {
            let v: Vec<f64> = r.runs.iter().map(|b| of(&b.error)).collect();
            v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
        };
        let differ = spread(|e| e.cm) > 1.0 || spread(|e| e.deg) > 5.0;
        let _ = writeln!(s, " {} |", if differ { "yes" } else { "no" });
    }
    s
}
