//! What a simulator builds: the object, the ground and the fingers of a task.

use crate::task::Task;
use crate::world::{BoxObject, Finger, Ground};
use nalgebra::Isometry3;

/// The physical scene of a task; every backend builds the same one.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The object.
    pub object: BoxObject,
    /// Where the object starts (at rest).
    pub start: Isometry3<f64>,
    /// The ground plane.
    pub ground: Ground,
    /// The fingers, from the model file in `assets/` (or the scenario's).
    pub fingers: Vec<Finger>,
}

impl Scene {
    /// The scene of a task.
    pub fn of(task: &Task) -> Self {
        Self {
            object: task.object.clone(),
            start: task.start,
            ground: task.ground.clone(),
            fingers: task.fingers.clone(),
        }
    }
}
