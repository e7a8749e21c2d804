//! Self-play data collection: samples consistent with the search rules and its results, and a
//! collection that grows and survives a cut-off write.

use crate::common;

use dexplan::learn::tasks::{SC_ONLY, composite_task};
use dexplan::learn::{CollectSettings, Dataset, collect};
use dexplan::plan::modes::ModeRules;

fn settings(tasks: usize) -> CollectSettings {
    CollectSettings {
        scenario: common::repo(dexplan::learn::tasks::BASE_SCENARIO),
        tasks,
        segments: 1,
        max_segments: 0,
        primitives: Vec::new(),
        budget: 6,
        seed: 7,
        temperature: 0.1,
        model: None,
        paths: false,
    }
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = common::temp_dir("data");
    dir.join(name)
}

#[test]
fn samples_follow_the_rules_and_the_search() {
    let path = temp("rules.jsonl");
    let s = settings(2);
    assert_eq!(collect(&s, &path, 2, true, &mut |_| {}).unwrap(), 2);
    let data = Dataset::load(&path).unwrap();
    assert_eq!(data.tasks.len(), 2);
    for record in &data.tasks {
        let problem =
            composite_task(&s.scenario, SC_ONLY, 1, s.seed + record.index as u64).unwrap();
        let rules = ModeRules::new(&problem.task, problem.reachability());
        assert_eq!(record.steps, 48);
        assert!(record.evaluations <= 6 && !record.samples.is_empty());
        let root = record
            .samples
            .iter()
            .find(|x| x.modes.is_empty())
            .expect("a root sample");
        // The root's reward is the best of the search: positive exactly when it found one.
        assert_eq!(root.positive(), record.feasible > 0);
        for x in &record.samples {
            let chosen: Vec<Vec<usize>> = x
                .modes
                .iter()
                .map(|&m| rules.modes[m as usize].clone())
                .collect();
            let legal: Vec<u8> = rules.legal(&chosen).iter().map(|&a| a as u8).collect();
            assert_eq!(x.legal, legal, "legal actions after {chosen:?}");
            if !x.policy.is_empty() {
                assert_eq!(x.policy.len(), x.legal.len());
                let sum: f32 = x.policy.iter().sum();
                assert!((sum - 1.0).abs() < 1e-5, "policy sums to {sum}");
            }
            assert!((0.0..=1.0).contains(&x.value) && (0.0..=1.0).contains(&x.reward));
            // A state's best reward bounds that of its parent from below.
            if let Some(parent) = record
                .samples
                .iter()
                .find(|p| p.modes.len() + 1 == x.modes.len() && x.modes.starts_with(&p.modes))
            {
                assert!(parent.reward >= x.reward);
            }
        }
    }
}

#[test]
fn a_collection_grows_and_survives_a_cut_off_line() {
    let path = temp("grow.jsonl");
    assert_eq!(
        collect(&settings(1), &path, 1, true, &mut |_| {}).unwrap(),
        1
    );
    let first = Dataset::load(&path).unwrap();
    // A write cut off half way: the loader ignores it, the next collection replaces it.
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"index\":1,\"steps\":48,\"samp");
    std::fs::write(&path, &text).unwrap();
    assert_eq!(Dataset::load(&path).unwrap(), first);
    let mut seen = Vec::new();
    assert_eq!(
        collect(&settings(2), &path, 1, false, &mut |r| seen.push(r.index)).unwrap(),
        1
    );
    assert_eq!(seen, vec![1]);
    let grown = Dataset::load(&path).unwrap();
    assert_eq!(grown.tasks.len(), 2);
    assert_eq!(grown.tasks[0], first.tasks[0]);
    assert_eq!(grown.settings.tasks, 2);
    // Other settings are refused, naming the way out.
    let other = CollectSettings {
        budget: 7,
        ..settings(2)
    };
    let e = collect(&other, &path, 1, false, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("grow.jsonl") && e.contains("--fresh"), "{e}");
    // Test seeds are kept out of training data.
    let test = CollectSettings {
        seed: 999_999,
        ..settings(2)
    };
    let e = collect(&test, &temp("test-seeds.jsonl"), 1, true, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("seed"), "{e}");
}

#[test]
fn a_collection_from_other_scenario_bytes_is_refused_and_a_bad_last_line_is_named() {
    // The same settings (paths included) but the base scenario edited in place.
    let base = temp("base.toml");
    let text = std::fs::read_to_string(common::repo(dexplan::learn::tasks::BASE_SCENARIO)).unwrap();
    std::fs::write(&base, &text).unwrap();
    let s = |tasks| CollectSettings {
        scenario: base.clone(),
        ..settings(tasks)
    };
    let path = temp("edited.jsonl");
    collect(&s(1), &path, 1, true, &mut |_| {}).unwrap();
    std::fs::write(&base, format!("{text}\n# edited\n")).unwrap();
    let e = collect(&s(2), &path, 1, false, &mut |_| panic!("nothing collected"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("edited.jsonl: line 1"), "{e}");
    assert!(e.contains("another version of its scenario file"), "{e}");
    // A complete last line that is not a task is an error, not a write cut off.
    std::fs::write(&base, &text).unwrap();
    let mut data = std::fs::read_to_string(&path).unwrap();
    data.push_str("{\"index\":1}\n");
    std::fs::write(&path, &data).unwrap();
    let e = Dataset::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("edited.jsonl: line 3: a complete line that is not a task"),
        "{e}"
    );
}
