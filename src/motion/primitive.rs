//! The five motion primitives of the paper (S, SC, R, L, P) and how their goals are drawn.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::world::BoxObject;

/// A primitive object motion (paper IV-A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[value(rename_all = "verbatim")]
pub enum Primitive {
    /// Sliding on the ground.
    S,
    /// Sliding with curvature (a planar arc with yaw).
    SC,
    /// Rotating in place about the vertical.
    R,
    /// Lifting off the ground.
    L,
    /// Pivoting about a bottom edge.
    P,
}

impl Primitive {
    /// All five, in the paper's order.
    pub const ALL: [Primitive; 5] = [
        Primitive::S,
        Primitive::SC,
        Primitive::R,
        Primitive::L,
        Primitive::P,
    ];

    /// A random goal relative to `current` from the ranges of SPEC §1: S Δy ∈ ±0.10 m;
    /// R yaw ∈ ±90°; SC Δx, Δy ∈ ±0.05 m and yaw ∈ ±45°; L Δz ∈ [0, 0.10] m;
    /// P a rotation ∈ [0, 45°] about the object's own y axis.
    pub fn random_goal(self, current: &Isometry3<f64>, rng: &mut impl Rng) -> Goal {
        let deg = std::f64::consts::PI / 180.0;
        let (offset, rotation) = match self {
            Primitive::S => (
                Some(Vector3::new(0.0, rng.gen_range(-0.10..=0.10), 0.0)),
                Vector3::zeros(),
            ),
            Primitive::SC => (
                Some(Vector3::new(
                    rng.gen_range(-0.05..=0.05),
                    rng.gen_range(-0.05..=0.05),
                    0.0,
                )),
                Vector3::z() * rng.gen_range(-45.0..=45.0) * deg,
            ),
            Primitive::R => (
                Some(Vector3::zeros()),
                Vector3::z() * rng.gen_range(-90.0..=90.0) * deg,
            ),
            Primitive::L => (
                Some(Vector3::new(0.0, 0.0, rng.gen_range(0.0..=0.10))),
                Vector3::zeros(),
            ),
            Primitive::P => (
                None,
                current.rotation * Vector3::y() * rng.gen_range(0.0..=45.0) * deg,
            ),
        };
        Goal {
            primitive: self,
            offset,
            rotation,
        }
    }
}

/// The goal of one motion segment, relative to the pose it starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Which primitive this is (P derives a missing offset from its pivot edge).
    pub primitive: Primitive,
    /// Offset of the centre, world axes [m]; `None` for "derived from the pivot edge".
    pub offset: Option<Vector3<f64>>,
    /// Rotation vector applied in world axes (R₁ = exp(φ)·R₀) [rad].
    pub rotation: Vector3<f64>,
}

impl Goal {
    /// The paper's Table II goal of a primitive: position offset [m] and rotation vector
    /// [rad], world axes. For P the offset is derived from the pivot (see [`Goal::resolve`]),
    /// so it is `None`.
    pub fn table2(primitive: Primitive) -> Self {
        let deg = std::f64::consts::PI / 180.0;
        let (offset, rotation) = match primitive {
            Primitive::S => (Some(Vector3::new(0.0, 0.10, 0.0)), Vector3::zeros()),
            Primitive::SC => (
                Some(Vector3::new(0.0, 0.05, 0.0)),
                Vector3::z() * 45.0 * deg,
            ),
            Primitive::R => (Some(Vector3::zeros()), Vector3::z() * 90.0 * deg),
            Primitive::L => (Some(Vector3::new(0.0, 0.0, 0.10)), Vector3::zeros()),
            Primitive::P => (None, Vector3::y() * 45.0 * deg),
        };
        Self {
            primitive,
            offset,
            rotation,
        }
    }

    /// The Table II goal of a segment that starts at orientation `start`: a pivot turns with
    /// the object, 45° about its own y axis (as a random composite's pivot does), so it tips a
    /// turned object over the same bottom edge; the others' goals are in world axes.
    pub fn table2_at(primitive: Primitive, start: &UnitQuaternion<f64>) -> Self {
        let mut goal = Self::table2(primitive);
        if primitive == Primitive::P {
            goal.rotation = start * goal.rotation;
        }
        goal
    }

    /// The goal pose reached from `start`. Without an offset the motion is a rotation about
    /// the object's bottom edge (or vertex) that leads in the tipping direction φ × z, so the
    /// edge stays where it is: p₁ = e + R(p₀ − e).
    pub fn resolve(&self, start: &Isometry3<f64>, object: &BoxObject) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_scaled_axis(self.rotation);
        let p0 = start.translation.vector;
        let p1 = match self.offset {
            Some(offset) => p0 + offset,
            None => {
                let e = pivot_point(start, object, &self.rotation);
                e + rot * (p0 - e)
            }
        };
        Isometry3::from_parts(Translation3::from(p1), self.end_rotation(&start.rotation))
    }

    /// The orientation reached from orientation `start` (the rotation of [`Goal::resolve`]).
    pub fn end_rotation(&self, start: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(self.rotation) * start
    }
}

/// The point a pivot turns about: the midpoint of the lowest vertices that lead in the
/// tipping direction φ × z.
fn pivot_point(
    start: &Isometry3<f64>,
    object: &BoxObject,
    rotation: &Vector3<f64>,
) -> Vector3<f64> {
    let verts: Vec<Vector3<f64>> = object
        .vertices()
        .iter()
        .map(|v| (start * v).coords)
        .collect();
    let lead = rotation.cross(&Vector3::z());
    let zmin = verts.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    let bottom: Vec<&Vector3<f64>> = verts.iter().filter(|v| v.z < zmin + 1e-9).collect();
    if lead.norm() < 1e-12 {
        return bottom.iter().copied().sum::<Vector3<f64>>() / bottom.len() as f64;
    }
    let best = bottom.iter().map(|v| v.dot(&lead)).fold(f64::MIN, f64::max);
    let edge: Vec<&&Vector3<f64>> = bottom
        .iter()
        .filter(|v| v.dot(&lead) > best - 1e-9 * lead.norm())
        .collect();
    edge.iter().copied().copied().sum::<Vector3<f64>>() / edge.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pivot_goal_is_the_exact_edge_rotation() {
        let start = Isometry3::translation(0.0, 0.0, 0.05);
        let goal = Goal::table2(Primitive::P).resolve(&start, &BoxObject::default());
        let p = goal.translation.vector;
        // 45° about the +x bottom edge: centre at (0.05, 0, 0.05·√2).
        assert!(
            (p - Vector3::new(0.05, 0.0, 0.05 * 2f64.sqrt())).norm() < 1e-12,
            "{p}"
        );
    }
}
