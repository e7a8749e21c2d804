//! A planning problem: a task with the planner's settings, its reachability table and the
//! modes' force verdicts.

use super::PlannerSettings;
use super::admm::ModeForces;
use super::reach::Reachability;
use crate::task::Task;
use std::sync::OnceLock;

/// What the planner is given: the task, its settings, and the reachability table of the search
/// heuristics, solved once on first use (every IK query once), and the force verdicts of the
/// modes evaluated so far (see [`ModeForces`]).
#[derive(Debug, Clone)]
pub struct Problem {
    /// The task.
    pub task: Task,
    settings: PlannerSettings,
    reach: OnceLock<Reachability>,
    modes: ModeForces,
}

impl Problem {
    /// A problem of `task` planned with `settings`.
    pub fn new(task: Task, settings: PlannerSettings) -> Self {
        Self {
            task,
            settings,
            reach: OnceLock::new(),
            modes: ModeForces::default(),
        }
    }

    /// The planner settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The planner settings, to change; forgets the reachability table and the modes' force
    /// verdicts (they depend on the IK and ADMM settings).
    pub fn settings_mut(&mut self) -> &mut PlannerSettings {
        self.reach = OnceLock::new();
        self.modes = ModeForces::default();
        &mut self.settings
    }

    /// The reachability table, computed on first use and kept.
    pub fn reachability(&self) -> &Reachability {
        self.reach
            .get_or_init(|| Reachability::compute(&self.task, &self.settings.ik_settings()))
    }

    /// The force verdicts of the modes evaluated so far.
    pub fn mode_forces(&self) -> &ModeForces {
        &self.modes
    }
}
