//! ADMM restarts (`[planner.admm] restarts = 8`) of a sequence that stalls from every start:
//! the learned search's first sequence on the mixed table's task 18 (motion seed 1 004 018,
//! T = 192), evaluated without restarts, with every restart run to its end (probes of 50
//! iterations: the restarts before they raced), and raced (the defaults: probes of 5
//! iterations, three run on), side by side. Each
//! evaluation starts on a problem that has learnt nothing, as a search's first does. Run with
//! `cargo bench --profile dev --bench restarts -- --sample-size 10`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use dexplan::learn::tasks::{BASE_SCENARIO, composite_task};
use dexplan::motion::Primitive;
use dexplan::plan::Problem;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use std::path::Path;

const SEQUENCE: &str = "0,0 1,0 1,4 1,4 1,4 1,4 1,4 0,4 3,4 3,4 3,4 3,4 3,4 3,0 3,5 3,5 3,5 3,5 \
                        3,5 3,5 3,5 3,5 3,5 3,5";

fn bench(c: &mut Criterion) {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join(BASE_SCENARIO);
    let mix = [
        Primitive::S,
        Primitive::SC,
        Primitive::R,
        Primitive::L,
        Primitive::P,
    ];
    let task = composite_task(&base, &mix, 4, 1_004_018).expect("the mixed table's task 18");
    let seq = ContactSequence::parse(SEQUENCE, 2).expect("valid sequence");
    let mut group = c.benchmark_group("restarts_of_a_stalled_sequence");
    for (name, restarts, probe) in [("none", 0, 5), ("run_to_their_end", 8, 50), ("raced", 8, 5)] {
        let mut problem = task.clone();
        let admm = &mut problem.settings_mut().admm;
        admm.restarts = restarts;
        admm.restart_probe_iterations = probe;
        let plan = score_sequence(&problem, &seq).expect("fits the task");
        assert!(!plan.evaluation.feasible, "{name}");
        let cold = || {
            let mut fresh: Problem = problem.clone();
            fresh.settings_mut(); // forgets what the ADMM learnt
            fresh
        };
        let score = |p: Problem| score_sequence(&p, &seq).expect("fits");
        group.bench_function(name, |b| b.iter_batched(cold, score, BatchSize::SmallInput));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
