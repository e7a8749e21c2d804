//! A search that ends without a plan says why: the planning step no legal sequence gets past
//! and the rule or per-mode test that stops it there, or how the evaluated sequences failed.
//! Checked against what the task asks, computed here from its wrenches and ground contacts.

use crate::common;

use dexplan::plan::mcts::{MctsSettings, SearchStatus};
use dexplan::plan::modes::ModeRules;
use dexplan::plan::policy::Uniform;
use dexplan::plan::stages::plan;
use dexplan::scenario::Scenario;

/// Lifting a 2 kg cube with μ = 0.6 and a force bound of `max_force` N on each component: the
/// scenario file and its problem.
fn heavy_lift(max_force: f64) -> (std::path::PathBuf, dexplan::plan::Problem) {
    let text = format!(
        "[object]\nsize_m = [0.1, 0.1, 0.1]\nmass_kg = 2.0\nmu = 0.6\n\
         [planner.admm]\nmax_force = {max_force}\n\
         [motion]\n[[motion.segment]]\nprimitive = \"L\"\n"
    );
    let path = common::scenario_file(&format!("heavy_lift_{max_force}"), &text);
    let problem = Scenario::load(&path).unwrap().problem;
    (path, problem)
}

#[test]
fn a_lift_beyond_the_force_bound_names_the_force_test_where_the_object_leaves_the_ground() {
    let (path, problem) = heavy_lift(10.0);
    let task = &problem.task;
    let admm = &problem.settings().admm;
    // Two fingers can hold the cube up by friction alone once it is off the ground: at most
    // μ(1 − margin)·f_n each, with f_n at most the bound, while it needs m(g + a) ≥ m·g.
    let mu = task.object.mu * (1.0 - admm.friction_margin);
    let most_up = 2.0 * mu * admm.max_force;
    let weight = task.object.mass * 9.81;
    assert!(most_up < weight, "{most_up} N against {weight} N");
    let outcome = plan(&problem, &Uniform, &MctsSettings::default());
    assert_eq!(outcome.status, SearchStatus::NoLegalSequence);
    assert_eq!(outcome.evaluations, 0);
    let why = outcome.why.expect("a search without a plan says why");
    let traj = &task.trajectory;
    let lifted = (0..traj.modes())
        .find(|&n| {
            task.ground_contacts[traj.mode_range(n)]
                .iter()
                .any(Vec::is_empty)
        })
        .expect("a lift leaves the ground");
    assert!(
        why.starts_with(&format!("planning step {lifted} ")),
        "{why}"
    );
    assert!(why.contains("off the ground"), "{why}");
    assert!(why.contains("fail the force test"), "{why}");
    assert!(why.contains("max_force"), "{why}");
    // `plan` prints it.
    let out = common::dexplan(&["plan", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(&format!("  why: {why}")), "{text}");
    // With four times the bound the fingers can hold it, and the force test no longer stops
    // the search there.
    let (_, strong) = heavy_lift(40.0);
    assert!(2.0 * mu * 40.0 > weight * 1.05);
    let outcome = plan(&strong, &Uniform, &MctsSettings::default());
    if let Some(why) = &outcome.why {
        assert!(!why.contains("fail the force test"), "{why}");
    }
}

#[test]
fn a_dead_end_of_the_rules_is_explained_by_the_rules() {
    let problem = common::turn_beyond_reach();
    let rules = ModeRules::new(&problem.task, problem.reachability());
    let end = rules.dead_end().expect("no complete sequence");
    let outcome = plan(&problem, &Uniform, &MctsSettings::default());
    assert_eq!(outcome.status, SearchStatus::NoLegalSequence);
    let why = outcome.why.expect("a search without a plan says why");
    assert_eq!(why, rules.explain(&end, problem.reachability()));
    assert!(
        why.contains(&format!("possible at step {}", end.step - 1)),
        "{why}"
    );
    assert!(why.contains("no finger may change its region"), "{why}");
}

#[test]
fn a_search_out_of_budget_reports_its_evaluations_and_a_found_plan_nothing() {
    // With the per-mode tests the search proves the hopeless slide infeasible without an
    // evaluation; without them it has to evaluate sequences, two here.
    let problem = common::hopeless_slide();
    let settings = MctsSettings {
        budget: 2,
        test_modes_ahead: false,
        prune_failed_modes: false,
        ..MctsSettings::default()
    };
    let outcome = plan(&problem, &Uniform, &settings);
    assert_eq!(outcome.status, SearchStatus::BudgetExhausted);
    let why = outcome.why.expect("a search without a plan says why");
    assert!(
        why.starts_with("2 sequences evaluated, none feasible"),
        "{why}"
    );
    assert!(why.contains("a larger --budget"), "{why}");
    let proved = plan(&problem, &Uniform, &MctsSettings::default());
    assert_eq!(proved.status, SearchStatus::NoLegalSequence);
    let why = proved.why.expect("a search without a plan says why");
    assert!(why.contains("fail the force test"), "{why}");
    let found = plan(&common::primitive("S"), &Uniform, &MctsSettings::default());
    assert_eq!(found.status, SearchStatus::Found);
    assert_eq!(found.why, None);
}

#[test]
fn a_suite_keeps_the_why_of_each_task_without_a_plan() {
    let out = common::temp_dir("why_suite");
    let suite = common::repo("scenarios/infeasible/suite.toml");
    let run = common::dexplan(&[
        "suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{run:?}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let results = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    for task in ["heavy_lift", "out_of_reach"] {
        let line = (results.lines())
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .find(|v| v["task"] == task)
            .expect("a line per task");
        let why = line["why"].as_str().expect("the line says why");
        assert!(why.starts_with("planning step "), "{why}");
        assert!(summary.contains(&format!("- {task}: {why}")), "{summary}");
    }
}

#[test]
fn a_campaign_report_says_why_its_variants_have_no_plan() {
    // Two variants of the heavy lift, heavier still: no plan for either, each with its why.
    let dir = common::temp_dir("why_campaign");
    let base = common::repo("scenarios/infeasible/heavy_lift.toml");
    let file = dir.join("heavy.toml");
    std::fs::write(
        &file,
        format!("base = {base:?}\ncount = 2\nseed = 3\n[task]\nmass_kg = [2.0, 3.0]\n"),
    )
    .unwrap();
    let out = dir.join("out");
    let run = common::dexplan(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{run:?}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for variant in 0..2 {
        let line = format!("- variant {variant}: planning step 3 ");
        assert!(report.contains(&line), "{report}");
    }
    assert!(report.contains("fail the force test"), "{report}");
}
