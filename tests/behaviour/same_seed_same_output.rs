//! Same seed, same output: plan files from separate processes (for each documented search
//! thread count), self-play data collected with one worker or two, and the models trained on
//! each are identical but for wall times; the learning commands and `table1`
//! and `compare` run end to end on small settings and write what they say.

use crate::common;

use dexplan::commands::learning::{CollectCommand, TrainCommand, collect, train};
use dexplan::commands::simulation::{CompareOptions, compare};
use dexplan::commands::tables::{Table1Command, table1_command};
use dexplan::experiment::table1::Table1Settings;
use dexplan::learn::{CollectSettings, TrainSettings};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The JSON of a file (or of each of its lines) with every wall-time field removed: keys ending
/// in `time_s` or `seconds`, and `times`.
fn without_times(text: &str) -> Vec<Value> {
    fn strip(v: &mut Value) {
        match v {
            Value::Object(map) => {
                map.retain(|k, _| !(k.ends_with("time_s") || k == "seconds" || k == "times"));
                map.values_mut().for_each(strip);
            }
            Value::Array(items) => items.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let values: Vec<Value> = match serde_json::from_str::<Value>(text) {
        Ok(v) => vec![v],
        Err(_) => text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
    };
    values
        .into_iter()
        .map(|mut v| {
            strip(&mut v);
            v
        })
        .collect()
}

fn plan_in_a_process(scenario: &str, threads: &str, out: &Path) -> Vec<Value> {
    let run = common::dexplan(&[
        "plan",
        scenario,
        "--threads",
        threads,
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    without_times(&std::fs::read_to_string(out).unwrap())
}

#[test]
fn plan_files_of_separate_processes_are_identical_for_each_thread_count() {
    let dir = common::temp_dir("plans");
    for scenario in [
        "scenarios/primitives/SC.toml",
        "scenarios/primitives/R.toml",
    ] {
        for threads in ["1", "2"] {
            let a = plan_in_a_process(scenario, threads, &dir.join("a.json"));
            let b = plan_in_a_process(scenario, threads, &dir.join("b.json"));
            assert!(a == b, "{scenario} --threads {threads}: plan files differ");
            assert!(a[0]["steps"].as_array().is_some_and(|s| !s.is_empty()));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn collect_settings() -> CollectSettings {
    CollectSettings {
        scenario: common::repo(dexplan::learn::tasks::BASE_SCENARIO),
        tasks: 4,
        segments: 1,
        max_segments: 0,
        primitives: Vec::new(),
        budget: 8,
        seed: 11,
        temperature: 0.1,
        model: None,
        paths: false,
    }
}

#[test]
fn collection_and_training_repeat_exactly_and_the_model_guides_table1() {
    let dir = common::temp_dir("learn");
    let mut files = Vec::new();
    for workers in [1, 2] {
        let out = dir.join(format!("data-{workers}.jsonl"));
        let c = CollectCommand {
            settings: collect_settings(),
            out: out.clone(),
            workers,
            fresh: false,
        };
        let mut seen = 0;
        let report = collect(&c, &mut |p| seen = p.tasks).unwrap();
        assert_eq!((report.new.tasks, report.in_file, seen), (4, 4, 4));
        assert!(report.new.samples > 0);
        assert!(report.to_string().contains("4 tasks collected"), "{report}");
        files.push(out);
    }
    // Two workers append tasks as they finish; a dataset is read back in task order.
    let [one, two] = [&files[0], &files[1]].map(|f| {
        let mut lines = without_times(&std::fs::read_to_string(f).unwrap());
        lines.sort_by_key(|v| v["index"].as_u64());
        lines
    });
    assert!(one == two, "the data of one worker and of two differ");

    let settings = TrainSettings {
        epochs: 3,
        batch: 32,
        ..TrainSettings::default()
    };
    let train_on = |data: &PathBuf, out: PathBuf| {
        let c = TrainCommand {
            data: vec![data.clone()],
            out: out.clone(),
            settings: settings.clone(),
            start: None,
        };
        let mut epochs = 0;
        let report = train(&c, &mut |_| epochs += 1).unwrap();
        assert!(epochs >= 2, "both networks log their epochs");
        assert!(report.to_string().contains("model written to"), "{report}");
        std::fs::read(&out).unwrap()
    };
    let first = train_on(&files[0], dir.join("model-0.json"));
    let again = train_on(&files[0], dir.join("model-again.json"));
    assert!(first == again, "two trainings on one dataset differ");
    let other = train_on(&files[1], dir.join("model-1.json"));
    let without_file_name = |bytes: &[u8]| {
        let mut v: Value = serde_json::from_slice(bytes).unwrap();
        v["info"]["data"]["files"] = Value::Null;
        v
    };
    assert!(
        without_file_name(&first) == without_file_name(&other),
        "models trained on the two datasets differ"
    );

    let table = Table1Command {
        model: dir.join("model-0.json"),
        learned_only: false,
        settings: Table1Settings {
            scenario: common::repo(dexplan::learn::tasks::BASE_SCENARIO),
            segments: vec![1],
            primitives: dexplan::learn::tasks::SC_ONLY.to_vec(),
            tasks: 2,
            first_task: 0,
            budget: 10,
            workers: 1,
            stage_segments: None,
            search_seeds: 1,
            admm_restarts: None,
        },
        out: dir.join("table1.md"),
        command_line: "cargo run -- table1 (test)".into(),
    };
    let written = table1_command(&table, &mut |_| {}).unwrap();
    let md = std::fs::read_to_string(&written.report).unwrap();
    assert!(
        md.contains("Regenerate: `cargo run -- table1 (test)`"),
        "{md}"
    );
    let runs = std::fs::read_to_string(&written.runs).unwrap();
    assert_eq!(runs.lines().count(), 4, "2 tasks × untrained and trained");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_executes_one_plan_on_every_backend_of_the_build() {
    let dir = common::temp_dir("compare");
    let suite = dir.join("suite.toml");
    let s = common::repo("scenarios/primitives/S.toml");
    std::fs::write(&suite, format!("scenarios = [{s:?}]\n")).unwrap();
    let out = dir.join("compare.md");
    let rows = compare(
        &CompareOptions {
            suite,
            out: out.clone(),
            command_line: "test".into(),
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(rows.len(), 1);
    let backends = dexplan::sim::Backend::available();
    assert_eq!(rows[0].runs.len(), backends.len());
    for run in &rows[0].runs {
        assert!(
            run.error.cm.is_finite() && run.error.deg.is_finite(),
            "{run:?}"
        );
    }
    let md = std::fs::read_to_string(&out).unwrap();
    assert!(md.contains("| S |"), "{md}");
    std::fs::remove_dir_all(&dir).ok();
}
