//! The ground plane and the environment contacts it makes with the object.

use super::object::{BodyState, BoxObject};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A horizontal ground plane z = `height`, world z up.
#[derive(Debug, Clone, PartialEq)]
pub struct Ground {
    /// Height of the plane [m].
    pub height: f64,
    /// Object–ground friction coefficient μₑ.
    pub mu: f64,
    /// A vertex closer than this to the plane is in contact [m] (default 1 mm).
    pub tolerance: f64,
}

impl Default for Ground {
    fn default() -> Self {
        Self {
            height: 0.0,
            mu: 0.8,
            tolerance: 1e-3,
        }
    }
}

/// Speeds and accelerations below this count as zero [m/s, m/s²].
pub const MOTION_EPS: f64 = 1e-9;

/// One object vertex resting on the ground at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundContact {
    /// Which vertex of [`BoxObject::vertices`].
    pub vertex: usize,
    /// Contact point in the world [m].
    pub point: Point3<f64>,
    /// Contact point relative to the centre of mass, world axes [m].
    pub lever: Vector3<f64>,
    /// Direction of sliding (unit, horizontal) when the vertex slides; `None` when it sticks.
    pub sliding: Option<Vector3<f64>>,
}

impl Ground {
    /// The environment contacts of the object in state `s`: every vertex within the tolerance
    /// of the plane that neither moves nor accelerates upward (the ground cannot pull), marked
    /// sliding along its tangential velocity when that is nonzero.
    pub fn contacts(&self, object: &BoxObject, s: &BodyState) -> Vec<GroundContact> {
        let centre = s.pose.translation.vector;
        let mut out = Vec::new();
        for (vertex, v) in object.vertices().iter().enumerate() {
            let point = s.pose * v;
            if point.z - self.height > self.tolerance {
                continue;
            }
            let lever = point.coords - centre;
            let vel = s.point_velocity(&lever);
            let acc = s.point_acceleration(&lever);
            if vel.z > MOTION_EPS || acc.z > MOTION_EPS {
                continue;
            }
            let tangential = Vector3::new(vel.x, vel.y, 0.0);
            let sliding = (tangential.norm() > MOTION_EPS).then(|| tangential.normalize());
            out.push(GroundContact {
                vertex,
                point,
                lever,
                sliding,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;

    #[test]
    fn resting_cube_has_four_sticking_contacts() {
        let s = BodyState::at_rest(Isometry3::translation(0.0, 0.0, 0.05));
        let c = Ground::default().contacts(&BoxObject::default(), &s);
        assert_eq!(c.len(), 4);
        assert!(
            c.iter()
                .all(|c| c.sliding.is_none() && c.point.z.abs() < 1e-12)
        );
    }

    #[test]
    fn a_vertex_accelerating_upward_is_not_a_contact() {
        let mut s = BodyState::at_rest(Isometry3::translation(0.0, 0.0, 0.05));
        s.acceleration = Vector3::new(0.0, 0.0, 0.1);
        assert!(
            Ground::default()
                .contacts(&BoxObject::default(), &s)
                .is_empty()
        );
    }
}
