//! One query of the learned guide (classifier, then policy-value network, on one state) at the
//! depths of T = 96, 192 and 384: the search's plain-loop forward pass (`plain`, and `learned`
//! with the goal features and the gate around it) against the same networks through candle
//! (`candle`, a batch of one), next to the untrained guide. Run with
//! `cargo bench --profile dev --bench guide` (`RAYON_NUM_THREADS=1`, as the `dexplan` command
//! sets, is the speed the search sees).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dexplan::learn::features::{ActionSpace, goal_features};
use dexplan::learn::net::StateView;
use dexplan::learn::{Learned, Model};
use dexplan::plan::policy::{PolicyInput, PolicyValue, Uniform};
use nalgebra::Isometry3;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models/sc_long.json");
    let model = Model::load(&path).expect("the shipped model loads");
    let learned = Learned::new(model.clone(), "trained").expect("the model compiles");
    let space = ActionSpace::new(2, 5);
    let legal: Vec<&Vec<usize>> = space.modes.iter().take(12).collect();
    let legal_indices: Vec<u8> = (0..12).collect();
    let goal = [
        Isometry3::translation(0.01, 0.02, 0.05),
        Isometry3::translation(0.01, 0.03, 0.05),
    ];
    let features = goal_features(&goal);
    let mut group = c.benchmark_group("guide");
    for modes in [12, 24, 48] {
        let chosen = vec![space.modes[8].clone(); modes - 1];
        let input = PolicyInput {
            chosen: &chosen,
            legal: &legal,
            goal,
            depth: modes,
        };
        let indices = vec![8u8; modes - 1];
        let state = StateView {
            modes: &indices,
            goal: &features,
            legal: &legal_indices,
        };
        group.bench_with_input(BenchmarkId::new("learned", modes), &input, |b, i| {
            b.iter(|| learned.guide(i))
        });
        group.bench_with_input(BenchmarkId::new("plain", modes), &state, |b, s| {
            b.iter(|| learned.predict(s))
        });
        group.bench_with_input(BenchmarkId::new("candle", modes), &state, |b, s| {
            b.iter(|| model.predict(s).expect("a forward pass"))
        });
        group.bench_with_input(BenchmarkId::new("untrained", modes), &input, |b, i| {
            b.iter(|| Uniform.guide(i))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
