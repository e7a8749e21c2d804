//! A plan file is checked against the scenario before it is executed: every way a real plan
//! can be edited into one that cannot be (forces of 1e308, a zero quaternion, a contact point
//! off its region, a touching finger without a point, two fingers on one region, another mode
//! length, a sequence that disagrees with the steps, another task's motion) is refused with the
//! field (the step's, e.g. `steps[10].fingers[0].force_world`) and the reason; the unedited
//! plan passes.

use crate::common;

use dexplan::plan::plan_file::{ContactPlan, PlanMismatch};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;

fn sliding_plan() -> ContactPlan {
    let problem = common::primitive("S");
    let seq = ContactSequence::parse("3,0 3,0 3,0 3,0 3,0 3,0", 2).unwrap();
    score_sequence(&problem, &seq).unwrap()
}

#[test]
fn the_unedited_plan_passes() {
    let task = common::primitive("S").task;
    sliding_plan().check_matches(&task).unwrap();
}

#[test]
fn every_edit_that_breaks_the_plan_is_refused() {
    let task = common::primitive("S").task;
    type Edit = fn(&mut ContactPlan);
    let edits: [(&str, Edit, &str); 7] = [
        (
            "force",
            |p| p.steps[10].fingers[0].force_world = [1e308, 0.0, 0.0],
            "field `steps[10].fingers[0].force_world`",
        ),
        (
            "quaternion",
            |p| p.steps[10].desired.quaternion_wxyz = [0.0; 4],
            "field `steps[10].desired`: not this scenario's motion",
        ),
        (
            "off region",
            |p| p.steps[10].fingers[0].location_object = Some([0.3, 0.0, 0.0]),
            "field `steps[10].fingers[0].location_object`: [0.3, 0.0, 0.0] m is not on region 3",
        ),
        (
            "no point",
            |p| p.steps[10].fingers[0].location_object = None,
            "field `steps[10].fingers[0].location_object`: missing",
        ),
        (
            "two on one",
            |p| p.sequence[2] = vec![3, 3],
            "field `sequence`: mode 2: two fingers on region 3",
        ),
        (
            "mode length",
            |p| p.mode_steps = 4,
            "`mode_steps`: 6 modes of 4 steps",
        ),
        (
            "disagrees",
            |p| p.sequence[2] = vec![4, 0],
            "field `steps[16].fingers[0].region`: region 3 where the sequence says 4",
        ),
    ];
    for (name, edit, expected) in edits {
        let mut plan = sliding_plan();
        edit(&mut plan);
        let err = plan.check_matches(&task).expect_err(name);
        assert!(err.to_string().contains(expected), "{name}: {err}");
    }
}

#[test]
fn another_tasks_motion_is_refused_where_it_departs() {
    // The same object, regions, step and length, but a rotation instead of a slide.
    let rotating = common::primitive("R").task;
    let err = sliding_plan().check_matches(&rotating).unwrap_err();
    assert!(
        matches!(err, PlanMismatch::Step { .. } | PlanMismatch::Sequence(_)),
        "{err}"
    );
}
