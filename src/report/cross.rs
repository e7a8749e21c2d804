//! The cross-backend report: each task's plan (the one kept by the simulation-in-the-loop run
//! on Rapier) executed on every backend, pose errors and speeds side by side.

use crate::plan::policy::PolicyValue;
use crate::sim::Backend;
use crate::suite::{RunError, execute_plan, run_task};
use crate::task::Task;
use std::fmt::Write;
use std::path::Path;

/// One task on one backend.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossRow {
    /// Task name.
    pub task: String,
    /// The plan's contact sequence.
    pub sequence: String,
    /// Simulated final error [cm, deg] per backend, in `Backend::ALL` order.
    pub errors: Vec<(Backend, [f64; 2], f64)>,
}

/// Plans `task` (in the loop on Rapier) and executes the kept plan on each of `backends`;
/// returns the errors and simulation speed [steps/s] per backend.
pub fn compare_task(
    task: &Task,
    scenario: &Path,
    policy: &dyn PolicyValue,
    backends: &[Backend],
) -> Result<Option<CrossRow>, RunError> {
    let out = run_task(task, scenario, policy, Backend::Rapier, None)?;
    let Some(plan) = out.plan else {
        return Ok(None);
    };
    let mut errors = Vec::new();
    for &b in backends {
        let e = execute_plan(task, &plan, b, None)?;
        errors.push((
            b,
            [e.error_cm, e.error_deg],
            e.sim_steps as f64 / e.wall_time_s.max(1e-9),
        ));
    }
    Ok(Some(CrossRow {
        task: task.name.clone(),
        sequence: plan.contact_sequence().to_text(),
        errors,
    }))
}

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
        .map(|r| r.errors.iter().map(|(b, _, _)| format!("{b:?}")).collect())
        .unwrap_or_default();
    let _ = write!(s, "| task | plan |");
    for n in &names {
        let _ = write!(s, " {n} error | {n} steps/s |");
    }
    let _ = writeln!(s, " differ > 1 cm or 5° |");
    let _ = writeln!(s, "|---|---|{}---|", "---|---|".repeat(names.len()));
    for r in rows {
        let _ = write!(s, "| {} | {} |", r.task, r.sequence);
        for (_, e, speed) in &r.errors {
            let _ = write!(s, " {:.2}, {:.2} | {:.0} |", e[0], e[1], speed);
        }
        let spread = |i: usize| {
            let v: Vec<f64> = r.errors.iter().map(|(_, e, _)| e[i]).collect();
            v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
        };
        let differ = spread(0) > 1.0 || spread(1) > 5.0;
        let _ = writeln!(s, " {} |", if differ { "yes" } else { "no" });
    }
    s
}
