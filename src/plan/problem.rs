//! A planning problem: a task with the planner's settings, its reachability table and what
//! its ADMM runs learnt.

use super::PlannerSettings;
use super::admm::Memory;
use super::reach::Reachability;
use crate::task::Task;
use std::sync::OnceLock;

/// What the planner is given: the task, its settings, and the reachability table of the search
/// heuristics, solved once on first use (every IK query once), and what the ADMM runs so far
/// learnt (see [`Memory`]).
#[derive(Debug, Clone)]
pub struct Problem {
    /// The task.
    pub task: Task,
    settings: PlannerSettings,
    reach: OnceLock<Reachability>,
    memory: Memory,
}

impl Problem {
    /// A problem of `task` planned with `settings`.
    pub fn new(task: Task, settings: PlannerSettings) -> Self {
        Self {
            task,
            settings,
            reach: OnceLock::new(),
            memory: Memory::default(),
        }
    }

    /// The planner settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// The planner settings, to change; forgets the reachability table and the ADMM's memory (they depend on the IK and ADMM settings).
    pub fn settings_mut(&mut self) -> &mut PlannerSettings {
        self.reach = OnceLock::new();
        self.memory = Memory::default();
        &mut self.settings
    }

    /// The reachability table, computed on first use and kept.
    pub fn reachability(&self) -> &Reachability {
        self.reach
            .get_or_init(|| Reachability::compute(&self.task, &self.settings.ik_settings()))
    }

    /// What the ADMM runs so far learnt.
    pub fn admm_memory(&self) -> &Memory {
        &self.memory
    }
}
