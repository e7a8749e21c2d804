//! The calibration report of a model's value classifier: [`crate::learn::calibration`] as
//! Markdown, one row per data file and task length, then the reliability table.

use crate::learn::calibration::{Calibrated, Calibration, CompletionCalibration, Scores};
use std::fmt::Write;

/// The Markdown report; `model` and `command` name what was measured and how.
pub fn markdown(measured: &Calibrated, model: &str, command: &str) -> String {
    let c = &measured.tree;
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
    if let Some(completion) = &measured.completion {
        s += &completion_section(completion);
    }
    s
}

/// The section on completion labels: how they were made, the table, the fitted map.
fn completion_section(c: &CompletionCalibration) -> String {
    let mut s = String::new();
    let k = &c.settings;
    let _ = writeln!(s, "\n## Against completion labels\n");
    let _ = writeln!(
        s,
        "{} states drawn at random from each task's samples (seed {}); each one the data do not \
         already call positive is searched to its completions by the untrained search (the \
         task's settings, budget {}): feasible when it finds one, infeasible when every \
         completion was evaluated or goes through a mode that failed a per-mode test, unknown \
         when the budget ran out (left out of the scores). *tree positive*: the data's own \
         label's positive share on the same states. Unprimed: the classifier; primed: \
         recalibrated, p′ = σ(w · [1, z, progress, T / 96]) with z its logit and progress the \
         modes chosen over the task's planning steps, fitted (ridge {}) on the other fold's \
         tasks (two folds, alternate tasks in data and motion order).\n",
        k.states_per_task, k.seed, k.budget, c.ridge
    );
    s += &completion_table(c);
    if let Some(map) = &c.map {
        let [a, b, p, t] = map.weights;
        let _ = writeln!(
            s,
            "\nFitted on every state with a known label: w = [{a:.3}, {b:.3}, {p:.3}, {t:.3}] \
             (intercept, logit, progress, T / 96)."
        );
    }
    s
}

/// The table of scores against completion labels, one row per data file and length.
pub fn completion_table(c: &CompletionCalibration) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| data | T | tasks | feasible | infeasible | unknown | evaluations | tree positive | \
         positive | mean p | Brier | ECE | gate acc. | mean p′ | Brier′ | ECE′ | gate acc.′ |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for g in &c.groups {
        let steps = match g.steps {
            0 => "–".to_string(),
            t => t.to_string(),
        };
        let [yes, no, unknown] = g.labels;
        let after = match &g.recalibrated {
            Some(r) => format!(
                "{:.3} | {:.3} | {:.3} | {:.3}",
                r.mean_probability, r.brier, r.ece, r.gate_balanced_accuracy
            ),
            None => "– | – | – | –".into(),
        };
        let r = &g.raw;
        let _ = writeln!(
            s,
            "| {} | {steps} | {} | {yes} | {no} | {unknown} | {} | {:.3} | {:.3} | {:.3} | {:.3} | \
             {:.3} | {:.3} | {after} |",
            g.data,
            g.tasks,
            g.evaluations,
            g.tree_positive_share,
            r.positive_share,
            r.mean_probability,
            r.brier,
            r.ece,
            r.gate_balanced_accuracy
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
