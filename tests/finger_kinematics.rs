//! Finger kinematics: the Jacobian against finite differences, and IK round trips.

mod common;

use dexplan::world::{IkSettings, JointAngles};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_q(rng: &mut impl Rng, limits: [(f64, f64); 3]) -> JointAngles {
    JointAngles::from_fn(|i, _| rng.gen_range(limits[i].0..limits[i].1))
}

#[test]
fn jacobian_matches_central_differences() {
    let task = common::primitive("S");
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
    let task = common::primitive("S");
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
