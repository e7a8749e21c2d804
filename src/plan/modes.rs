//! Contact modes and the legal-action rules of the search (SPEC §4, paper III-A-1 and III-A-3):
//! one finger per region, at most one finger changes between modes and only by making or
//! breaking contact, changes only between static modes, kinematic reachability, enough
//! contacts while the object turns, and two contacts while nothing else holds it up.

use crate::plan::reach::Reachability;
use crate::plan::sequence::ContactSequence;
use crate::task::Task;
use crate::world::MOTION_EPS;

/// A contact mode: the region of each finger (0 = free) for the d steps of one planning step.
pub type Mode = Vec<usize>;

/// Every mode of `fingers` fingers over `regions` regions with no region held twice, in a
/// fixed order (the action space; 31 for two fingers and five regions).
pub fn all_modes(fingers: usize, regions: usize) -> Vec<Mode> {
    let mut out = vec![Vec::new()];
    for _ in 0..fingers {
        let mut next = Vec::new();
        for m in &out {
            for r in 0..=regions {
                if r == 0 || !m.contains(&r) {
                    let mut m2 = m.clone();
                    m2.push(r);
                    next.push(m2);
                }
            }
        }
        out = next;
    }
    out
}

/// What the rules need to know about each planning step of a task, computed once.
#[derive(Debug, Clone)]
pub struct ModeRules {
    /// The action space.
    pub modes: Vec<Mode>,
    /// Whether mode n's steps all have zero desired velocity and acceleration.
    pub is_static: Vec<bool>,
    /// Whether the desired angular acceleration is nonzero at some step of mode n.
    pub rotating: Vec<bool>,
    /// Whether the object has no ground contact at some step of mode n (lifted).
    pub unsupported: Vec<bool>,
    /// `allowed[n][a]`: action a passes the per-mode rules at planning step n (reachability
    /// of every region it uses, enough contacts while rotating or unsupported).
    pub allowed: Vec<Vec<bool>>,
    /// Contacts required while rotating: min(N_c, 3).
    pub min_rotating_contacts: usize,
    /// Contacts required while unsupported: min(N_c, 2).
    pub min_unsupported_contacts: usize,
}

/// The first planning step that no legal sequence gets past.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeadEnd {
    /// The planning step (0-based).
    pub step: usize,
    /// Whether some mode passed the step's own rules (reachability, contact counts), so only
    /// the switching rules rule it out.
    pub any_allowed: bool,
}

/// Finger contacts required while the object has no ground contact. One frictional point
/// contact on a side face can hold the cube only with its force through the centre of mass,
/// which needs the contact 4 cm below the centre and the force exactly on the cone boundary
/// (μ·a/2 = 0.8·0.05 m = 0.04 m, the region's half size): nothing an open-loop execution can
/// rely on, so a lifted object needs two.
pub const UNSUPPORTED_CONTACTS: usize = 2;

impl ModeRules {
    /// Builds the rules of `task` from its reachability table.
    pub fn new(task: &Task, reach: &Reachability) -> Self {
        let traj = &task.trajectory;
        let n_modes = traj.modes();
        let modes = all_modes(task.fingers.len(), task.regions.len());
        let is_static: Vec<bool> = (0..n_modes)
            .map(|n| {
                traj.steps[traj.mode_range(n)]
                    .iter()
                    .all(|s| s.is_static(MOTION_EPS))
            })
            .collect();
        let rotating: Vec<bool> = (0..n_modes)
            .map(|n| {
                traj.steps[traj.mode_range(n)]
                    .iter()
                    .any(|s| s.angular_acceleration.norm() > MOTION_EPS)
            })
            .collect();
        let unsupported: Vec<bool> = (0..n_modes)
            .map(|n| {
                task.ground_contacts[traj.mode_range(n)]
                    .iter()
                    .any(Vec::is_empty)
            })
            .collect();
        let min_rotating_contacts = task.fingers.len().min(3);
        let min_unsupported_contacts = task.fingers.len().min(UNSUPPORTED_CONTACTS);
        let allowed = (0..n_modes)
            .map(|n| {
                modes
                    .iter()
                    .map(|m| {
                        let reachable = m
                            .iter()
                            .enumerate()
                            .all(|(c, &r)| r == 0 || reach.reachable(c, n, r));
                        let contacts = m.iter().filter(|&&r| r != 0).count();
                        reachable
                            && (!rotating[n] || contacts >= min_rotating_contacts)
                            && (!unsupported[n] || contacts >= min_unsupported_contacts)
                    })
                    .collect()
            })
            .collect();
        Self {
            modes,
            is_static,
            rotating,
            unsupported,
            allowed,
            min_rotating_contacts,
            min_unsupported_contacts,
        }
    }

    /// Number of planning steps N.
    pub fn depth(&self) -> usize {
        self.is_static.len()
    }

    /// Whether any complete legal sequence exists (see [`ModeRules::dead_end`]).
    pub fn has_complete_sequence(&self) -> bool {
        self.depth() > 0 && self.dead_end().is_none()
    }

    /// Where every legal sequence ends: a forward pass over the set of modes that can be
    /// reached at each planning step, and the first step where that set is empty, with
    /// whether any mode passed that step's own rules (none when a complete sequence exists).
    pub fn dead_end(&self) -> Option<DeadEnd> {
        self.dead_end_kept(|_, _| true)
    }

    /// [`ModeRules::dead_end`] of the sequences whose every mode `keep(n, a)` also accepts at
    /// its planning step n (the modes that did not fail a per-mode test of the ADMM, say).
    pub fn dead_end_kept(&self, keep: impl Fn(usize, usize) -> bool) -> Option<DeadEnd> {
        let step = self.first_dead_step(0, Vec::new(), &keep)?;
        Some(DeadEnd {
            step,
            any_allowed: self.allowed[step].iter().any(|&a| a),
        })
    }

    /// Whether the modes chosen so far extend to a complete legal sequence (the forward pass
    /// of [`ModeRules::dead_end`] from the last of them).
    pub fn completes(&self, chosen: &[Mode]) -> bool {
        let Some(last) = chosen.last() else {
            return self.first_dead_step(0, Vec::new(), &|_, _| true).is_none();
        };
        match self.modes.iter().position(|m| m == last) {
            Some(a) => self
                .first_dead_step(chosen.len(), vec![a], &|_, _| true)
                .is_none(),
            None => false,
        }
    }

    /// The forward pass from planning step `from`, with `live` the modes possible at step
    /// `from` − 1 (at step 0 every allowed mode is possible) and only modes `keep` accepts:
    /// the first step where no mode is.
    fn first_dead_step(
        &self,
        from: usize,
        mut live: Vec<usize>,
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> Option<usize> {
        for n in from..self.depth() {
            live = self.next_live(n, &live, keep);
            if live.is_empty() {
                return Some(n);
            }
        }
        None
    }

    /// The modes possible at planning step `n` (allowed, accepted by `keep`, and following
    /// one of `live`, the modes possible at step n − 1, unless n = 0).
    fn next_live(
        &self,
        n: usize,
        live: &[usize],
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> Vec<usize> {
        (0..self.modes.len())
            .filter(|&a| self.allowed[n][a] && keep(n, a))
            .filter(|&a| {
                n == 0
                    || live
                        .iter()
                        .any(|&p| self.transition_allowed(&self.modes[p], &self.modes[a], n))
            })
            .collect()
    }

    /// Why no legal sequence gets past `end`: which regions each finger reaches there and
    /// what the step needs.
    pub fn explain(&self, end: &DeadEnd, reach: &Reachability) -> String {
        let n = end.step;
        if end.any_allowed && n > 0 {
            return format!(
                "planning step {n}: no mode allowed there follows one possible at step {} ({})",
                n - 1,
                self.switch_detail(n, reach, &|_, _| true)
            );
        }
        let needs = match (self.rotating[n], self.unsupported[n]) {
            (true, _) => format!(
                "; the object turns there, which needs {} fingers touching",
                self.min_rotating_contacts
            ),
            (_, true) => format!(
                "; nothing else holds the object up there, which needs {} fingers touching",
                self.min_unsupported_contacts
            ),
            _ => String::new(),
        };
        format!(
            "planning step {n}: no mode allowed ({} at every step of it by IK{needs})",
            reached_text(
                reach,
                n,
                self.modes.first().map_or(0, Vec::len),
                &self.modes
            )
        )
    }

    /// Why the modes possible at planning step n − 1 (n ≥ 1; those `keep` accepts) have no
    /// legal successor at step n: the first of them, what the fingers reach at step n, and
    /// the switching rule that holds there.
    pub fn switch_detail(
        &self,
        n: usize,
        reach: &Reachability,
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> String {
        const SHOWN: usize = 6;
        let mut before = Vec::new();
        for k in 0..n.min(self.depth()) {
            before = self.next_live(k, &before, keep);
        }
        let shown = ContactSequence {
            modes: (before.iter().take(SHOWN))
                .map(|&a| self.modes[a].clone())
                .collect(),
        };
        let more = match before.len() > SHOWN {
            true => format!(" and {} more", before.len() - SHOWN),
            false => String::new(),
        };
        let switching = match (self.is_static[n - 1], self.is_static[n]) {
            (true, true) => "one finger may make or break contact from one step to the next",
            _ => "the object moves from one step to the next, so no finger may change its region",
        };
        format!(
            "possible at step {}, a region per finger, 0 = none: {}{more}; at step {n} {} by \
             IK; {switching}",
            n - 1,
            shown.to_text(),
            reached_text(
                reach,
                n,
                self.modes.first().map_or(0, Vec::len),
                &self.modes
            )
        )
    }

    /// Whether mode `next` may follow mode `prev` from planning step n − 1 to n: no change, or
    /// one finger making or breaking contact between two static modes.
    pub fn transition_allowed(&self, prev: &Mode, next: &Mode, n: usize) -> bool {
        let changed: Vec<usize> = (0..prev.len()).filter(|&c| prev[c] != next[c]).collect();
        match changed.as_slice() {
            [] => true,
            [c] => {
                let makes_or_breaks = prev[*c] == 0 || next[*c] == 0;
                makes_or_breaks && self.is_static[n - 1] && self.is_static[n]
            }
            _ => false,
        }
    }

    /// The number of complete legal sequences whose every mode `keep(n, a)` accepts at its
    /// planning step n (a forward count over the steps: the rules look back one mode only).
    /// A float, exact below 2⁵³, as the count of a long motion is astronomical.
    pub fn count_complete(&self, keep: impl Fn(usize, usize) -> bool) -> f64 {
        let k = self.modes.len();
        let mut ways: Vec<f64> = Vec::new();
        for n in 0..self.depth() {
            ways = (0..k)
                .map(|a| match (self.allowed[n][a] && keep(n, a), n) {
                    (false, _) => 0.0,
                    (true, 0) => 1.0,
                    (true, _) => (0..k)
                        .filter(|&p| ways[p] > 0.0)
                        .filter(|&p| self.transition_allowed(&self.modes[p], &self.modes[a], n))
                        .map(|p| ways[p])
                        .sum(),
                })
                .collect();
        }
        ways.iter().sum()
    }

    /// The legal actions (indices into [`ModeRules::modes`]) after the modes chosen so far.
    pub fn legal(&self, chosen: &[Mode]) -> Vec<usize> {
        let n = chosen.len();
        if n >= self.depth() {
            return Vec::new();
        }
        (0..self.modes.len())
            .filter(|&a| self.allowed[n][a])
            .filter(|&a| {
                chosen
                    .last()
                    .is_none_or(|prev| self.transition_allowed(prev, &self.modes[a], n))
            })
            .collect()
    }
}

/// Which regions each of the `fingers` reaches at every step of planning step `n`.
fn reached_text(reach: &Reachability, n: usize, fingers: usize, modes: &[Mode]) -> String {
    let regions = modes.iter().flatten().copied().max().unwrap_or(0);
    let reached: Vec<String> = (0..fingers)
        .map(|c| {
            let r: Vec<String> = (1..=regions)
                .filter(|&r| reach.reachable(c, n, r))
                .map(|r| r.to_string())
                .collect();
            format!("finger {} reaches regions [{}]", c + 1, r.join(", "))
        })
        .collect();
    reached.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_fingers_on_five_regions_have_31_modes() {
        let m = all_modes(2, 5);
        assert_eq!(m.len(), 31);
        assert!(m.iter().all(|m| m[0] == 0 || m[0] != m[1]));
    }
}
