//! A planning problem: a task with the planner's settings and its reachability table.

use super::PlannerSettings;
use super::reach::Reachability;
use crate::task::Task;
use std::sync::OnceLock;

/// What the planner is given: the task, its settings, and the reachability table of the search
/// heuristics, solved once on first use (every IK query once).
#[derive(Debug, Clone)]
pub struct Problem {
    /// The task.
    pub task: Task,
    settings: PlannerSettings,
    reach: OnceLock<Reachability>,
}

impl Problem {
    /// A problem of `task` planned with `settings`.
    pub fn new(task: Task, settings: PlannerSettings) -> Self {
        Self {
            task,
            settings,
            reach: OnceLock::new(),
        }
    }

    /// The planner settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The planner settings, to change; forgets the reachability table (it depends on the IK
    /// settings).
    pub fn settings_mut(&mut self) -> &mut PlannerSettings {
        self.reach = OnceLock::new();
        &mut self.settings
    }

    /// The reachability table, computed on first use and kept.
    pub fn reachability(&self) -> &Reachability {
        self.reach
            .get_or_init(|| Reachability::compute(&self.task, &self.settings.ik_settings()))
    }
}
