//! Every simulator backend built (Rapier always, MuJoCo with the `mujoco` feature) on its own:
//! a cube resting on the ground stays put, a finger under impedance control reaches a fixed
//! target in free space, and the same joint angles give the same tip position in the
//! kinematics and in the simulator.

use crate::common;

use dexplan::sim::impedance::{TipReference, torques};
use dexplan::sim::{Backend, Scene, SimSettings, Simulator};
use dexplan::world::{IkSettings, JointAngles};
use nalgebra::{Point3, Vector3};

fn build(backend: Backend, scene: &Scene) -> Box<dyn Simulator> {
    backend.build(scene, &SimSettings::default()).unwrap()
}

/// Holds every finger at `targets` with the impedance controller for `seconds`.
fn hold(sim: &mut dyn Simulator, scene: &Scene, targets: &[Point3<f64>], seconds: f64) {
    let steps = (seconds / sim.dt()).round() as usize;
    let gains = SimSettings::default().impedance;
    for _ in 0..steps {
        let tau: Vec<Vector3<f64>> = scene
            .fingers
            .iter()
            .enumerate()
            .map(|(c, f)| {
                let js = sim.finger(c);
                torques(f, &gains, &js.q, &js.qd, &TipReference::still(targets[c]))
            })
            .collect();
        sim.set_joint_torques(&tau);
        sim.step();
    }
}

fn home(scene: &Scene) -> (Vec<JointAngles>, Vec<Point3<f64>>) {
    let q: Vec<JointAngles> = scene
        .fingers
        .iter()
        .map(|f| f.clamp(&IkSettings::default().default_posture))
        .collect();
    let tips = scene
        .fingers
        .iter()
        .zip(&q)
        .map(|(f, q)| f.tip(q))
        .collect();
    (q, tips)
}

#[test]
fn a_resting_cube_stays_put_for_five_seconds() {
    for backend in Backend::available() {
        resting_cube(backend);
    }
}

fn resting_cube(backend: Backend) {
    let scene = Scene::of(&common::primitive("S").task);
    let mut sim = build(backend, &scene);
    let (q, tips) = home(&scene);
    sim.reset(&scene.start, &q);
    // Let contact settle for 0.1 s, then measure the drift over 5 s.
    hold(sim.as_mut(), &scene, &tips, 0.1);
    let before = sim.object().pose;
    hold(sim.as_mut(), &scene, &tips, 5.0);
    let after = sim.object().pose;
    let drift = (after.translation.vector - before.translation.vector).norm();
    let turn = after.rotation.angle_to(&before.rotation).to_degrees();
    println!(
        "drift {:.3} mm, {turn:.4} deg; resting height {:.4} m",
        drift * 1e3,
        after.translation.vector.z
    );
    assert!(drift <= 1e-3, "drift {drift} m");
    assert!(turn <= 0.1, "turned {turn} deg");
    // Resting on the ground: the centre half a side above it (Rapier's contact skin allowed).
    assert!((after.translation.vector.z - 0.05).abs() < 2e-3);
}

#[test]
fn a_finger_reaches_a_fixed_target_in_free_space() {
    for backend in Backend::available() {
        free_space_target(backend);
    }
}

fn free_space_target(backend: Backend) {
    let scene = Scene::of(&common::primitive("S").task);
    let mut sim = build(backend, &scene);
    let (q, tips) = home(&scene);
    sim.reset(&scene.start, &q);
    // 4 cm out and 3 cm down from home, away from the cube.
    let targets: Vec<Point3<f64>> = tips
        .iter()
        .map(|t| t + Vector3::new(0.0, -0.04 * t.y.signum(), -0.03))
        .collect();
    hold(sim.as_mut(), &scene, &targets, 2.0);
    for (c, f) in scene.fingers.iter().enumerate() {
        let tip = f.tip(&sim.finger(c).q);
        let e = (tip - targets[c]).norm();
        println!("{backend:?} finger {c}: tracking error {:.2} mm", e * 1e3);
        // With exact gravity compensation the only steady error is what P (300 N/m) leaves
        // against unmodelled effects (the multibody's joint-limit and contact softness):
        // 2 mm allows 0.6 N of them.
        assert!(e < 2e-3, "{backend:?} finger {c}: {e} m");
    }
}

#[test]
fn simulator_and_kinematics_agree_on_the_tip() {
    for backend in Backend::available() {
        tips_agree(backend);
    }
}

fn tips_agree(backend: Backend) {
    // The same model file: the simulator's tip body (built from link frames and joint
    // origins) against the kinematics' tip (built from the folded joint chain), at random
    // joint angles, after a step with the joints held still.
    use rand::{Rng, SeedableRng};
    let scene = Scene::of(&common::primitive("S").task);
    let mut sim = build(backend, &scene);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for _ in 0..10 {
        let qs: Vec<JointAngles> = scene
            .fingers
            .iter()
            .map(|_| {
                JointAngles::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-2.5..-0.5),
                )
            })
            .collect();
        sim.reset(&scene.start, &qs);
        for (c, f) in scene.fingers.iter().enumerate() {
            let read = sim.finger(c).q;
            assert!(
                (read - qs[c]).norm() < 1e-5,
                "finger {c}: read back {read} for {}",
                qs[c]
            );
            let e = (sim.tip(c) - f.tip(&qs[c])).norm();
            assert!(e < 1e-3, "finger {c}: tips {e} m apart");
        }
    }
}

#[test]
fn joint_rates_match_differences_of_joint_angles() {
    for backend in Backend::available() {
        let scene = Scene::of(&common::primitive("S").task);
        let mut sim = build(backend, &scene);
        let (q, _) = home(&scene);
        sim.reset(&scene.start, &q);
        // Constant torques set the fingers moving; compare the reported rates with central
        // differences of the reported angles (both are the backend's own state).
        let tau = vec![Vector3::new(0.05, -0.05, 0.03); scene.fingers.len()];
        let mut history = Vec::new();
        for _ in 0..200 {
            sim.set_joint_torques(&tau);
            sim.step();
            history.push((sim.finger(0).q, sim.finger(0).qd));
        }
        let dt = sim.dt();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for k in 1..history.len() - 1 {
            let fd = (history[k + 1].0 - history[k - 1].0) / (2.0 * dt);
            worst = worst.max((fd - history[k].1).norm());
            scale = scale.max(history[k].1.norm());
        }
        println!(
            "{backend:?}: joint rates up to {scale:.3} rad/s, worst mismatch {worst:.4} rad/s"
        );
        // Semi-implicit integrators advance q with the new rate: the central difference
        // matches it to O(Δt·q̈), a few percent of the rate here.
        assert!(scale > 0.1, "{backend:?}: the finger did not move");
        assert!(
            worst < 0.05 * scale + 1e-3,
            "{backend:?}: rates off by {worst}"
        );
    }
}

#[test]
fn backends_agree_on_finger_dynamics() {
    // The same torques (gravity compensation plus 0.01 N·m on joint 3) for 0.2 s: two
    // independent engines integrating the same model must end at the same joint angles,
    // within 5e-3 rad of each other (the joints move about 0.4 rad; measured about 1e-3 rad
    // apart).
    let all = Backend::available();
    if all.len() < 2 {
        return;
    }
    let scene = Scene::of(&common::primitive("S").task);
    let (q0, _) = home(&scene);
    let end: Vec<JointAngles> = all
        .iter()
        .map(|&b| {
            let mut sim = build(b, &scene);
            sim.reset(&scene.start, &q0);
            for _ in 0..200 {
                let tau: Vec<Vector3<f64>> = scene
                    .fingers
                    .iter()
                    .enumerate()
                    .map(|(c, f)| {
                        f.gravity_torque(&sim.finger(c).q, &dexplan::world::GRAVITY)
                            + Vector3::new(0.0, 0.0, 0.01)
                    })
                    .collect();
                sim.set_joint_torques(&tau);
                sim.step();
            }
            sim.finger(0).q
        })
        .collect();
    let moved = (end[0] - q0[0]).norm();
    let apart = (end[0] - end[1]).norm();
    println!("joints moved {moved:.3} rad; backends {apart:.5} rad apart");
    assert!(moved > 0.2);
    assert!(apart < 5e-3, "{all:?} end {apart} rad apart");
}
