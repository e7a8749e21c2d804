//! Per-finger impedance control (SPEC §6): τ = Jᵀ(P(x_ref − x) + D(ẋ_ref − ẋ) + f_ref) plus
//! gravity compensation.

use crate::world::{Finger, GRAVITY, JointAngles};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Impedance gains, the `[sim.impedance]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    /// Stiffness P [N/m] (default 300; SPEC §6 has 100, see `reports/campaigns/history.md`).
    pub stiffness: f64,
    /// Damping D [N·s/m] (default 8.7: SPEC §6's damping ratio, D/√P = 0.5, at P = 300).
    pub damping: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            stiffness: 300.0,
            damping: 8.7,
        }
    }
}

/// Where the tip centre should be and what force it should apply to the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipReference {
    /// Tip centre [m].
    pub position: Point3<f64>,
    /// Tip centre velocity [m/s].
    pub velocity: Vector3<f64>,
    /// Force the tip applies to the object [N] (zero when free).
    pub force: Vector3<f64>,
}

impl TipReference {
    /// Hold the tip centre still at `position`, pushing nothing.
    pub fn still(position: Point3<f64>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            force: Vector3::zeros(),
        }
    }
}

/// The joint torques of one finger [N·m], clamped to the model's effort limits.
pub fn torques(
    finger: &Finger,
    gains: &Gains,
    q: &JointAngles,
    qd: &Vector3<f64>,
    reference: &TipReference,
) -> Vector3<f64> {
    let j = finger.jacobian(q);
    let x = finger.tip(q);
    let xd = j * qd;
    let f = (reference.position - x) * gains.stiffness
        + (reference.velocity - xd) * gains.damping
        + reference.force;
    let tau = j.transpose() * f + finger.gravity_torque(q, &GRAVITY);
    let limits = finger.effort_limits();
    Vector3::from_fn(|i, _| tau[i].clamp(-limits[i], limits[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::urdf::UrdfModel;
    use nalgebra::Isometry3;
    use std::path::Path;

    /// SPEC §6's gains, which the hand computation below uses.
    const SPEC_GAINS: Gains = Gains {
        stiffness: 100.0,
        damping: 5.0,
    };

    #[test]
    fn torque_matches_a_hand_computation_at_full_stretch() {
        // At q = 0 the finger hangs straight down; by hand (see the closing note of the
        // simulation issue): J columns (0, −0.32, 0.05945), (−0.32, 0, 0), (−0.16, 0, 0);
        // gravity holds joint 1 with 9.81·Σ m·|y_com| = 0.060356 N·m, joints 2 and 3 with 0.
        let base = Isometry3::translation(0.0, 0.0, 0.32);
        let finger = Finger::new(UrdfModel::builtin_finger(), base, None, Path::new("b")).unwrap();
        let q = JointAngles::zeros();
        let tip = finger.tip(&q);
        let reference = TipReference {
            position: tip + Vector3::new(0.01, 0.0, 0.0),
            velocity: Vector3::zeros(),
            force: Vector3::new(0.0, 0.0, -2.0),
        };
        let tau = torques(&finger, &SPEC_GAINS, &q, &Vector3::zeros(), &reference);
        let expected = Vector3::new(-0.05945 * 2.0 + 0.060356, -0.32, -0.16);
        assert!((tau - expected).norm() < 1e-5, "{tau} vs {expected}");
        // Damping acts on the tip velocity J q̇: a joint-2 rate of 1 rad/s moves the tip at
        // −0.32 m/s along x, so D adds Jᵀ(5 · 0.32, 0, 0).
        let qd = Vector3::new(0.0, 1.0, 0.0);
        let tau = torques(&finger, &SPEC_GAINS, &q, &qd, &TipReference::still(tip));
        let expected = Vector3::new(0.060356, -0.32 * 1.6, -0.16 * 1.6);
        assert!((tau - expected).norm() < 1e-5, "{tau} vs {expected}");
    }
}
