//! The exact test that rejects a sequence before any ADMM iteration: every mode must admit
//! forces that satisfy the z-update's constraints (force balance, friction cones, force
//! bounds, ground floors). These constraints do not depend on the contact locations, the duals
//! or ρ, so a mode without such forces makes the first z-update infeasible whatever the rest
//! of the sequence is. The answer depends only on the mode's index and its regions, and it is
//! learnt at no extra cost where a first z-update succeeds (every mode of that sequence admits
//! forces) and by testing each mode alone where one fails; it is kept for every later
//! sequence through that mode (searches share most of their modes).

use super::AdmmSettings;
use super::layout::Layout;
use super::zstep::forces_exist;
use crate::plan::sequence::ContactSequence;
use crate::task::Task;
use std::collections::HashMap;
use std::sync::Mutex;

/// The verdicts of the modes tested so far, per (mode index, regions of the fingers). Valid
/// for one task and one set of ADMM settings: whoever changes either makes a new one.
#[derive(Debug, Default)]
pub struct ModeForces {
    known: Mutex<HashMap<(usize, Vec<usize>), bool>>,
}

impl Clone for ModeForces {
    fn clone(&self) -> Self {
        Self {
            known: Mutex::new(self.lock().clone()),
        }
    }
}

impl ModeForces {
    /// The table, usable even if a thread panicked while holding it (it only ever holds
    /// finished verdicts).
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(usize, Vec<usize>), bool>> {
        self.known.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether some mode of `seq` is known to admit no such forces.
    pub(crate) fn known_infeasible(&self, seq: &ContactSequence) -> bool {
        let known = self.lock();
        (seq.modes.iter().enumerate()).any(|(m, r)| known.get(&(m, r.clone())) == Some(&false))
    }

    /// Learns from the first z-update of `seq`: if it had a solution (`solved`), every mode
    /// admits forces; if it was infeasible, the modes not known yet are tested on their own, in
    /// order, up to the first without forces.
    pub(crate) fn learn(
        &self,
        task: &Task,
        layout: &Layout,
        seq: &ContactSequence,
        settings: &AdmmSettings,
        solved: bool,
    ) {
        let d = task.trajectory.timing.mode_steps;
        let steps = layout.steps.len();
        for (m, regions) in seq.modes.iter().enumerate() {
            let key = (m, regions.clone());
            if self.lock().contains_key(&key) {
                continue;
            }
            let verdict = match solved {
                true => Ok(true),
                false => forces_exist(
                    task,
                    layout,
                    (m * d).min(steps)..((m + 1) * d).min(steps),
                    settings,
                ),
            };
            // A numerical failure of the test teaches nothing; after the first mode without
            // forces the others are left to later sequences.
            if let Ok(v) = verdict {
                self.lock().insert(key, v);
                if !v {
                    return;
                }
            }
        }
    }
}
