//! Finger kinematics: the Jacobian against finite differences, and IK round trips.

use crate::common;

use dexplan::world::{IkSettings, JointAngles};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_q(rng: &mut impl Rng, limits: [(f64, f64); 3]) -> JointAngles {
    JointAngles::from_fn(|i, _| rng.gen_range(limits[i].0..limits[i].1))
}

#[test]
fn jacobian_matches_central_differences() {
    let task = common::primitive("S").task;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let h = 1e-6;
    for finger in &task.fingers {
        for _ in 0..50 {
            let q = random_q(&mut rng, finger.limits());
            let j = finger.jacobian(&q);
            for c in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[c] += h;
                qm[c] -= h;
                let fd = (finger.tip(&qp) - finger.tip(&qm)) / (2.0 * h);
                // Central differences are exact to O(h²·|p'''|) ≈ 1e-13 here; 1e-8 leaves
                // room for rounding in the difference quotient (≈ 1e-16 / 1e-6).
                assert!(
                    (j.column(c) - fd).norm() < 1e-8,
                    "column {c} at q = {q:?}: {} vs {}",
                    j.column(c),
                    fd
                );
            }
        }
    }
}

#[test]
fn ik_reaches_forward_kinematics_targets_within_a_millimetre() {
    let task = common::primitive("S").task;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let settings = IkSettings {
        tolerance: 1e-3,
        ..IkSettings::default()
    };
    let mut reached = 0;
    let trials = 200;
    for finger in &task.fingers {
        let limits = finger.limits();
        for _ in 0..trials {
            // Reachable targets: FK of random angles in the working range of the finger
            // (joint 3 bent, as every posture the planner asks for is).
            let q = JointAngles::new(
                rng.gen_range(-1.2..1.2),
                rng.gen_range(-1.2..1.2),
                rng.gen_range(-2.8..-0.3),
            );
            let target = finger.tip(&q);
            let sol = finger.ik(&target, None, &settings);
            for (q, (lo, hi)) in sol.q.iter().zip(limits) {
                assert!(*q >= lo && *q <= hi);
            }
            // The reported error is the true distance.
            assert!(((finger.tip(&sol.q) - target).norm() - sol.error).abs() < 1e-12);
            assert!(
                sol.reached,
                "target {target} from q = {q:?}: error {}",
                sol.error
            );
            reached += 1;
        }
    }
    assert_eq!(reached, 2 * trials);
}

#[test]
fn gravity_torque_is_the_gradient_of_potential_energy() {
    // Holding torque τ = ∂V/∂q with V = −Σ m gᵀ c(q); check by central differences of V
    // computed from the link frames alone.
    let task = common::primitive("S").task;
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let potential = |f: &dexplan::world::Finger, q: &JointAngles| -> f64 {
        f.link_frames(q)
            .iter()
            .zip(&f.model.links)
            .map(|(frame, link)| {
                -link.mass * g.dot(&(frame * nalgebra::Point3::from(link.com)).coords)
            })
            .sum()
    };
    let h = 1e-6;
    for finger in &task.fingers {
        for _ in 0..20 {
            let q = random_q(&mut rng, finger.limits());
            let tau = finger.gravity_torque(&q, &g);
            for i in 0..3 {
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                let fd = (potential(finger, &qp) - potential(finger, &qm)) / (2.0 * h);
                // V ≈ 0.1 J; rounding in the quotient ≈ 1e-16·0.1/1e-6 = 1e-11.
                assert!((tau[i] - fd).abs() < 1e-8, "joint {i}: {} vs {fd}", tau[i]);
            }
        }
    }
}

#[test]
fn link_frames_end_at_the_tip() {
    let task = common::primitive("S").task;
    let f = &task.fingers[0];
    let q = JointAngles::new(0.3, 0.8, -1.9);
    let frames = f.link_frames(&q);
    assert_eq!(frames.len(), f.model.links.len());
    let tip = frames.last().unwrap().translation.vector;
    assert!((tip - f.tip(&q).coords).norm() < 1e-12);
}
