//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dexplan::plan::Problem;
use dexplan::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Path of a file in the repository.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Loads one of the shipped Table II primitives.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(&repo(&format!("scenarios/primitives/{name}.toml")))
        .expect("shipped scenario loads")
}

/// The planning problem of one of the shipped Table II primitives.
pub fn primitive(name: &str) -> Problem {
    scenario(name).problem
}

/// A fresh, empty temporary folder named after `tag`, of its own for every call: the tests
/// run as threads of one process, so the process id alone does not keep them apart.
pub fn temp_dir(tag: &str) -> PathBuf {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = format!("dexplan-test-{}-{call}-{tag}", std::process::id());
    let dir = std::env::temp_dir().join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `text` to a fresh scenario file in a temporary folder and returns its path.
pub fn scenario_file(tag: &str, text: &str) -> PathBuf {
    let path = temp_dir(tag).join(format!("{tag}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Sliding +y with only finger 2 (based on the +x side), which reaches +x, +y and the top:
/// none of them can push the cube toward +y, so no sequence is feasible.
pub fn hopeless_slide() -> Problem {
    let text = "[[fingers.base]]\nposition_m = [-0.6, 0.0, 0.32]\n\
                [[fingers.base]]\nposition_m = [0.0506, 0.0, 0.32]\nyaw_deg = 180.0\n\
                [motion]\n[[motion.segment]]\nprimitive = \"S\"\n";
    Scenario::load(&scenario_file("hopeless_slide", text))
        .unwrap()
        .problem
}

/// R turned 135° instead of 90°: part way through the turn the regions the fingers hold leave
/// their reach, and a finger may not change regions while the object moves.
pub fn turn_beyond_reach() -> Problem {
    let text = std::fs::read_to_string(repo("scenarios/primitives/R.toml")).unwrap();
    let text = text.replace(
        "primitive = \"R\"",
        "primitive = \"R\"\nrotation_deg = [0, 0, 135]",
    );
    Scenario::load(&scenario_file("turn135", &text))
        .unwrap()
        .problem
}

/// Every complete legal sequence of `problem`, by depth-first enumeration of its rules.
pub fn legal_sequences(problem: &Problem) -> Vec<Vec<dexplan::plan::modes::Mode>> {
    use dexplan::plan::modes::{Mode, ModeRules};
    fn walk(rules: &ModeRules, prefix: &mut Vec<Mode>, out: &mut Vec<Vec<Mode>>) {
        if prefix.len() == rules.depth() {
            out.push(prefix.clone());
            return;
        }
        for a in rules.legal(prefix) {
            prefix.push(rules.modes[a].clone());
            walk(rules, prefix, out);
            prefix.pop();
        }
    }
    let rules = ModeRules::new(&problem.task, problem.reachability());
    let mut all = Vec::new();
    walk(&rules, &mut Vec::new(), &mut all);
    all
}

/// Runs the dexplan binary in the repository root.
pub fn dexplan(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dexplan"))
        .args(args)
        .current_dir(repo(""))
        .output()
        .expect("the dexplan binary runs")
}

/// A model with freshly initialised weights (what training starts from) for `regions` regions
/// and two fingers, goal features normalised by identity statistics.
pub fn fresh_model(regions: usize, seed: u64) -> dexplan::learn::Model {
    use dexplan::learn::features::ActionSpace;
    use dexplan::learn::model::ModelInfo;
    use dexplan::learn::net::{Net, NetKind, Normalization};
    use dexplan::learn::{CollectSettings, DataSummary, FitReport, TrainSettings};
    let training = TrainSettings::default();
    let actions = ActionSpace::new(2, regions).len();
    let net = |kind, s| Net::init(kind, &training.net, actions, s).unwrap();
    let (classifier, policy_value) = (
        net(NetKind::Classifier, seed),
        net(NetKind::PolicyValue, seed + 1),
    );
    dexplan::learn::Model {
        info: ModelInfo {
            fingers: 2,
            regions,
            goal_horizon: 48,
            data: DataSummary {
                files: vec![],
                settings: vec![CollectSettings::default()],
                tasks: 0,
                samples: 0,
                positives: 0,
                validation_tasks: 0,
            },
            classifier: FitReport::default(),
            gate: 0.5,
            policy_value: FitReport::default(),
            normalization: Normalization {
                encoding: Default::default(),
                mean: vec![0.0; 12],
                std: vec![1.0; 12],
            },
            training,
            classifier_labels: None,
        },
        classifier,
        policy_value,
    }
}

/// `tasks` SC composites of `segments` to `max_segments` segments from motion seed `seed`,
/// collected with `budget` evaluations each into `dir`.
pub fn collected(
    dir: &std::path::Path,
    [tasks, segments, max_segments, budget]: [usize; 4],
    seed: u64,
) -> std::path::PathBuf {
    let out = dir.join("held.jsonl");
    let settings = dexplan::learn::CollectSettings {
        scenario: repo(dexplan::learn::tasks::COLLECT_SCENARIO),
        tasks,
        segments,
        max_segments,
        primitives: Vec::new(),
        budget,
        seed,
        temperature: 0.1,
        model: None,
        paths: false,
    };
    let c = dexplan::commands::learning::CollectCommand {
        settings,
        out: out.clone(),
        workers: 1,
        fresh: true,
    };
    dexplan::commands::learning::collect(&c, &mut |_| {}).unwrap();
    out
}
