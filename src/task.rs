//! A manipulation task (paper §II-A): the object, its regions, the ground, the fingers and the
//! desired motion, with the per-step ground contacts and wrenches derived from them. A leaf
//! domain type: it knows nothing of planner or simulator settings.

use crate::motion::{Goal, Trajectory, Wrench, desired_wrench};
use crate::world::{BoxObject, Finger, Ground, GroundContact, Region};
use nalgebra::{Isometry3, Point3};

/// The parts a task is assembled from (see [`Task`] for their meaning).
#[derive(Debug, Clone)]
pub struct TaskParts {
    /// Task name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The object.
    pub object: BoxObject,
    /// Start pose of the object.
    pub start: Isometry3<f64>,
    /// Touchable regions, `regions[i].id == i + 1`.
    pub regions: Vec<Region>,
    /// The ground.
    pub ground: Ground,
    /// The fingers.
    pub fingers: Vec<Finger>,
    /// The desired motion.
    pub trajectory: Trajectory,
    /// The segment goals the motion was built from.
    pub goals: Vec<Goal>,
}

/// A validated task with the per-step quantities the planner needs precomputed.
#[derive(Debug, Clone)]
pub struct Task {
    /// Task name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The object.
    pub object: BoxObject,
    /// Start pose of the object (at rest).
    pub start: Isometry3<f64>,
    /// Touchable regions, `regions[i].id == i + 1`.
    pub regions: Vec<Region>,
    /// The ground.
    pub ground: Ground,
    /// The fingers (N_c of them).
    pub fingers: Vec<Finger>,
    /// The desired motion, T steps.
    pub trajectory: Trajectory,
    /// The segment goals the motion was built from.
    pub goals: Vec<Goal>,
    /// Environment contacts at every step (from the desired motion).
    pub ground_contacts: Vec<Vec<GroundContact>>,
    /// Desired force [N] and torque [N·m] about the centre of mass at every step, world axes.
    pub wrenches: Vec<Wrench>,
}

impl Task {
    /// Assembles a task and precomputes the ground contacts and desired wrenches.
    pub fn new(p: TaskParts) -> Self {
        let ground_contacts = p
            .trajectory
            .steps
            .iter()
            .map(|s| p.ground.contacts(&p.object, s))
            .collect();
        let wrenches = p
            .trajectory
            .steps
            .iter()
            .map(|s| desired_wrench(&p.object, s))
            .collect();
        Self {
            name: p.name,
            description: p.description,
            object: p.object,
            start: p.start,
            regions: p.regions,
            ground: p.ground,
            fingers: p.fingers,
            trajectory: p.trajectory,
            goals: p.goals,
            ground_contacts,
            wrenches,
        }
    }

    /// The task's first `steps` steps: the motion up to there, with the segment ends (and
    /// their goals) it reaches.
    pub fn prefix(&self, steps: usize) -> Task {
        let n = steps.min(self.trajectory.len());
        let mut t = self.clone();
        t.trajectory.steps.truncate(n);
        t.trajectory.goals.retain(|g| g.step < n);
        t.goals.truncate(t.trajectory.goals.len());
        t.ground_contacts.truncate(n);
        t.wrenches.truncate(n);
        t
    }

    /// The region with number `id` (1-based).
    pub fn region(&self, id: usize) -> Option<&Region> {
        id.checked_sub(1).and_then(|i| self.regions.get(i))
    }

    /// Where the centre of the fingertip must be to touch `region` at its centre at step `t`:
    /// one tip radius out along the outward normal, world frame [m].
    pub fn tip_target(&self, finger: usize, region: &Region, t: usize) -> Point3<f64> {
        let pose = &self.trajectory.steps[t].pose;
        let r = self.fingers[finger].tip_radius;
        pose * (region.center + region.normal * r)
    }
}
