//! `pair-runs` sets a runs file's learned runs against each guide's runs of another, task by
//! task and seed by seed: counts and mean differences as computed here by hand, a line that is
//! not a run named by file and line, and files without a common run (an SC table against a mixed
//! one included) refused.

use crate::common;

use dexplan::commands::CommandError;
use dexplan::commands::tables::{PairRunsCommand, pair_runs};
use std::path::Path;

/// A runs-file line of `table1`.
fn line(model: &str, motion: u64, seed: u64, status: &str, evaluations: usize) -> String {
    let errors = match status {
        "found" => "0.1",
        _ => "null",
    };
    format!(
        r#"{{"segments":2,"steps":96,"model":"{model}","motion_seed":{motion},"ik_s":0.01,"run":{{"constraints":"scenario","task":"SCx2-{motion}","seed":{seed},"status":"{status}","evaluations":{evaluations},"time_s":0.2,"error_cm":{errors},"error_deg":{errors}}}}}"#
    )
}

fn write(path: &Path, lines: &[String]) {
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// `pair-runs` of `new.jsonl` against `base.jsonl` in a fresh folder, with those lines.
fn pairing(name: &str, base: &[String], runs: &[String], out: bool) -> PairRunsCommand {
    let dir = common::temp_dir(name);
    let c = PairRunsCommand {
        runs: dir.join("new.jsonl"),
        base: dir.join("base.jsonl"),
        out: out.then(|| dir.join("pairs.md")),
    };
    write(&c.base, base);
    write(&c.runs, runs);
    c
}

#[test]
fn learned_runs_are_set_against_each_guide_run_by_run() {
    // Base: untrained 1, 3, 50 (out of budget), 2; its learned guide 1, 1, 4, 2.
    let base = [
        line("untrained", 1002000, 0, "found", 1),
        line("trained", 1002000, 0, "found", 1),
        line("untrained", 1002000, 1, "found", 3),
        line("trained", 1002000, 1, "found", 1),
        line("untrained", 1002001, 0, "budget_exhausted", 50),
        line("trained", 1002001, 0, "found", 4),
        line("untrained", 1002001, 1, "found", 2),
        line("trained", 1002001, 1, "found", 2),
    ];
    // New learned runs 1, 2, 6, 2 and one run the base does not have.
    let runs = [
        line("trained", 1002000, 0, "found", 1),
        line("trained", 1002000, 1, "found", 2),
        line("trained", 1002001, 0, "found", 6),
        line("trained", 1002001, 1, "found", 2),
        line("trained", 1002002, 0, "found", 9),
    ];
    let c = pairing("paired-runs", &base, &runs, true);
    let text = pair_runs(&c).unwrap();
    let out = c.out.as_ref().unwrap();
    assert_eq!(std::fs::read_to_string(out).unwrap(), text);
    // Against untrained: differences 0, −1, −44, 0: fewer 2, as many 2, more 0, mean −11.25.
    // Against trained: 0, +1, +2, 0: fewer 0, as many 2, more 2, mean +0.75.
    let section = |guide: &str| {
        let from = text.find(&format!("`{guide}` runs")).unwrap();
        text[from..]
            .lines()
            .find(|l| l.starts_with("| 96 |"))
            .unwrap()
            .to_string()
    };
    let untrained = section("untrained");
    assert!(
        untrained.starts_with("| 96 | 4 | 2 / 2 / 0 | -11.25 |"),
        "{untrained}"
    );
    let trained = section("trained");
    assert!(
        trained.starts_with("| 96 | 4 | 0 / 2 / 2 | +0.75 |"),
        "{trained}"
    );
    // A bootstrap interval of the mean lies within the smallest and largest difference.
    let bounds: Vec<f64> = trained
        .rsplit('[')
        .next()
        .unwrap()
        .trim_end_matches(['|', ' ', ']'])
        .split(", ")
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(bounds[0] >= 0.0 && bounds[1] <= 2.0 && bounds[0] <= 0.75 && 0.75 <= bounds[1]);
}

#[test]
fn a_bad_line_is_named_and_files_without_a_common_run_are_refused() {
    let bad = [
        line("untrained", 1002000, 0, "found", 1),
        "{\"steps\": 96}".into(),
    ];
    let c = pairing(
        "paired-runs-bad",
        &bad,
        &[line("trained", 1002005, 0, "found", 1)],
        false,
    );
    match pair_runs(&c) {
        Err(e @ CommandError::RunsLine { line: 2, .. }) => {
            assert!(e.to_string().contains("base.jsonl:2"), "{e}")
        }
        other => panic!("expected a bad line 2, got {other:?}"),
    }
    write(&c.base, &[line("untrained", 1002000, 0, "found", 1)]);
    assert!(matches!(pair_runs(&c), Err(CommandError::NoPairs { .. })));
    // The same T and seeds of a mixed composite are another task.
    let mixed = line("untrained", 1002005, 0, "found", 1).replace("SCx2", "MIXx2");
    write(&c.base, &[mixed]);
    assert!(matches!(pair_runs(&c), Err(CommandError::NoPairs { .. })));
}
