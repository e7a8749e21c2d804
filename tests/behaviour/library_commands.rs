//! The commands as library functions: `evaluate` (one sequence and a file of them), `execute`,
//! `suite` and `table3` called from Rust with typed options, their files written and read back,
//! and a suite resumed.

use crate::common;

use dexplan::commands::planning::{
    EvaluateManyOptions, EvaluateOptions, PlanOutputs, evaluate, evaluate_many,
};
use dexplan::commands::simulation::{ExecuteOptions, execute};
use dexplan::commands::suite::{SuiteCommand, suite};
use dexplan::commands::tables::{Table3Command, Table3Event, table3_command};
use dexplan::plan::plan_file::ContactPlan;
use dexplan::sim::Backend;
use dexplan::suite::SuiteEvent;
use std::path::PathBuf;

/// A suite file in `dir` listing shipped primitives.
fn suite_file(dir: &std::path::Path, names: &[&str]) -> PathBuf {
    let list: Vec<String> = names
        .iter()
        .map(|n| {
            format!(
                "{:?}",
                common::repo(&format!("scenarios/primitives/{n}.toml"))
            )
        })
        .collect();
    let path = dir.join("suite.toml");
    std::fs::write(&path, format!("scenarios = [{}]\n", list.join(", "))).unwrap();
    path
}

#[test]
fn an_evaluated_plan_file_reads_back_and_executes() {
    let dir = common::temp_dir("evaluate");
    let plan_file = dir.join("plan.json");
    let scenario = common::repo("scenarios/primitives/S.toml");
    let report = evaluate(&EvaluateOptions {
        scenario: scenario.clone(),
        sequence: "3,0 3,0 3,0 3,0 3,0 3,0".into(),
        outputs: PlanOutputs {
            plan: Some(plan_file.clone()),
            record: None,
        },
    })
    .unwrap();
    assert!(report.plan.evaluation.feasible);
    assert_eq!(ContactPlan::load(&plan_file).unwrap(), report.plan);
    let text = report.to_string();
    assert!(text.starts_with("S: 3,0 3,0"), "{text}");
    assert!(text.contains("plan written to"), "{text}");
    let run = execute(&ExecuteOptions {
        scenario,
        plan: plan_file,
        backend: Backend::Rapier,
        record: None,
    })
    .unwrap();
    // The same final error as the execution's own pose error, in the printed units.
    let e = &run.execution;
    assert!((e.error_cm - e.final_error.cm()).abs() < 1e-12);
    assert!(run.to_string().contains("executed on"), "{run}");
}

#[test]
fn a_file_of_sequences_is_scored_in_order_and_a_bad_line_is_named() {
    let dir = common::temp_dir("many");
    let scenario = common::repo("scenarios/primitives/R.toml");
    let texts = ["1,4 1,0 1,5 1,5 1,5 1,5", "3,4 3,0 3,5 3,5 3,5 3,5"];
    let file = dir.join("sequences.txt");
    std::fs::write(
        &file,
        format!("# R\n{}\n\n{}  # the plan\n", texts[0], texts[1]),
    )
    .unwrap();
    let options = EvaluateManyOptions {
        scenario: scenario.clone(),
        sequences: file.clone(),
    };
    let mut seen = 0;
    let results = evaluate_many(&options, &mut |_| seen += 1).unwrap();
    assert_eq!((results.len(), seen), (2, 2));
    // Each as `evaluate` scores it alone (a second path: its own process state).
    for (text, r) in texts.iter().zip(&results) {
        let alone = evaluate(&EvaluateOptions {
            scenario: scenario.clone(),
            sequence: text.to_string(),
            outputs: PlanOutputs::default(),
        })
        .unwrap();
        assert_eq!(r.sequence.to_text(), *text);
        assert_eq!(r.reward, alone.plan.evaluation.reward);
        assert_eq!(r.admm_status, alone.plan.evaluation.admm_status);
        assert_eq!(r.admm_iterations, alone.plan.evaluation.admm_iterations);
    }
    std::fs::write(&file, format!("{}\n1,4 1,0\n", texts[0])).unwrap();
    let err = evaluate_many(&options, &mut |_| panic!("nothing scored")).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("sequences.txt:2:"), "{message}");
    assert!(message.contains("2 modes"), "{message}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_suite_writes_its_results_and_resumes_them() {
    let dir = common::temp_dir("suite");
    let command = SuiteCommand {
        suite: suite_file(&dir, &["S", "L"]),
        threads: 2,
        out: dir.join("out"),
        backend: Backend::Rapier,
        record: false,
        fresh: false,
        bless: Some(dir.join("baseline.json")),
        model: None,
        command_line: "test".into(),
    };
    let mut done = Vec::new();
    let first = suite(&command, &mut |e| {
        if let SuiteEvent::Done(r) = e {
            done.push(r.task.clone())
        }
    })
    .unwrap();
    done.sort();
    assert_eq!(done, ["L", "S"]);
    assert_eq!(first.failures, 0);
    let names: Vec<&str> = first.results.iter().map(|r| r.task.as_str()).collect();
    assert_eq!(names, ["S", "L"], "results come back in suite order");
    let lines = std::fs::read_to_string(dir.join("out/results.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2);
    for file in [
        "summary.md",
        "pose_error.png",
        "evaluations.png",
        "time.png",
    ] {
        assert!(dir.join("out").join(file).is_file(), "{file}");
    }
    assert!(dir.join("baseline.json").is_file());
    let temporaries = std::fs::read_dir(dir.join("out"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .count();
    assert_eq!(temporaries, 0, "plots and summary renamed into place");
    // Again: both are read back, none is planned again.
    let mut resumed = 0;
    let second = suite(&command, &mut |e| {
        assert!(matches!(e, SuiteEvent::Resumed(_)), "{e:?}");
        resumed += 1;
    })
    .unwrap();
    assert_eq!(resumed, 2);
    assert_eq!(second.results, first.results);
}

#[test]
fn table3_writes_a_row_per_task_and_setting() {
    let dir = common::temp_dir("table3");
    let command = Table3Command {
        suite: suite_file(&dir, &["R"]),
        seeds: 1,
        out: dir.join("table3.md"),
        command_line: "cargo run -- table3 (test)".into(),
    };
    let mut tasks = 0;
    let files = table3_command(&command, &mut |e| {
        tasks += matches!(e, Table3Event::Task(..)) as usize;
    })
    .unwrap();
    assert_eq!(tasks, 2, "one task under each constraint setting");
    let md = std::fs::read_to_string(&files.report).unwrap();
    assert_eq!(md.matches("\n| R | 1/1 |").count(), 2, "{md}");
    assert!(md.contains("Regenerate: `cargo run -- table3 (test)`"));
    let runs = std::fs::read_to_string(&files.runs).unwrap();
    assert_eq!(runs.lines().count(), 2);
}
