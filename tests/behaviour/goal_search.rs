//! Goal-only tasks: the motion search finds a motion of primitive segments that the planner
//! and the simulator prove, writes it back as an ordinary scenario that plans the same way,
//! answers "unreachable" with the reason when no composition reaches the goal, skips what an
//! exhausted search already ruled out, and refuses bad goals naming the field and the file.

use crate::common;

use dexplan::plan::mcts::SearchStatus;
use dexplan::plan::policy::Uniform;
use dexplan::plan::stages::plan;
use dexplan::scenario::{GoalTask, Judgement, Loaded, Scenario};
use dexplan::sim::Backend;
use dexplan::suite::run_path;

fn goal(tag: &str, body: &str) -> std::path::PathBuf {
    common::scenario_file(tag, &format!("name = \"{tag}\"\n[motion.goal]\n{body}"))
}

#[test]
fn a_slide_farther_than_one_segment_is_found_simulated_and_written_back() {
    let path = goal("slide16", "offset_m = [0.0, 0.16, 0.0]\n");
    let motion = path.with_extension("motion.toml");
    let out = run_path(
        &path,
        &Uniform,
        Backend::Rapier,
        None,
        Some(&motion),
        &|_| {},
    )
    .unwrap();
    let r = &out.result;
    let search = r
        .motion
        .as_ref()
        .expect("a goal-only task has a motion search");
    let chosen = search.chosen_motion().expect("a motion is found");
    // The shortest composition: two slides of 8 cm (one slide segment reaches 10 cm).
    assert_eq!(chosen.segments, 2, "{}", chosen.motion);
    assert!(
        chosen.motion.starts_with("slide: S [0.0, 8.0, 0.0] cm"),
        "{}",
        chosen.motion
    );
    assert!(r.accepted && r.status == SearchStatus::Found, "{r}");
    let [cm, deg] = r.sim_error.unwrap();
    assert!(cm <= 2.0 && deg <= 10.0, "{r}");
    // The written motion is an ordinary scenario that plans the kept sequence again.
    let Loaded::Motion(again) = Loaded::load(&motion).unwrap() else {
        panic!("the written motion has segments");
    };
    assert_eq!(again.task().trajectory.len(), chosen.steps);
    let replanned = plan(&again.problem, &Uniform, &again.problem.settings().mcts);
    let seq = replanned.plan.unwrap().contact_sequence().to_text();
    assert_eq!(Some(seq), r.sequence);
}

#[test]
fn a_goal_no_composition_of_the_allowed_primitives_reaches_is_unreachable_with_the_reason() {
    let path = goal(
        "notilt",
        "position_m = [0.10, 0.0, 0.05]\nrotation_deg = [0, 90, 0]\nprimitives = [\"S\", \"R\"]\n",
    );
    let out = run_path(&path, &Uniform, Backend::Rapier, None, None, &|_| {}).unwrap();
    let search = out.result.motion.unwrap();
    let why = search.unreachable.expect("unreachable");
    assert!(
        why.contains("only P (pivot)") && why.contains("90.0°"),
        "{why}"
    );
    assert!(search.tried.is_empty() && out.plan.is_none());
    assert_eq!(out.result.status, SearchStatus::NoLegalSequence);
    // Too few segments allowed says how many would be needed.
    let path = goal(
        "far",
        "offset_m = [0.0, 0.45, 0.0]\nprimitives = [\"S\"]\nmax_segments = 3\n",
    );
    let g = GoalTask::load(&path).unwrap().unwrap();
    let why = g.candidates().unwrap_err();
    assert!(
        why.contains("needs 5 segments, more than the 3 allowed"),
        "{why}"
    );
    // A time limit shorter than the shortest motion.
    let path = goal("quick", "rotation_deg = [0, 0, 180]\ntime_limit_s = 5.0\n");
    let why = GoalTask::load(&path)
        .unwrap()
        .unwrap()
        .candidates()
        .unwrap_err();
    assert!(why.contains("longer than time_limit_s = 5"), "{why}");
}

#[test]
fn the_search_stops_at_the_first_accepted_motion_and_skips_what_an_exhausted_search_ruled_out() {
    let path = goal("turn", "rotation_deg = [0, 0, 180]\n");
    let g = GoalTask::load(&path).unwrap().unwrap();
    let candidates = g.candidates().unwrap();
    // Two turns of 90° first, with static phases long enough for both fingers to regrasp
    // ((2·2 + 1)·8 = 40 steps), then with the scenario's 24.
    assert_eq!(candidates[0].composition.segments.len(), 2);
    assert_eq!(
        (candidates[0].static_steps, candidates[1].static_steps),
        (40, 24)
    );
    let judge = |exhausted: bool, accepted: bool| Judgement {
        planned: accepted,
        accepted,
        exhausted,
        evaluations: 3,
        plan_time_s: 0.0,
        score: 0.0,
        outcome: String::new(),
    };
    // Every contact search exhausted: no composition is tried with shorter static phases.
    let (record, kept) = g
        .search(|s: &Scenario| Ok::<_, ()>((s.task().trajectory.len(), judge(true, false))))
        .unwrap();
    assert!(kept.is_none() && record.chosen.is_none());
    assert!(
        record.tried.iter().all(|t| t.static_steps == 40),
        "{record:?}"
    );
    assert_eq!(record.evaluations, 3 * record.tried.len());
    // Three turns of 60° with the regrasp dwell are accepted, everything before exhausted:
    // the search ends there and keeps them.
    let (record, kept) = g
        .search(|s: &Scenario| {
            let t = &s.task().trajectory;
            let ok = t.goals.len() == 3 && t.timing.static_steps == 40;
            Ok::<_, ()>((t.len(), judge(!ok, ok)))
        })
        .unwrap();
    assert_eq!(kept.unwrap().result, 3 * 64);
    let chosen = record.chosen_motion().unwrap();
    assert!(chosen.accepted && chosen.segments == 3 && chosen.static_steps == 40);
    assert_eq!(record.chosen, Some(record.tried.len() - 1));
    assert!(
        record.tried[..record.tried.len() - 1]
            .iter()
            .all(|t| !t.accepted)
    );
}

#[test]
fn bad_goals_are_refused_naming_the_field_and_the_file() {
    let cases = [
        (
            "both",
            "position_m = [0, 0, 0.05]\noffset_m = [0, 0.1, 0]\n",
            "motion.goal.offset_m",
        ),
        ("nan", "offset_m = [0, nan, 0]\n", "motion.goal.offset_m"),
        (
            "spin",
            "rotation_deg = [0, 0, -1e300]\n",
            "motion.goal.rotation_deg",
        ),
        (
            "under",
            "position_m = [0, 0, 0.01]\n",
            "motion.goal.position_m",
        ),
        (
            "none",
            "offset_m = [0, 0.1, 0]\nprimitives = []\n",
            "motion.goal.primitives",
        ),
        (
            "zero",
            "offset_m = [0, 0.1, 0]\nmax_segments = 0\n",
            "motion.goal.max_segments",
        ),
        (
            "motions",
            "offset_m = [0, 0.1, 0]\nmax_motions = 0\n",
            "motion.goal.max_motions",
        ),
        (
            "limit",
            "offset_m = [0, 0.1, 0]\ntime_limit_s = -1\n",
            "motion.goal.time_limit_s",
        ),
        ("unknown", "offset_m = [0, 0.1, 0]\nspeed = 2\n", "speed"),
    ];
    for (tag, body, field) in cases {
        let path = goal(tag, body);
        let err = Loaded::load(&path).expect_err(tag).to_string();
        assert!(err.contains(field), "{tag}: should name `{field}`: {err}");
        assert!(err.contains(&path.display().to_string()), "{tag}: {err}");
    }
    // A goal and a motion together, and a command that needs a motion given only a goal.
    let path = common::scenario_file(
        "goal_and_segments",
        "[motion.goal]\noffset_m = [0, 0.1, 0]\n[[motion.segment]]\nprimitive = \"S\"\n",
    );
    let err = Loaded::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("motion.goal") && err.contains("not both"),
        "{err}"
    );
    let path = goal("only_goal", "offset_m = [0, 0.1, 0]\n");
    let err = Scenario::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("motion.goal") && err.contains("goal-only"),
        "{err}"
    );
}

#[test]
fn a_campaign_over_a_goal_only_base_searches_each_variants_motion_and_runs_it_in_its_world() {
    let base = goal("campaign_base", "offset_m = [0.0, 0.16, 0.0]\n");
    let dir = base.parent().unwrap().to_path_buf();
    let file = dir.join("goal_campaign.toml");
    std::fs::write(
        &file,
        "base = \"campaign_base.toml\"\ncount = 2\nseed = 3\n\
         [task]\nmass_kg = [0.4, 0.6]\ngoal_scale = [0.9, 1.1]\n[world]\nmu_factor = [0.9, 1.1]\n",
    )
    .unwrap();
    let out_dir = dir.join("goal_campaign_out");
    let out = common::dexplan(&[
        "campaign",
        file.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--fresh",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = std::fs::read_to_string(out_dir.join("variants.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for l in &lines {
        let motion = &l["result"]["motion"];
        let tried = motion["tried"]
            .as_array()
            .expect("the motion search is in the line");
        assert!(!tried.is_empty(), "{l}");
        // The goal offset is scaled by the variant's goal_scale: the found slides add up to it.
        let scale = l["params"]["task.goal_scale"].as_f64().unwrap();
        let chosen = &tried[motion["chosen"].as_u64().unwrap() as usize];
        assert!(chosen["planned"].as_bool().unwrap(), "{l}");
        let text = chosen["motion"].as_str().unwrap();
        let per = 16.0 * scale / chosen["segments"].as_f64().unwrap();
        assert!(
            text.contains(&format!("[0.0, {per:.1}, 0.0] cm")),
            "{text} vs {per:.1}"
        );
    }
}

#[test]
fn inspect_lists_the_candidate_motions_and_plan_json_says_why_a_goal_is_unreachable() {
    let path = goal("inspect_turn", "rotation_deg = [0, 0, 180]\n");
    let out = common::dexplan(&["inspect", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("goal only"), "{text}");
    assert!(
        text.contains("1  turn: R [0.0, 0.0, 90.0]°; R [0.0, 0.0, 90.0]° (40)"),
        "{text}"
    );
    let path = goal(
        "plan_unreachable",
        "rotation_deg = [0, 90, 0]\nprimitives = [\"S\", \"SC\"]\n",
    );
    let out = common::dexplan(&["plan", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1), "no plan: exit code 1");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let why = report["motion"]["unreachable"].as_str().unwrap();
    assert!(
        why.contains("only P (pivot)") && why.contains("[S, SC]"),
        "{why}"
    );
    assert!(report["outcome"].is_null());
}
