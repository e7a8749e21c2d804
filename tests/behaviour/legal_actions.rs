//! The legal-action rules on tasks where the legal set is known by hand.

use crate::common;

use dexplan::plan::Problem;
use dexplan::plan::modes::{Mode, ModeRules};
use dexplan::scenario::Scenario;

fn rules(problem: &Problem) -> ModeRules {
    ModeRules::new(&problem.task, problem.reachability())
}

fn legal_modes(r: &ModeRules, chosen: &[Mode]) -> Vec<Mode> {
    r.legal(chosen)
        .into_iter()
        .map(|a| r.modes[a].clone())
        .collect()
}

fn contacts(m: &Mode) -> usize {
    m.iter().filter(|&&x| x != 0).count()
}

#[test]
fn a_lifting_mode_needs_both_fingers() {
    let r = rules(&common::primitive("L"));
    for n in 3..6 {
        assert!(r.unsupported[n]);
        let allowed: Vec<&Mode> = (0..r.modes.len())
            .filter(|&a| r.allowed[n][a])
            .map(|a| &r.modes[a])
            .collect();
        assert!(!allowed.is_empty());
        assert!(
            allowed.iter().all(|m| contacts(m) == 2),
            "mode {n}: {allowed:?}"
        );
    }
    // After a pinch on ±y in the static phase, lifting can only keep it.
    let pinch = vec![vec![3, 4]; 3];
    assert_eq!(legal_modes(&r, &pinch), vec![vec![3, 4]]);
}

#[test]
fn a_rotating_mode_refuses_single_contacts() {
    let r = rules(&common::primitive("R"));
    for n in 3..6 {
        assert!(r.rotating[n]);
        for (a, m) in r.modes.iter().enumerate() {
            if contacts(m) < 2 {
                assert!(!r.allowed[n][a], "mode {n} allows {m:?}");
            }
        }
    }
    // One finger on −x through the static phase: no legal way to rotate.
    assert!(legal_modes(&r, &vec![vec![1, 0]; 3]).is_empty());
}

#[test]
fn two_fingers_never_change_at_once_and_contacts_only_make_or_break() {
    let r = rules(&common::primitive("S"));
    assert!(!r.transition_allowed(&vec![1, 2], &vec![0, 0], 1));
    assert!(!r.transition_allowed(&vec![0, 0], &vec![1, 2], 1));
    assert!(
        !r.transition_allowed(&vec![1, 0], &vec![3, 0], 1),
        "slide from −x to −y"
    );
    assert!(r.transition_allowed(&vec![1, 0], &vec![0, 0], 1));
    assert!(r.transition_allowed(&vec![1, 0], &vec![1, 2], 1));
    let after = legal_modes(&r, &[vec![1, 2]]);
    assert!(
        after.iter().all(|m| m == &vec![1, 2] || contacts(m) == 1),
        "{after:?}"
    );
    assert!(after.contains(&vec![1, 0]) && after.contains(&vec![0, 2]));
}

#[test]
fn no_switch_inside_or_into_a_moving_mode() {
    let r = rules(&common::primitive("S"));
    assert!(r.is_static[..3].iter().all(|&s| s));
    assert!(r.is_static[3..].iter().all(|&s| !s));
    // Into the first moving mode and inside the moving phase: only "stay".
    assert_eq!(legal_modes(&r, &vec![vec![3, 0]; 3]), vec![vec![3, 0]]);
    assert_eq!(legal_modes(&r, &vec![vec![3, 0]; 4]), vec![vec![3, 0]]);
    // Between static modes a finger may be added.
    assert!(legal_modes(&r, &vec![vec![3, 0]; 1]).contains(&vec![3, 2]));
}

#[test]
fn an_unreachable_region_never_appears() {
    // Finger 2 based half a metre away reaches nothing; finger 1 reaches −x, −y and +z at
    // the start (see `dexplan inspect`), so the first legal modes are exactly these.
    let text = "[[fingers.base]]\nposition_m = [-0.0506, 0.0, 0.32]\n\
                [[fingers.base]]\nposition_m = [0.6, 0.0, 0.32]\nyaw_deg = 180.0\n\
                [motion]\n[[motion.segment]]\nprimitive = \"S\"\n";
    let problem = Scenario::load(&common::scenario_file("far_finger", text))
        .unwrap()
        .problem;
    let r = rules(&problem);
    let mut first = legal_modes(&r, &[]);
    first.sort();
    assert_eq!(first, vec![vec![0, 0], vec![1, 0], vec![3, 0], vec![5, 0]]);
    for n in 0..r.depth() {
        for (a, m) in r.modes.iter().enumerate() {
            if r.allowed[n][a] {
                assert_eq!(m[1], 0, "mode {n}: finger 2 on {}", m[1]);
            }
        }
    }
}

/// Depth-first search for one complete legal sequence through `legal` (the second method).
fn some_sequence(r: &ModeRules, chosen: &mut Vec<Mode>) -> bool {
    if chosen.len() == r.depth() {
        return true;
    }
    for a in r.legal(chosen) {
        chosen.push(r.modes[a].clone());
        if some_sequence(r, chosen) {
            return true;
        }
        chosen.pop();
    }
    false
}

/// The longest legal prefix a depth-first search through `legal` reaches, each (step, mode)
/// visited once.
fn longest_prefix(r: &ModeRules, chosen: &mut Vec<Mode>, seen: &mut Vec<(usize, Mode)>) -> usize {
    let mut best = chosen.len();
    for a in r.legal(chosen) {
        let key = (chosen.len(), r.modes[a].clone());
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        chosen.push(r.modes[a].clone());
        best = best.max(longest_prefix(r, chosen, seen));
        chosen.pop();
    }
    best
}

#[test]
fn a_task_without_a_complete_sequence_is_recognised() {
    // The primitives have sequences; some long random composites wander out of reach (motion
    // seed 10006 of six segments does).
    let mut seen = [false; 2];
    let tasks = ["S", "SC", "R", "L", "P"]
        .map(common::primitive)
        .into_iter()
        .chain([0, 1, 10006].map(|seed| {
            dexplan::learn::tasks::composite_task(
                &common::repo(dexplan::learn::tasks::BASE_SCENARIO),
                dexplan::learn::tasks::SC_ONLY,
                6,
                seed,
            )
            .unwrap()
        }));
    for problem in tasks {
        let r = rules(&problem);
        let fast = r.has_complete_sequence();
        let name = &problem.task.name;
        assert_eq!(fast, some_sequence(&r, &mut Vec::new()), "{name}");
        // Where there is none, the dead end is the first step the longest legal prefix
        // does not reach.
        let end = r.dead_end();
        assert_eq!(end.is_none(), fast, "{name}");
        if let Some(end) = end {
            let longest = longest_prefix(&r, &mut Vec::new(), &mut Vec::new());
            assert_eq!(end.step, longest, "{name}");
            let why = r.explain(&end, problem.reachability());
            assert!(
                why.starts_with(&format!("planning step {longest}:")),
                "{why}"
            );
        }
        seen[fast as usize] = true;
    }
    assert_eq!(seen, [true, true], "both cases occur");
}

#[test]
fn a_turn_beyond_reach_is_explained() {
    let problem = common::turn_beyond_reach();
    let r = rules(&problem);
    let end = r.dead_end().expect("no complete sequence");
    let why = r.explain(&end, problem.reachability());
    assert!(end.any_allowed, "{why}");
    assert!(!r.is_static[end.step], "{why}");
    assert_eq!(
        end.step,
        longest_prefix(&r, &mut Vec::new(), &mut Vec::new())
    );
    let expected = format!("follows one possible at step {}", end.step - 1);
    assert!(why.contains(&expected), "{why}");
}
