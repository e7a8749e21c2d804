//! The Markdown summary of a suite run.

use crate::suite::TaskResult;
use std::fmt::Write;

/// An error pair as `cm, deg`, or a dash when there is none.
pub fn error_pair(e: Option<[f64; 2]>) -> String {
    e.map_or_else(|| "–".to_string(), |[cm, deg]| format!("{cm:.2}, {deg:.2}"))
}

/// The summary of `results` (one row per task) with the run's total wall time.
pub fn suite_markdown(name: &str, results: &[TaskResult], wall_s: f64, command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Suite `{name}`\n");
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Command: `{command}`  ");
    let _ = writeln!(s, "Wall time of this run: {wall_s:.1} s\n");
    let _ = writeln!(
        s,
        "| task | backend | search | evals | plan time [s] | plan error [cm, °] | sim error [cm, °] | dropped | tipped over | tracking RMS [mm] | × real time |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        let _ = writeln!(
            s,
            "| {} | {:?} | {:?} | {} | {:.3} | {} | {} | {} | {} | {} | {:.0} |",
            r.task,
            r.backend,
            r.status,
            r.evaluations,
            r.plan_time_s,
            error_pair(r.plan_error),
            error_pair(r.sim_error),
            if r.dropped { "yes" } else { "no" },
            if r.tipped { "yes" } else { "no" },
            r.tracking_rms_m
                .map_or_else(|| "–".to_string(), |m| format!("{:.1}", m * 1e3)),
            r.realtime_factor
        );
    }
    let _ = writeln!(
        s,
        "\nPlots: `pose_error.png`, `evaluations.png`, `time.png`. Raw results: `results.jsonl`."
    );
    s
}
