//! The exact test that rejects a sequence before any ADMM iteration: every mode must admit
//! forces that satisfy the z-update's constraints (force balance, friction cones, force
//! bounds, ground floors). These constraints do not depend on the contact locations, the duals
//! or ρ, so a mode without such forces makes the first z-update infeasible whatever the rest
//! of the sequence is. The answer depends only on the mode's index and its regions, and it is
//! learnt at no extra cost where a first z-update succeeds (every mode of that sequence admits
//! forces) and by testing each mode alone where one fails; it is kept in the problem's
//! [`ModeVerdicts`] for every later sequence through that mode.

use super::AdmmSettings;
use super::layout::Layout;
use super::verdicts::{ModeTest, ModeVerdicts};
use super::zstep::forces_exist;
use crate::plan::sequence::ContactSequence;
use crate::task::Task;

/// Learns from the first z-update of `seq`: if it had a solution (`solved`), every mode
/// admits forces; if it was infeasible, the modes not known yet are tested on their own, in
/// order, up to the first without forces.
pub(crate) fn learn(
    verdicts: &ModeVerdicts,
    task: &Task,
    layout: &Layout,
    seq: &ContactSequence,
    settings: &AdmmSettings,
    solved: bool,
) {
    for (m, regions) in seq.modes.iter().enumerate() {
        if verdicts.get(ModeTest::Forces, m, regions).is_some() {
            continue;
        }
        let verdict = match solved {
            true => Ok(true),
            false => forces_exist(task, layout, mode_steps(task, layout, m), settings),
        };
        // A numerical failure of the test teaches nothing; after the first mode without
        // forces the others are left to later sequences.
        if let Ok(v) = verdict {
            verdicts.insert(ModeTest::Forces, m, regions, v);
            if !v {
                return;
            }
        }
    }
}

/// The steps of mode `m`.
pub(crate) fn mode_steps(task: &Task, layout: &Layout, m: usize) -> std::ops::Range<usize> {
    let d = task.trajectory.timing.mode_steps;
    let steps = layout.steps.len();
    (m * d).min(steps)..((m + 1) * d).min(steps)
}
