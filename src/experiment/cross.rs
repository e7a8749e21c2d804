//! The cross-backend runs: each task's plan (the one the simulation-in-the-loop run on Rapier
//! kept) executed on every backend.

use super::ErrorPair;
use crate::plan::policy::PolicyValue;
use crate::scenario::Scenario;
use crate::sim::Backend;
use crate::suite::{RunError, execute_plan, run_scenario};
use std::path::Path;

/// One task's plan on every backend.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossRow {
    /// Task name.
    pub task: String,
    /// The plan's contact sequence.
    pub sequence: String,
    /// One execution per backend, in the order asked for.
    pub runs: Vec<BackendRun>,
}

/// The kept plan executed on one backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackendRun {
    /// The backend.
    pub backend: Backend,
    /// Simulated final error.
    pub error: ErrorPair,
    /// Simulation steps per wall-clock second.
    pub steps_per_s: f64,
}

/// Plans a scenario (in the loop on Rapier) and executes the kept plan on each of `backends`;
/// `None` when no plan was found.
pub fn compare_scenario(
    scenario: &Scenario,
    path: &Path,
    policy: &dyn PolicyValue,
    backends: &[Backend],
) -> Result<Option<CrossRow>, RunError> {
    let out = run_scenario(scenario, path, policy, Backend::Rapier, None)?;
    let Some(plan) = out.plan else {
        return Ok(None);
    };
    let mut runs = Vec::new();
    for &backend in backends {
        let e = execute_plan(scenario, &plan, backend, None)?;
        runs.push(BackendRun {
            backend,
            error: ErrorPair {
                cm: e.error_cm,
                deg: e.error_deg,
            },
            steps_per_s: e.sim_steps as f64 / e.wall_time_s.max(1e-9),
        });
    }
    Ok(Some(CrossRow {
        task: scenario.task().name.clone(),
        sequence: plan.contact_sequence().to_text(),
        runs,
    }))
}
