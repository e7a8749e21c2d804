//! The tasks learning trains and is tested on: random composites (paper IV-D: of SC; here also
//! of any mix of primitives) built from a base scenario whose segments and goal seed are
//! replaced.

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

/// The primitives of the paper's composites (Table I, the shipped model's data).
pub const SC_ONLY: &[Primitive] = &[Primitive::SC];

/// The name of a composite of `segments` segments drawn from `mix` with `seed`: `SCx4-7` for
/// one primitive (SC), `MIXx4-7` for a mixed composite.
pub fn composite_name(mix: &[Primitive], segments: usize, seed: u64) -> String {
    match mix {
        [one] => format!("{one:?}x{segments}-{seed}"),
        _ => format!("MIXx{segments}-{seed}"),
    }
}

/// The planning problem of `base` with its motion replaced by `segments` random segments,
/// each of a primitive of `mix` (one: all of it), drawn with `seed` (T = 48 · segments with
/// the default timing), named by [`composite_name`].
pub fn composite_task(
    base: &Path,
    mix: &[Primitive],
    segments: usize,
    seed: u64,
) -> Result<Problem, ScenarioError> {
    let mut file = ScenarioFile::read(base)?;
    file.name = Some(composite_name(mix, segments, seed));
    file.motion.segment.clear();
    let (primitive, primitives) = match mix {
        [one] => (Some(*one), Vec::new()),
        _ => (None, mix.to_vec()),
    };
    file.motion.random = Some(RandomMotionSpec {
        primitive,
        primitives,
        count: segments,
        seed,
    });
    Ok(file.into_scenario(base)?.problem)
}
