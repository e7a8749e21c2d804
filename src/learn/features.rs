//! What the networks see of a search state: the modes chosen so far as action indices and the
//! intermediate goal λ_n as 12 numbers (SPEC §5), in the world (the paper's) or without the
//! planar position and heading (a model's [`GoalEncoding`]).

use crate::plan::modes::{Mode, all_modes};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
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

/// The last `history` of the modes chosen so far (all of them when `history` is 0): what a
/// model's recurrent layer reads of a state ([`super::records::TrainSettings::history`]).
pub fn recent(modes: &[u8], history: usize) -> &[u8] {
    match history {
        0 => modes,
        h => &modes[modes.len().saturating_sub(h)..],
    }
}

/// How a model reads the goal features.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum GoalEncoding {
    /// As [`goal_features`] gives them: the current pose in the world (SPEC §5).
    #[default]
    World,
    /// The current pose without what the ground plane does not see: the planar position and
    /// the heading are dropped (0), the height kept, and the rotation replaced by the
    /// direction of gravity in the object's frame (its tilt); the relative motion ahead, in
    /// the object's frame already, as it is. A composite that wanders far from where the
    /// training tasks went reads the same as one that stayed near.
    Local,
}

impl GoalEncoding {
    /// `features` (of [`goal_features`]) as this encoding reads them.
    pub fn encode(self, features: &[f64; GOAL_FEATURES]) -> [f64; GOAL_FEATURES] {
        let mut out = *features;
        if self == GoalEncoding::Local {
            let r = UnitQuaternion::from_scaled_axis(Vector3::new(
                features[3],
                features[4],
                features[5],
            ));
            let down = r.inverse() * Vector3::new(0.0, 0.0, -1.0);
            out[0] = 0.0;
            out[1] = 0.0;
            out[3] = down.x;
            out[4] = down.y;
            out[5] = down.z;
        }
        out
    }

    /// Whether this is the default encoding (a model file leaves it out).
    pub fn is_world(&self) -> bool {
        *self == GoalEncoding::World
    }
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
    fn the_local_encoding_sees_height_tilt_and_the_motion_ahead_not_where_or_which_way() {
        // The same relative motion at two places and headings, one tilted 30° about x.
        let at = |x: f64, y: f64, yaw: f64, tilt: f64| {
            let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt.to_radians());
            let now = Isometry3::from_parts(Translation3::new(x, y, 0.05), r);
            let step = Isometry3::from_parts(
                Translation3::new(0.01, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1),
            );
            GoalEncoding::Local.encode(&goal_features(&[now, now * step]))
        };
        let a = at(0.0, 0.0, 0.0, 0.0);
        let b = at(0.3, -0.2, 135.0, 0.0);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
        }
        assert!((a[2] - 0.05).abs() < 1e-12);
        assert!(
            (a[5] + 1.0).abs() < 1e-12,
            "upright: gravity along −z of the object"
        );
        // Tilted 30° about its x axis: gravity in its frame (0, −sin 30°, −cos 30°).
        let c = at(0.1, 0.1, 40.0, 30.0);
        let half = 30f64.to_radians();
        assert!((c[4] + half.sin()).abs() < 1e-12 && (c[5] + half.cos()).abs() < 1e-12);
        assert_eq!(GoalEncoding::World.encode(&a), a);
    }

    #[test]
    fn the_history_window_keeps_the_last_modes() {
        let modes = [3, 1, 4, 1, 5];
        assert_eq!(recent(&modes, 0), &modes);
        assert_eq!(recent(&modes, 2), &[1, 5]);
        assert_eq!(recent(&modes, 9), &modes);
        assert!(recent(&[], 3).is_empty());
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
