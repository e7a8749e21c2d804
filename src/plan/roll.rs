//! Rolling fingertips: where a sticking tip touches the object as its finger follows the
//! plan, and the finger forces that keep each step's torque with the contacts there.
//!
//! A finger of three joints cannot choose its tip's orientation: as it follows the object,
//! its last link turns against the face, and a tip sphere of radius r that does not slip
//! rolls. Its centre, and with it the contact point, moves over the face by r·(θ × n) for a
//! turn θ of the link relative to the object (n the face's outward normal; a turn about n
//! spins the tip in place). Tracked as if the tip stayed put, a 67° turn in place rolled both
//! tips 12 mm over their faces, at a friction share well inside the cone; the normal forces,
//! now off the line through the centre, turned the object back, and it ended 9° short.
//! After the ADMM, each block of constant region of a feasible plan is rolled step by step
//! (IK of the tip at the rolled point, warm-started, gives the link's orientation) and the
//! rolls are written to the plan file (`roll_object`), centred on the ADMM's location; the
//! executor tracks the rolled points and, where two fingers touch, adds the internal pair of
//! forces that restores the torque the plan's forces had at the planned points
//! ([`restore_torque`]). The ADMM, its verdicts, the plan's locations, forces and score are
//! untouched.

use crate::plan::plan_file::PlanStep;
use crate::task::Task;
use crate::world::{IkSettings, JointAngles};
use nalgebra::{Point3, UnitQuaternion, Vector3};

/// Records in every touching finger's `roll_object` how far its contact rolls from its planned
/// location along its blocks of constant region (see the module docs and [`roll_finger`]).
pub fn roll_contacts(task: &Task, steps: &mut [PlanStep], ik: &IkSettings) {
    for c in 0..task.fingers.len() {
        roll_finger(task, steps, c, ik);
    }
}

/// One touching finger at a step: its planned and rolled contact points about the object's
/// centre (the same frame for all) and its force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RolledContact {
    /// Planned point, relative to the object's centre [m].
    pub planned: Vector3<f64>,
    /// Rolled point, same frame [m].
    pub rolled: Vector3<f64>,
    /// Force on the object [N].
    pub force: Vector3<f64>,
}

/// Adds the least internal pair of forces ±Δ to the two contacts with the longest chord so that
/// the contacts' torque at their rolled points is what it was at the planned points, but for
/// its part along the chord (which no pair can give): with chord a = p_i − p_j at the rolled
/// points and lost torque τ = Σ (rolled − planned) × f, Δ = a × τ / |a|² on i and −Δ on j.
/// The net force is unchanged. Fewer than two contacts are left as they are.
pub fn restore_torque(contacts: &mut [RolledContact]) {
    let lost: Vector3<f64> = contacts
        .iter()
        .map(|c| (c.rolled - c.planned).cross(&c.force))
        .sum();
    let mut best: Option<(usize, usize, Vector3<f64>)> = None;
    for i in 0..contacts.len() {
        for j in i + 1..contacts.len() {
            let chord = contacts[i].rolled - contacts[j].rolled;
            if best.is_none_or(|(_, _, b)| chord.norm() > b.norm()) {
                best = Some((i, j, chord));
            }
        }
    }
    let Some((i, j, chord)) = best else { return };
    if chord.norm_squared() < 1e-12 {
        return;
    }
    let pair = chord.cross(&lost) / chord.norm_squared();
    contacts[i].force += pair;
    contacts[j].force -= pair;
}

/// Rolls finger c's locations: along each block of steps on one region, the roll so far is
/// added to the planned location, IK of the tip there gives the last link's orientation, and
/// the turn since the previous step adds r·(θ × n) (steps where IK does not reach add
/// nothing). Each block's rolls are then centred on the planned location, weighted by the
/// finger's force: the tip starts ahead of it by as much as it ends behind, so the lever
/// arms the ADMM chose are kept on average, not only at the block's start.
fn roll_finger(task: &Task, steps: &mut [PlanStep], c: usize, ik: &IkSettings) {
    let finger = &task.fingers[c];
    let r = finger.tip_radius;
    let mut q: Option<JointAngles> = None;
    // Blocks of (step, roll) on one region.
    let mut blocks: Vec<Vec<(usize, Vector3<f64>)>> = Vec::new();
    // The current block's region, its roll so far and the link's orientation relative to
    // the object at the last step IK reached.
    let mut current: Option<(usize, Vector3<f64>, Option<UnitQuaternion<f64>>)> = None;
    for (t, step) in steps.iter().enumerate() {
        let f = &step.fingers[c];
        let (Some(region), Some(loc)) = (task.region(f.region), f.location_object) else {
            current = None;
            continue;
        };
        let (mut roll, mut previous) = match current {
            Some((id, roll, previous)) if id == f.region => (roll, previous),
            _ => {
                blocks.push(Vec::new());
                (Vector3::zeros(), None)
            }
        };
        let pose = &task.trajectory.steps[t].pose;
        let tip = pose * (Point3::from(loc) + roll + region.normal * r);
        let sol = finger.ik(&tip, q.as_ref(), ik);
        if sol.reached {
            q = Some(sol.q);
            let frames = finger.link_frames(&sol.q);
            let link = frames.last().expect("a finger has links").rotation;
            let relative = pose.rotation.inverse() * link;
            if let Some(p) = previous {
                roll += (relative * p.inverse()).scaled_axis().cross(&region.normal) * r;
            }
            previous = Some(relative);
        }
        blocks.last_mut().expect("pushed above").push((t, roll));
        current = Some((f.region, roll, previous));
    }
    for block in blocks {
        let weight = |t: usize| Vector3::from(steps[t].fingers[c].force_world).norm();
        let total: f64 = block.iter().map(|&(t, _)| weight(t)).sum();
        let centre = match total > 0.0 {
            true => {
                block
                    .iter()
                    .map(|&(t, d)| d * weight(t))
                    .sum::<Vector3<f64>>()
                    / total
            }
            false => block.iter().map(|&(_, d)| d).sum::<Vector3<f64>>() / block.len() as f64,
        };
        for (t, roll) in block {
            steps[t].fingers[c].roll_object = Some((roll - centre).into());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn torque(contacts: &[RolledContact], rolled: bool) -> Vector3<f64> {
        contacts
            .iter()
            .map(|c| match rolled {
                true => c.rolled.cross(&c.force),
                false => c.planned.cross(&c.force),
            })
            .sum()
    }

    #[test]
    fn the_pair_restores_the_torque_across_the_chord_and_keeps_the_force() {
        // Fingers on ±x of a 10 cm cube turning it about z, rolled 12 mm against the turn
        // and 2 mm up: the normal forces, now off centre, lose 2·0.012·6 = 0.144 N·m about z.
        let mut contacts = [
            RolledContact {
                planned: Vector3::new(-0.05, 0.0, 0.0),
                rolled: Vector3::new(-0.05, 0.012, 0.002),
                force: Vector3::new(6.0, -2.3, 0.5),
            },
            RolledContact {
                planned: Vector3::new(0.05, 0.0, 0.0),
                rolled: Vector3::new(0.05, -0.012, 0.002),
                force: Vector3::new(-6.0, 2.3, 0.5),
            },
        ];
        let (force, before) = (
            contacts.iter().map(|c| c.force).sum::<Vector3<f64>>(),
            torque(&contacts, false),
        );
        let lost = torque(&contacts, true) - before;
        assert!((lost.z + 0.144).abs() < 0.01, "{lost}");
        restore_torque(&mut contacts);
        let after = torque(&contacts, true);
        let chord = (contacts[0].rolled - contacts[1].rolled).normalize();
        let off = after - before;
        assert!((off - chord * off.dot(&chord)).norm() < 1e-12, "{off}");
        let sum: Vector3<f64> = contacts.iter().map(|c| c.force).sum();
        assert!((sum - force).norm() < 1e-12);
        // The lost torque is across the chord (about z), so the least pair gives it all:
        // |Δ| = |τ| / |chord| = 0.144 N·m / 0.1028 m = 1.40 N.
        let chord_length = (contacts[0].rolled - contacts[1].rolled).norm();
        let pair = contacts[0].force - Vector3::new(6.0, -2.3, 0.5);
        assert!(
            (pair.norm() - lost.norm() / chord_length).abs() < 1e-12,
            "{pair}"
        );
    }

    #[test]
    fn a_lone_contact_is_left_as_it_is() {
        let mut one = [RolledContact {
            planned: Vector3::new(0.0, -0.05, 0.0),
            rolled: Vector3::new(0.004, -0.05, 0.0),
            force: Vector3::new(0.0, 3.0, 0.0),
        }];
        let before = one;
        restore_torque(&mut one);
        assert_eq!(one, before);
    }
}
