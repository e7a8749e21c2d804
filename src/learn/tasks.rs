//! The tasks learning trains and is tested on: random SC composites (paper IV-D) built from a
//! base scenario whose number of segments and goal seed are replaced.

use crate::motion::Primitive;
use crate::plan::Problem;
use crate::scenario::{RandomMotionSpec, ScenarioError, ScenarioFile};
use std::path::Path;

/// The base scenario of learning, relative to the repository root.
pub const BASE_SCENARIO: &str = "scenarios/learning/sc_composite.toml";

/// The base scenario of self-play collection: the learning one with an ADMM that gives up on a
/// stalled sequence sooner, because the training-mode search spends most of its budget on
/// sequences that fail.
pub const COLLECT_SCENARIO: &str = "scenarios/learning/sc_collect.toml";

/// Seeds of test tasks start here; collection refuses seeds from here on, so no test task is
/// ever in the training data.
pub const TEST_SEED_BASE: u64 = 1_000_000;

/// The planning problem of `base` with its motion replaced by `segments` random SC segments
/// drawn with `seed` (T = 48 · segments with the default timing), named `SCx{segments}-{seed}`.
pub fn composite_task(base: &Path, segments: usize, seed: u64) -> Result<Problem, ScenarioError> {
    let mut file = ScenarioFile::read(base)?;
    file.name = Some(format!("SCx{segments}-{seed}"));
    file.motion.segment.clear();
    file.motion.random = Some(RandomMotionSpec {
        primitive: Primitive::SC,
        count: segments,
        seed,
    });
    Ok(file.into_scenario(base)?.problem)
}
