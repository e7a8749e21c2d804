//! Kinematic feasibility (paper III-A-3): which regions each finger can touch in each mode.

use crate::task::Task;
use crate::world::{IkSettings, JointAngles};
use serde::Serialize;

/// Points of a link closer than this inside the object's surface count as a collision [m].
pub const LINK_CLEARANCE: f64 = 0.002;

/// Samples per link in the link–object collision test.
const LINK_SAMPLES: usize = 24;

/// Reachability of one region by one finger over one mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionReach {
    /// Region number (1-based).
    pub region: usize,
    /// IK reached the region centre within tolerance at every step, with no link inside the
    /// object.
    pub reachable: bool,
    /// Largest IK error over the mode's steps [m].
    pub worst_ik_error: f64,
    /// Whether some posture of the mode put a link through the object.
    pub link_collision: bool,
}

/// One IK query: the tip's distance from its target, whether a link passed through the
/// object, and the posture (the next step's warm start).
#[derive(Debug, Clone)]
struct ReachSample {
    error: f64,
    collision: bool,
    posture: JointAngles,
}

/// For every finger and mode, the reach of every region.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reachability {
    /// `per_finger[c][n][k]`: finger c, mode n, region k + 1.
    pub per_finger: Vec<Vec<Vec<RegionReach>>>,
}

impl Reachability {
    /// Solves IK for every finger, step and region (the object at its desired pose, the tip
    /// one radius off the region centre), warm-starting each step from the previous posture.
    pub fn compute(task: &Task, ik: &IkSettings) -> Self {
        let steps = task.trajectory.len();
        let mut per_finger = Vec::new();
        for c in 0..task.fingers.len() {
            // [region][step]
            let mut table: Vec<Vec<ReachSample>> =
                vec![Vec::with_capacity(steps); task.regions.len()];
            for (k, row) in table.iter_mut().enumerate() {
                for t in 0..steps {
                    let start = row.last().map(|s: &ReachSample| &s.posture);
                    let sample = reach_once(task, c, k, t, start, ik);
                    row.push(sample);
                }
            }
            let modes = (0..task.trajectory.modes())
                .map(|n| {
                    let range = task.trajectory.mode_range(n);
                    (0..task.regions.len())
                        .map(|k| {
                            let cells = &table[k][range.clone()];
                            let worst = cells.iter().map(|c| c.error).fold(0.0, f64::max);
                            let hit = cells.iter().any(|c| c.collision);
                            RegionReach {
                                region: k + 1,
                                reachable: worst <= ik.tolerance && !hit,
                                worst_ik_error: worst,
                                link_collision: hit,
                            }
                        })
                        .collect()
                })
                .collect();
            per_finger.push(modes);
        }
        Self { per_finger }
    }

    /// Whether finger `c` may touch region `id` (1-based) throughout mode `n`.
    pub fn reachable(&self, c: usize, n: usize, id: usize) -> bool {
        id.checked_sub(1)
            .and_then(|k| self.per_finger.get(c)?.get(n)?.get(k))
            .is_some_and(|r| r.reachable)
    }
}

/// IK of finger `c` to region index `k` at step `t`: (error, link collision, posture).
fn reach_once(
    task: &Task,
    c: usize,
    k: usize,
    t: usize,
    start: Option<&JointAngles>,
    ik: &IkSettings,
) -> ReachSample {
    let finger = &task.fingers[c];
    let region = &task.regions[k];
    let target = task.tip_target(c, region, t);
    let sol = finger.ik(&target, start, ik);
    let pose_inv = task.trajectory.steps[t].pose.inverse();
    let hit = finger
        .link_samples(&sol.q, LINK_SAMPLES)
        .iter()
        .any(|p| task.object.contains(&(pose_inv * p), LINK_CLEARANCE));
    ReachSample {
        error: sol.error,
        collision: hit,
        posture: sol.q,
    }
}
