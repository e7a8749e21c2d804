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
    motions(&mut s, results);
    let whys: Vec<String> = (results.iter())
        .filter_map(|r| Some(format!("- {}: {}", r.task, r.why.as_ref()?)))
        .collect();
    if !whys.is_empty() {
        let _ = writeln!(s, "\nWhy no plan was found:\n\n{}", whys.join("\n"));
    }
    let _ = writeln!(
        s,
        "\nPlots: `pose_error.png`, `evaluations.png`, `time.png`. Raw results: `results.jsonl`."
    );
    s
}

/// The motion searches of the goal-only tasks, if there are any: the motion each found (or
/// why none), how many motions were tried, and the whole search's evaluations and wall time
/// (every tried motion planned and its plans simulated).
fn motions(s: &mut String, results: &[TaskResult]) {
    let goals: Vec<&TaskResult> = results.iter().filter(|r| r.motion.is_some()).collect();
    if goals.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nGoal-only tasks: the motion search (evaluations and time of every motion tried, simulation included).\n"
    );
    let _ = writeln!(
        s,
        "| task | motion found | motions tried | evals | search time [s] | motion file |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for r in goals {
        let m = r.motion.as_ref().expect("filtered");
        let found = match (m.chosen_motion(), &m.unreachable) {
            (_, Some(why)) => format!("unreachable: {why}"),
            (Some(t), None) => t.motion.clone(),
            (None, None) => "none".into(),
        };
        let file = r
            .motion_file
            .as_ref()
            .and_then(|p| p.file_name())
            .map_or("–".into(), |n| format!("`{}`", n.to_string_lossy()));
        let _ = writeln!(
            s,
            "| {} | {found} | {} of {} | {} | {:.1} | {file} |",
            r.task,
            m.tried.len(),
            m.candidates,
            m.evaluations,
            m.time_s
        );
    }
}
