//! Suite resume: every task ends up in `results.jsonl` exactly once, whatever interrupted the
//! run (a task without a plan, a torn last line, a SIGKILL part way); an earlier result made
//! from other inputs (scenario content, guiding model) is refused, not reused.

use crate::common;

use dexplan::commands::suite::{SuiteCommand, suite};
use dexplan::sim::Backend;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Copies shipped primitives into `dir` and writes a suite file listing the copies.
fn suite_of_copies(dir: &Path, names: &[&str]) -> PathBuf {
    let copies: Vec<String> = names
        .iter()
        .map(|n| {
            let copy = dir.join(format!("{n}.toml"));
            let shipped = common::repo(&format!("scenarios/primitives/{n}.toml"));
            std::fs::copy(shipped, &copy).unwrap();
            format!("{copy:?}")
        })
        .collect();
    let path = dir.join("suite.toml");
    std::fs::write(&path, format!("scenarios = [{}]\n", copies.join(", "))).unwrap();
    path
}

fn command(suite: PathBuf, out: PathBuf) -> SuiteCommand {
    SuiteCommand {
        suite,
        threads: 1,
        out,
        backend: Backend::Rapier,
        record: false,
        fresh: false,
        bless: None,
        model: None,
        command_line: "test".into(),
    }
}

fn tasks_in(results: &Path) -> Vec<String> {
    std::fs::read_to_string(results)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["task"].to_string())
        .collect()
}

#[test]
fn a_suite_resumes_exactly_after_a_task_without_a_plan_and_a_torn_line() {
    // A task with no plan stored NaN errors as `null`, which did not read back: it was run
    // and appended again on every resume. A torn last line swallowed the next result.
    let dir = common::temp_dir("torn");
    let unreachable = dir.join("unreachable.toml");
    std::fs::write(
        &unreachable,
        "[[fingers.base]]\nposition_m = [-0.0506, 0.0, 1.3]\n\
         [[fingers.base]]\nposition_m = [0.0506, 0.0, 1.3]\nyaw_deg = 180.0\n\
         [motion]\n[[motion.segment]]\nprimitive = \"L\"\n",
    )
    .unwrap();
    let suite_path = dir.join("suite.toml");
    let s = common::repo("scenarios/primitives/S.toml");
    std::fs::write(
        &suite_path,
        format!("scenarios = [{:?}, {:?}]\n", unreachable, s),
    )
    .unwrap();
    let command = command(suite_path, dir.join("out"));
    let first = suite(&command, &mut |_| {}).unwrap();
    assert_eq!(first.results[0].plan_error, None);
    assert_eq!(first.results[0].sim_error, None);
    let results = dir.join("out/results.jsonl");
    let mut text = std::fs::read_to_string(&results).unwrap();
    assert_eq!(text.lines().count(), 2);
    text.push_str("{\"task\":\"S\",\"scen");
    std::fs::write(&results, &text).unwrap();
    for torn in [true, false] {
        let mut events = Vec::new();
        let again = suite(&command, &mut |e| events.push(format!("{e:?}"))).unwrap();
        let expected = if torn { 3 } else { 2 };
        assert_eq!(events.len(), expected, "{events:?}");
        assert_eq!(events[0].starts_with("TornLine"), torn, "{events:?}");
        let resumed = events.iter().filter(|e| e.starts_with("Resumed")).count();
        assert_eq!(resumed, 2, "{events:?}");
        assert_eq!(again.results, first.results);
        let lines = std::fs::read_to_string(&results).unwrap();
        assert_eq!(lines.lines().count(), 2, "{lines}");
        assert!(lines.ends_with('\n'));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_result_made_from_other_inputs_is_refused_and_fresh_starts_again() {
    let dir = common::temp_dir("stale");
    let suite_path = suite_of_copies(&dir, &["S"]);
    let out = dir.join("out");
    let mut c = command(suite_path, out.clone());
    suite(&c, &mut |_| {}).unwrap();
    let results = out.join("results.jsonl");
    let before = std::fs::read_to_string(&results).unwrap();

    // The scenario's content changes (not its path): its result no longer applies.
    let scenario = dir.join("S.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(&scenario, format!("{text}\n[sim]\naccept_cm = 1.5\n")).unwrap();
    let err = suite(&c, &mut |_| panic!("nothing runs"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("results.jsonl: line 1: task `S`"), "{err}");
    assert!(
        err.contains("another version of its scenario file"),
        "{err}"
    );
    assert!(err.contains("--fresh"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&results).unwrap(),
        before,
        "nothing lost"
    );

    // Back to the original content: resumed as before.
    std::fs::write(&scenario, &text).unwrap();
    let mut resumed = 0;
    suite(&c, &mut |e| {
        resumed += format!("{e:?}").starts_with("Resumed") as usize
    })
    .unwrap();
    assert_eq!(resumed, 1);

    // A guiding model the earlier run did not have.
    let model = dir.join("model.json");
    common::fresh_model(regions_of(&scenario), 3)
        .save(&model)
        .unwrap();
    c.model = Some(model);
    let err = suite(&c, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("the untrained search (no model)"), "{err}");

    // --fresh: the old results are gone and the task is run again, once.
    c.model = None;
    c.fresh = true;
    let mut done = 0;
    suite(&c, &mut |e| {
        done += format!("{e:?}").starts_with("Done") as usize
    })
    .unwrap();
    assert_eq!(done, 1);
    assert_eq!(tasks_in(&results).len(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

/// The regions of a scenario.
fn regions_of(scenario: &Path) -> usize {
    dexplan::scenario::Scenario::load(scenario)
        .unwrap()
        .task()
        .regions
        .len()
}

#[test]
fn a_suite_killed_part_way_resumes_with_every_task_once_and_none_recomputed() {
    let dir = common::temp_dir("kill");
    let suite_path = suite_of_copies(&dir, &["S", "L", "R", "P"]);
    let out = dir.join("out");
    let results = out.join("results.jsonl");
    let run = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_dexplan"))
            .args(["suite", "--threads", "1", "--out"])
            .arg(&out)
            .arg(&suite_path)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut child = run();
    let started = Instant::now();
    let finished_lines = || {
        std::fs::read_to_string(&results)
            .map(|t| t.matches('\n').count())
            .unwrap_or(0)
    };
    while finished_lines() == 0 {
        assert!(child.try_wait().unwrap().is_none(), "the suite ended early");
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no result in 5 min"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let at_kill = std::fs::read_to_string(&results).unwrap();
    let complete = &at_kill[..at_kill.rfind('\n').unwrap() + 1];
    let kept = complete.lines().count();
    assert!(kept < 4, "killed before the end");

    let output = run().wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert_eq!(stdout.matches("(resumed from").count(), kept, "{stdout}");
    let after = std::fs::read_to_string(&results).unwrap();
    assert!(
        after.starts_with(complete),
        "finished results kept as they were"
    );
    let mut tasks = tasks_in(&results);
    tasks.sort();
    assert_eq!(tasks, ["\"L\"", "\"P\"", "\"R\"", "\"S\""], "{after}");
    std::fs::remove_dir_all(&dir).ok();
}
