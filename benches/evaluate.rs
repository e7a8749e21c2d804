//! One evaluation (ADMM + integration + plan) of a feasible and of a failing sequence at
//! T = 48, 96, 192 and 384 (k segments back to back): sliding with the −y face pushed
//! throughout (feasible) and rotating in place with one finger on +x and the other on the top
//! (the torque cannot be balanced: the torque test rejects it after one iteration), and the
//! failing one again without the torque test (the ADMM runs on until it stalls), side by side.
//! Each evaluation starts cold, on a problem that has learnt nothing (no kept modes or steps),
//! as the first one of a search does. Cost should grow linearly in T. Run with
//! `cargo bench --profile dev --bench evaluate`.

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use dexplan::plan::Problem;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Scenario;

/// The task of `segments` segments of `primitive`.
fn composite(primitive: &str, segments: usize) -> Problem {
    let dir = std::env::temp_dir().join(format!("dexplan-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{primitive}{segments}.toml"));
    let text = format!(
        "name = \"{primitive} x{segments}\"\n[motion]\n{}",
        format!("[[motion.segment]]\nprimitive = \"{primitive}\"\n").repeat(segments)
    );
    std::fs::write(&path, text).unwrap();
    let problem = Scenario::load(&path).unwrap().problem;
    std::fs::remove_dir_all(&dir).ok();
    problem
}

fn bench(c: &mut Criterion) {
    for (name, primitive, mode, feasible, torque_test) in [
        ("evaluate_feasible", "S", "3,0", true, true),
        ("evaluate_failing", "R", "1,5", false, true),
        (
            "evaluate_failing_without_torque_test",
            "R",
            "1,5",
            false,
            false,
        ),
    ] {
        let mut group = c.benchmark_group(name);
        for segments in [1, 2, 4, 8] {
            let mut problem = composite(primitive, segments);
            problem.settings_mut().admm.torque_test = torque_test;
            let modes = vec![mode; problem.task.trajectory.modes()].join(" ");
            let seq = ContactSequence::parse(&modes, 2).expect("valid sequence");
            let plan = score_sequence(&problem, &seq).expect("fits the task");
            assert_eq!(plan.evaluation.feasible, feasible, "{name} T{segments}");
            group.bench_with_input(
                BenchmarkId::new("T", problem.task.trajectory.len()),
                &(problem, seq),
                |b, (problem, seq)| {
                    let cold = || {
                        let mut fresh = problem.clone();
                        fresh.settings_mut(); // forgets what the ADMM learnt
                        fresh
                    };
                    let score = |p: Problem| score_sequence(&p, seq).expect("fits");
                    b.iter_batched(cold, score, BatchSize::SmallInput)
                },
            );
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
