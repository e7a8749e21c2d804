//! The calibration report of a model's value classifier: [`crate::learn::calibration`] as
//! Markdown, one row per data file and task length, then the reliability table.

use crate::learn::calibration::{Calibration, Scores};
use std::fmt::Write;

/// The Markdown report; `model` and `command` name what was measured and how.
pub fn markdown(c: &Calibration, model: &str, command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Calibration of the value classifier of `{model}`\n");
    let _ = writeln!(
        s,
        "Every sample is a state a training-mode search expanded, labelled positive when an \
         evaluated sequence through it was feasible (the classifier's training label). Brier: mean \
         (p − y)²; ECE: expected calibration error over 10 equal-width bins of p; gate accuracy: \
         balanced accuracy of calling a state feasible when p > gate = {:.3} (the guide trusts \
         the network there, else it gives the uniform prior and value 0).\n",
        c.gate
    );
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    s += &table(c);
    let _ = writeln!(s, "\n| p | samples | mean p | positive share |");
    let _ = writeln!(s, "|---|---|---|---|");
    for b in &c.bins {
        let _ = writeln!(
            s,
            "| {:.1}–{:.1} | {} | {:.3} | {:.3} |",
            b.lower, b.upper, b.samples, b.mean_probability, b.positive_share
        );
    }
    s
}

/// The table of scores: one row per data file and task length, then all samples.
pub fn table(c: &Calibration) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| data | T | tasks | samples | positive share | mean p | Brier | ECE | log loss | gate accuracy |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for g in &c.groups {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            g.data,
            g.steps,
            g.tasks,
            cells(&g.scores)
        );
    }
    let tasks: usize = c.groups.iter().map(|g| g.tasks).sum();
    let _ = writeln!(s, "| all | – | {tasks} | {} |", cells(&c.all));
    s
}

/// The score cells of a row, from the samples on.
fn cells(x: &Scores) -> String {
    format!(
        "{} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3}",
        x.samples,
        x.positive_share,
        x.mean_probability,
        x.brier,
        x.ece,
        x.log_loss,
        x.gate_balanced_accuracy
    )
}
