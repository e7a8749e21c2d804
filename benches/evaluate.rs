//! One evaluation (ADMM + integration + plan) of the sliding task with a feasible sequence,
//! at T = 48, 96 and 192 (k sliding segments back to back, the −y face pushed throughout).
//! Run with `cargo bench --bench evaluate`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dexplan::plan::Problem;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Scenario;

fn sliding_task(segments: usize) -> Problem {
    let dir = std::env::temp_dir().join(format!("dexplan-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("S{segments}.toml"));
    let text = format!(
        "name = \"S x{segments}\"\n[motion]\n{}",
        "[[motion.segment]]\nprimitive = \"S\"\n".repeat(segments)
    );
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path).unwrap().problem
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("evaluate_sliding");
    for segments in [1, 2, 4] {
        let task = sliding_task(segments);
        let seq = ContactSequence::parse(&vec!["3,0"; task.task.trajectory.modes()].join(" "), 2)
            .expect("valid sequence");
        let plan = score_sequence(&task, &seq).expect("fits the task");
        assert!(
            plan.evaluation.feasible,
            "the benchmark sequence must be feasible"
        );
        group.bench_with_input(
            BenchmarkId::new("T", task.task.trajectory.len()),
            &(task, seq),
            |b, (task, seq)| b.iter(|| score_sequence(task, seq).expect("fits")),
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
