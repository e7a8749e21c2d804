//! What the runs of one problem know about its modes: per (mode index, regions of the fingers)
//! and test, whether the mode passed it. A mode that failed a test rejects every later sequence
//! through it before any ADMM iteration (searches share most of their modes).

use crate::plan::modes::Mode;
use crate::plan::sequence::ContactSequence;
use std::collections::HashMap;
use std::sync::Mutex;

/// The tests a mode is judged by; each holds whatever the rest of the sequence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum ModeTest {
    /// Forces exist that meet the z-update's constraints ([`super::forces`]).
    Forces,
    /// The regions can give the torque the motion needs closely enough ([`super::relaxation`]).
    Torque,
}

type Key = (ModeTest, usize, Vec<usize>);

/// The first test of mode index `m` with `regions` that `known` holds as failed.
fn failed(known: &HashMap<Key, bool>, m: usize, regions: &[usize]) -> Option<ModeTest> {
    [ModeTest::Forces, ModeTest::Torque]
        .into_iter()
        .find(|&test| known.get(&(test, m, regions.to_vec())) == Some(&false))
}

/// The verdicts of the modes tested so far. Valid for one task, one set of ADMM settings and
/// one angle allowance: whoever changes any makes a new one.
#[derive(Debug, Default)]
pub struct ModeVerdicts {
    known: Mutex<HashMap<Key, bool>>,
}

impl Clone for ModeVerdicts {
    fn clone(&self) -> Self {
        Self {
            known: Mutex::new(self.lock().clone()),
        }
    }
}

impl ModeVerdicts {
    /// The table, usable even if a thread panicked while holding it (it only ever holds
    /// finished verdicts).
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<Key, bool>> {
        self.known.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether some mode of `seq` is known to fail a test.
    pub(crate) fn known_infeasible(&self, seq: &ContactSequence) -> bool {
        self.any_fails(&seq.modes)
    }

    /// Whether some mode of `modes` (the first modes of a sequence, mode k at index k) is
    /// known to fail a test: no sequence that begins so can be feasible.
    pub fn any_fails(&self, modes: &[Mode]) -> bool {
        let known = self.lock();
        modes
            .iter()
            .enumerate()
            .any(|(m, regions)| failed(&known, m, regions).is_some())
    }

    /// Whether mode index `m` with `regions` is known to fail a test: no sequence with it
    /// there can be feasible, whatever its other modes.
    pub fn fails(&self, m: usize, regions: &[usize]) -> bool {
        self.failed_test(m, regions).is_some()
    }

    /// The test mode index `m` with `regions` is known to fail, if any.
    pub(crate) fn failed_test(&self, m: usize, regions: &[usize]) -> Option<ModeTest> {
        failed(&self.lock(), m, regions)
    }

    /// The verdict of `test` on mode `m` with `regions`, if known.
    pub(crate) fn get(&self, test: ModeTest, m: usize, regions: &[usize]) -> Option<bool> {
        self.lock().get(&(test, m, regions.to_vec())).copied()
    }

    /// Records the verdict of `test` on mode `m` with `regions`.
    pub(crate) fn insert(&self, test: ModeTest, m: usize, regions: &[usize], passed: bool) {
        self.lock().insert((test, m, regions.to_vec()), passed);
    }
}
