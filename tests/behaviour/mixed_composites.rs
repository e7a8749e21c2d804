//! Mixed random composites (`[motion.random] primitives = [...]`): every primitive is drawn,
//! no motion goes through the ground, a list of one is the single primitive, and the learning
//! tasks and their collection read them.

use crate::common;
use dexplan::learn::tasks::{BASE_SCENARIO, composite_task};
use dexplan::learn::{CollectSettings, collect};
use dexplan::motion::Primitive;
use dexplan::scenario::Scenario;
use std::collections::BTreeSet;

const ALL: &str = "[\"S\", \"SC\", \"R\", \"L\", \"P\"]";

fn random(tag: &str, fields: &str) -> Result<Scenario, String> {
    let text = format!("[motion]\nrandom = {{ {fields} }}\n");
    Scenario::load(&common::scenario_file(tag, &text)).map_err(|e| e.to_string())
}

#[test]
fn mixed_composites_draw_every_primitive_and_never_go_through_the_ground() {
    let mut drawn = BTreeSet::new();
    for seed in 0..12 {
        let fields = format!("primitives = {ALL}, count = 8, seed = {seed}");
        let task = random(&format!("mix{seed}"), &fields).unwrap().problem.task;
        assert_eq!(task.trajectory.len(), 8 * 48);
        assert_eq!(task.goals.len(), 8);
        drawn.extend(task.goals.iter().map(|g| format!("{:?}", g.primitive)));
        // Independently of the planner's own check: every vertex of the box at every step.
        for (k, s) in task.trajectory.steps.iter().enumerate() {
            for v in task.object.vertices() {
                let z = (s.pose * v).z;
                assert!(
                    z >= task.ground.height - 1e-6,
                    "seed {seed}, step {k}: a vertex at z = {z}"
                );
            }
        }
    }
    assert_eq!(drawn.len(), 5, "{drawn:?}");
}

#[test]
fn a_list_of_one_primitive_is_that_primitive() {
    let one = random("one", "primitive = \"SC\", count = 3, seed = 5").unwrap();
    let list = random("list", "primitives = [\"SC\"], count = 3, seed = 5").unwrap();
    assert_eq!(
        one.task().trajectory.steps,
        list.task().trajectory.steps,
        "the same goals from the same seed"
    );
}

#[test]
fn the_primitive_fields_are_checked() {
    let both = random(
        "both",
        "primitive = \"S\", primitives = [\"S\"], count = 2, seed = 1",
    );
    assert!(both.unwrap_err().contains("motion.random.primitives"));
    let neither = random("neither", "count = 2, seed = 1");
    assert!(neither.unwrap_err().contains("motion.random.primitive"));
    let unknown = random("unknown", "primitives = [\"Q\"], count = 2, seed = 1");
    assert!(unknown.unwrap_err().contains("primitives"));
}

#[test]
fn a_collection_of_mixed_composites_follows_its_curriculum_of_lengths() {
    let settings = CollectSettings {
        scenario: common::repo(BASE_SCENARIO),
        tasks: 3,
        segments: 1,
        max_segments: 2,
        primitives: vec![Primitive::S, Primitive::L, Primitive::R],
        budget: 3,
        seed: 21,
        temperature: 0.1,
        model: None,
        paths: false,
    };
    let dir = common::temp_dir("mixed-collect");
    let out = dir.join("mixed.jsonl");
    let mut steps = Vec::new();
    collect(&settings, &out, 1, true, &mut |r| {
        steps.push((r.index, r.steps))
    })
    .unwrap();
    steps.sort();
    assert_eq!(steps, vec![(0, 48), (1, 96), (2, 48)]);
    // Each task is the mixed composite of its seed and length.
    let task = composite_task(&settings.scenario, &settings.primitives, 2, 22).unwrap();
    assert_eq!(task.task.name, "MIXx2-22");
    assert_eq!(task.task.trajectory.len(), 96);
    std::fs::remove_dir_all(&dir).ok();
}
