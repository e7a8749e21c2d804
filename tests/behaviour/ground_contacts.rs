//! Environment contacts along the primitives: pivot edge kept on the ground with 2 contacts,
//! none once lifted, 4 sliding contacts while sliding.

use crate::common;

#[test]
fn pivoting_keeps_its_edge_on_the_ground_with_two_contacts() {
    let task = common::primitive("P").task;
    let edge: Vec<usize> = task
        .object
        .vertices()
        .iter()
        .enumerate()
        .filter(|(_, v)| v.x > 0.0 && v.z < 0.0)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(edge.len(), 2);
    for (t, s) in task.trajectory.steps.iter().enumerate() {
        for &i in &edge {
            let z = (s.pose * task.object.vertices()[i]).z;
            assert!(z.abs() < 1e-9, "step {t}: edge vertex {i} at z = {z}");
        }
        if (24..47).contains(&t) {
            let c = &task.ground_contacts[t];
            assert_eq!(c.len(), 2, "step {t}");
            assert!(
                c.iter()
                    .all(|c| edge.contains(&c.vertex) && c.sliding.is_none())
            );
        }
    }
}

#[test]
fn lifting_has_no_ground_contact_once_it_leaves() {
    let task = common::primitive("L").task;
    for t in 0..24 {
        assert_eq!(task.ground_contacts[t].len(), 4, "step {t}");
    }
    for t in 24..48 {
        assert!(task.ground_contacts[t].is_empty(), "step {t}");
    }
}

#[test]
fn sliding_has_four_sliding_contacts_while_moving() {
    let task = common::primitive("S").task;
    for t in 24..47 {
        let c = &task.ground_contacts[t];
        assert_eq!(c.len(), 4, "step {t}");
        for contact in c {
            let dir = contact.sliding.expect("slides");
            assert!((dir - nalgebra::Vector3::y()).norm() < 1e-12);
        }
    }
    for t in 0..24 {
        assert!(task.ground_contacts[t].iter().all(|c| c.sliding.is_none()));
    }
}

#[test]
fn rotating_slides_each_vertex_along_its_own_circle() {
    let task = common::primitive("R").task;
    for t in 24..47 {
        for c in &task.ground_contacts[t] {
            let dir = c.sliding.expect("slides");
            // Tangent of a circle about the vertical through the centre: ⊥ to the lever.
            assert!(dir.dot(&c.lever).abs() < 1e-12);
            assert!(dir.z.abs() < 1e-15);
        }
    }
}
