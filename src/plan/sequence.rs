//! Contact sequences: for every mode, the region each finger touches (0 = free), parsed from
//! the `--sequence` text and checked against a task.

use crate::task::Task;
use serde::{Deserialize, Serialize};

/// Why a contact sequence cannot be used with a task.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SequenceError {
    /// The text is not pairs of region numbers.
    #[error(
        "mode {mode}: `{text}` is not {fingers} region numbers separated by commas (e.g. `0,3`)"
    )]
    Syntax {
        /// Mode index (0-based).
        mode: usize,
        /// The offending piece of text.
        text: String,
        /// Fingers expected per mode.
        fingers: usize,
    },
    /// Not one entry per mode.
    #[error("the sequence has {got} modes, the task has {expected} (T / d)")]
    WrongLength {
        /// Modes of the task.
        expected: usize,
        /// Modes given.
        got: usize,
    },
    /// A region number the task does not have.
    #[error("mode {mode}, finger {finger}: region {region} does not exist (0 = free, 1..={max})")]
    UnknownRegion {
        /// Mode index.
        mode: usize,
        /// Finger (1-based).
        finger: usize,
        /// The region number given.
        region: usize,
        /// Largest region number.
        max: usize,
    },
    /// Two fingers on one region.
    #[error("mode {mode}: two fingers on region {region} (a region holds at most one finger)")]
    SharedRegion {
        /// Mode index.
        mode: usize,
        /// The region.
        region: usize,
    },
}

/// For every mode n, the region of each finger: `modes[n][c]`, 0 when finger c is free.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ContactSequence {
    /// One entry per mode, one region number per finger.
    pub modes: Vec<Vec<usize>>,
}

impl ContactSequence {
    /// Parses `"a,b c,d …"`: one comma-separated group per mode, groups separated by spaces
    /// or semicolons, one region number per finger.
    pub fn parse(text: &str, fingers: usize) -> Result<Self, SequenceError> {
        let modes = text
            .split(|c: char| c.is_whitespace() || c == ';')
            .filter(|s| !s.is_empty())
            .enumerate()
            .map(|(mode, group)| {
                let regions: Result<Vec<usize>, _> = group
                    .split(',')
                    .map(|x| x.trim().parse::<usize>())
                    .collect();
                match regions {
                    Ok(r) if r.len() == fingers => Ok(r),
                    _ => Err(SequenceError::Syntax {
                        mode,
                        text: group.to_string(),
                        fingers,
                    }),
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { modes })
    }

    /// The text form accepted by [`ContactSequence::parse`].
    pub fn to_text(&self) -> String {
        self.modes
            .iter()
            .map(|m| {
                m.iter()
                    .map(|r| r.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// Checks the sequence against a task: one mode per d steps, known regions, at most one
    /// finger per region.
    pub fn check(&self, task: &Task) -> Result<(), SequenceError> {
        let expected = task.trajectory.modes();
        if self.modes.len() != expected {
            return Err(SequenceError::WrongLength {
                expected,
                got: self.modes.len(),
            });
        }
        let max = task.regions.len();
        for (mode, m) in self.modes.iter().enumerate() {
            if m.len() != task.fingers.len() {
                return Err(SequenceError::Syntax {
                    mode,
                    text: format!("{m:?}"),
                    fingers: task.fingers.len(),
                });
            }
            for (c, &region) in m.iter().enumerate() {
                if region > max {
                    return Err(SequenceError::UnknownRegion {
                        mode,
                        finger: c + 1,
                        region,
                        max,
                    });
                }
                if region != 0 && m[..c].contains(&region) {
                    return Err(SequenceError::SharedRegion { mode, region });
                }
            }
        }
        Ok(())
    }

    /// Region of finger `c` at step `t` with `d` steps per mode.
    pub fn region_at(&self, c: usize, t: usize, d: usize) -> usize {
        self.modes[t / d][c]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_round_trip() {
        let s = ContactSequence::parse("0,0 1,2;1,2  3,0", 2).unwrap();
        assert_eq!(
            s.modes,
            vec![vec![0, 0], vec![1, 2], vec![1, 2], vec![3, 0]]
        );
        assert_eq!(ContactSequence::parse(&s.to_text(), 2).unwrap(), s);
    }

    #[test]
    fn syntax_errors_name_the_mode() {
        let e = ContactSequence::parse("0,0 1", 2).unwrap_err();
        assert!(matches!(e, SequenceError::Syntax { mode: 1, .. }), "{e}");
        assert!(ContactSequence::parse("0,x", 2).is_err());
    }
}
