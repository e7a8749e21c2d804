//! What the networks see of a search state: the modes chosen so far as action indices and the
//! intermediate goal λ_n as 12 numbers (SPEC §5).

use crate::plan::modes::{Mode, all_modes};
use nalgebra::Isometry3;
use std::collections::HashMap;

/// Numbers in the goal encoding.
pub const GOAL_FEATURES: usize = 12;

/// The goal λ_n = [q(nd), q(nd + h)] as 12 numbers: the current desired position [m] and
/// rotation vector [rad] (log R), then the relative pose to the future one in the current
/// frame q(nd)⁻¹ q(nd + h): its translation [m] and rotation vector [rad].
pub fn goal_features(goal: &[Isometry3<f64>; 2]) -> [f64; GOAL_FEATURES] {
    let [now, ahead] = goal;
    let rel = now.inverse() * ahead;
    let mut out = [0.0; GOAL_FEATURES];
    let p = now.translation.vector;
    let r = now.rotation.scaled_axis();
    let rel_r = rel.rotation.scaled_axis();
    let rel_p = rel.translation.vector;
    for i in 0..3 {
        out[i] = p[i];
        out[3 + i] = r[i];
        out[6 + i] = rel_p[i];
        out[9 + i] = rel_r[i];
    }
    out
}

/// The action space of a hand (every two-finger mode, SPEC §4) and each mode's index.
#[derive(Debug, Clone)]
pub struct ActionSpace {
    /// Fingers N_c.
    pub fingers: usize,
    /// Regions of the object.
    pub regions: usize,
    /// The modes, in the order of the search's rules.
    pub modes: Vec<Mode>,
    index: HashMap<Mode, usize>,
}

impl ActionSpace {
    /// The action space of `fingers` fingers over `regions` regions.
    pub fn new(fingers: usize, regions: usize) -> Self {
        let modes = all_modes(fingers, regions);
        let index = modes.iter().cloned().zip(0..).collect();
        Self {
            fingers,
            regions,
            modes,
            index,
        }
    }

    /// Number of actions.
    pub fn len(&self) -> usize {
        self.modes.len()
    }

    /// Whether there are no actions (never: the all-free mode is one).
    pub fn is_empty(&self) -> bool {
        self.modes.is_empty()
    }

    /// The index of `mode`, if it belongs to this space.
    pub fn index(&self, mode: &Mode) -> Option<usize> {
        self.index.get(mode).copied()
    }

    /// The indices of `modes`, or `None` if one does not belong to this space.
    pub fn indices<'m>(&self, modes: impl IntoIterator<Item = &'m Mode>) -> Option<Vec<usize>> {
        modes.into_iter().map(|m| self.index(m)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    #[test]
    fn goal_features_of_a_known_relative_motion() {
        // Now: at (0.1, 0, 0.05) turned 90° about z; ahead: 2 cm further along the object's
        // own x axis (world +y) and 10° more about z.
        let yaw = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
        let now = Isometry3::from_parts(Translation3::new(0.1, 0.0, 0.05), yaw(90.0));
        let ahead = Isometry3::from_parts(Translation3::new(0.1, 0.02, 0.05), yaw(100.0));
        let f = goal_features(&[now, ahead]);
        let expect = [
            0.1,
            0.0,
            0.05,
            0.0,
            0.0,
            90f64.to_radians(),
            0.02,
            0.0,
            0.0,
            0.0,
            0.0,
            10f64.to_radians(),
        ];
        for (a, b) in f.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{f:?}");
        }
    }

    #[test]
    fn action_space_indices_match_the_rules_order() {
        let space = ActionSpace::new(2, 5);
        assert_eq!(space.len(), 31);
        for (i, m) in all_modes(2, 5).iter().enumerate() {
            assert_eq!(space.index(m), Some(i));
        }
        assert_eq!(space.index(&vec![1, 1]), None);
    }
}
