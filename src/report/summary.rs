//! The Markdown summary of a suite run.

use crate::suite::TaskResult;
use std::fmt::Write;

/// The summary of `results` (one row per task) with the run's total wall time.
pub fn suite_markdown(name: &str, results: &[TaskResult], wall_s: f64, command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Suite `{name}`\n");
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Command: `{command}`  ");
    let _ = writeln!(s, "Wall time of this run: {wall_s:.1} s\n");
    let _ = writeln!(
        s,
        "| task | backend | search | evals | plan time [s] | plan error [cm, °] | sim error [cm, °] | dropped | knocked over | tracking RMS [mm] | × real time |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        let _ = writeln!(
            s,
            "| {} | {:?} | {:?} | {} | {:.3} | {:.2}, {:.2} | {:.2}, {:.2} | {} | {} | {:.1} | {:.0} |",
            r.task,
            r.backend,
            r.status,
            r.evaluations,
            r.plan_time_s,
            r.plan_error[0],
            r.plan_error[1],
            r.sim_error[0],
            r.sim_error[1],
            if r.dropped { "yes" } else { "no" },
            if r.knocked_over { "yes" } else { "no" },
            r.tracking_rms_m * 1e3,
            r.realtime_factor
        );
    }
    let _ = writeln!(
        s,
        "\nPlots: `pose_error.png`, `evaluations.png`, `time.png`. Raw results: `results.jsonl`."
    );
    s
}
