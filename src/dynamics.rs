//! Rigid-body dynamics shared by the planner and the simulator harness: semi-implicit Euler
//! integration of the object under a contact wrench plus gravity, and the pose error D.

use crate::motion::Wrench;
use crate::world::{BoxObject, GRAVITY};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Integrates the object from rest at `start` under `wrenches[k]` (plus gravity) applied over
/// step k, with semi-implicit Euler: v ← v + Δt·a, ω ← ω + Δt·α, then p ← p + Δt·v and
/// R ← exp(Δt·ω)·R. Returns the pose after every step, `start` first (len = wrenches + 1).
pub fn integrate(
    object: &BoxObject,
    start: &Isometry3<f64>,
    wrenches: &[Wrench],
    dt: f64,
) -> Vec<Isometry3<f64>> {
    let mut poses = Vec::with_capacity(wrenches.len() + 1);
    let (mut p, mut r) = (start.translation.vector, start.rotation);
    let (mut v, mut w) = (Vector3::zeros(), Vector3::<f64>::zeros());
    poses.push(*start);
    for wr in wrenches {
        let iw = object.inertia_world(&Isometry3::from_parts(Translation3::from(p), r));
        let a = wr.force / object.mass + GRAVITY;
        let alpha = iw.try_inverse().map_or(Vector3::zeros(), |inv| {
            inv * (wr.torque - w.cross(&(iw * w)))
        });
        v += a * dt;
        w += alpha * dt;
        p += v * dt;
        r = UnitQuaternion::from_scaled_axis(w * dt) * r;
        poses.push(Isometry3::from_parts(Translation3::from(p), r));
    }
    poses
}

/// How far a pose is from the desired one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// ‖p − p̂‖ [m].
    pub position: f64,
    /// ‖log(R̂ᵀR)‖ [rad].
    pub angle: f64,
    /// D = ‖p − p̂‖ + β‖log(R̂ᵀR)‖ [m].
    pub distance: f64,
}

impl PoseError {
    /// Error of `actual` against `desired` with angle weight `beta` [m/rad].
    pub fn between(actual: &Isometry3<f64>, desired: &Isometry3<f64>, beta: f64) -> Self {
        let position = (actual.translation.vector - desired.translation.vector).norm();
        let angle = actual.rotation.angle_to(&desired.rotation);
        Self {
            position,
            angle,
            distance: position + beta * angle,
        }
    }

    /// Position part in centimetres.
    pub fn cm(&self) -> f64 {
        self.position * 100.0
    }

    /// Angle part in degrees.
    pub fn deg(&self) -> f64 {
        self.angle.to_degrees()
    }

    /// Non-finite errors (a diverged integration) count as infinitely far.
    pub fn is_finite(&self) -> bool {
        self.distance.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_fall_matches_the_semi_implicit_sum() {
        // Under gravity alone, after n steps: z = z0 − g Δt² n(n+1)/2.
        let cube = BoxObject::default();
        let start = Isometry3::translation(0.0, 0.0, 1.0);
        let n = 10;
        let poses = integrate(&cube, &start, &vec![Wrench::default(); n], 0.1);
        let z = poses[n].translation.vector.z;
        let expected = 1.0 - 9.81 * 0.01 * (n * (n + 1)) as f64 / 2.0;
        assert!((z - expected).abs() < 1e-12, "{z} vs {expected}");
    }
}
