//! The contact optimisation on hand-picked feasible sequences of the five Table II primitives,
//! checked from the plan file's raw numbers by independent computations: force and torque
//! balance, friction cones, locations in their regions, sticking, and a re-integration.

use crate::common;

use dexplan::plan::admm::AdmmStatus;
use dexplan::plan::plan_file::ContactPlan;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Sequences chosen by hand: push −y to slide +y; push −y off-centre and hold +x to turn while
/// sliding; hold ±x to rotate; pinch ±y to lift; push −x and hold +y to pivot about the +x
/// edge (with the default 1 N floor on every ground normal force a lone push on −x cannot
/// balance the pivot's torque: that sequence stalls).
const HAND: [(&str, &str); 5] = [
    ("S", "3,0 3,0 3,0 3,0 3,0 3,0"),
    ("SC", "3,0 3,2 3,2 3,2 3,2 3,2"),
    ("R", "1,2 1,2 1,2 1,2 1,2 1,2"),
    ("L", "3,4 3,4 3,4 3,4 3,4 3,4"),
    ("P", "1,4 1,4 1,4 1,4 1,4 1,4"),
];

fn v(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::from(*a)
}

fn rot(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Worst violation of the friction cones, recomputed from the plan's numbers alone:
/// fingers ‖f_t‖ ≤ μ f_n with f_n = −f·n; sticking ground ‖f_xy‖ ≤ μₑ f_z; sliding ground
/// f_xy = −μₑ f_z v̂_t with v_t the desired tangential velocity of the contact point.
fn cone_violation(plan: &ContactPlan) -> f64 {
    let mut worst: f64 = 0.0;
    for step in &plan.steps {
        let r = rot(&step.desired.quaternion_wxyz);
        for f in step.fingers.iter().filter(|f| f.region != 0) {
            let region = &plan.regions[f.region - 1];
            let n = r * v(&region.normal);
            let force = v(&f.force_world);
            let fn_ = -force.dot(&n);
            let ft = (force + n * fn_).norm();
            worst = worst.max(ft - plan.object.mu * fn_).max(-fn_);
        }
        for g in &step.ground {
            let f = v(&g.force_world);
            let fxy = Vector3::new(f.x, f.y, 0.0);
            if g.sliding {
                let lever = v(&g.point_world) - v(&step.desired.position);
                let vel =
                    v(&step.desired.velocity) + v(&step.desired.angular_velocity).cross(&lever);
                let vt = Vector3::new(vel.x, vel.y, 0.0).normalize();
                worst = worst.max((fxy + vt * plan.object.mu_ground * f.z).norm());
            } else {
                worst = worst.max(fxy.norm() - plan.object.mu_ground * f.z);
            }
            worst = worst.max(-f.z);
        }
    }
    worst
}

/// Largest imbalance against the desired wrench over the steps of a plan.
struct Imbalance {
    /// max_t ‖Σf − f_des‖ [N].
    force: f64,
    /// max_t ‖Σr × f − τ_des‖ [N·m].
    torque: f64,
}

/// The imbalance recomputed from the plan: f_des = m(a − g), τ_des = I_w α + ω × I_w ω with
/// I_w = R I Rᵀ.
fn balance(plan: &ContactPlan) -> Imbalance {
    let m = plan.object.mass;
    let inertia = Matrix3::from_fn(|i, j| plan.object.inertia[i][j]);
    let g = v(&plan.object.gravity);
    let (mut fmax, mut tmax): (f64, f64) = (0.0, 0.0);
    for step in &plan.steps {
        let d = &step.desired;
        let r = rot(&d.quaternion_wxyz).to_rotation_matrix();
        let iw = r.matrix() * inertia * r.matrix().transpose();
        let w = v(&d.angular_velocity);
        let f_des = (v(&d.acceleration) - g) * m;
        let t_des = iw * v(&d.angular_acceleration) + w.cross(&(iw * w));
        let (mut f, mut t) = (Vector3::zeros(), Vector3::zeros());
        for finger in step.fingers.iter().filter(|f| f.region != 0) {
            let p = v(&finger.location_world.unwrap()) - v(&d.position);
            f += v(&finger.force_world);
            t += p.cross(&v(&finger.force_world));
        }
        for c in &step.ground {
            let p = v(&c.point_world) - v(&d.position);
            f += v(&c.force_world);
            t += p.cross(&v(&c.force_world));
        }
        fmax = fmax.max((f - f_des).norm());
        tmax = tmax.max((t - t_des).norm());
    }
    Imbalance {
        force: fmax,
        torque: tmax,
    }
}

#[test]
fn hand_picked_sequences_are_feasible_and_physically_consistent() {
    // Both with the default early stop at the first feasible iterate and run to convergence
    // of the locations too.
    for (name, text, stop_when_feasible) in HAND
        .iter()
        .flat_map(|&(n, t)| [(n, t, true), (n, t, false)])
    {
        let mut task = common::primitive(name);
        task.settings_mut().admm.stop_when_feasible = stop_when_feasible;
        let seq = ContactSequence::parse(text, 2).unwrap();
        let plan = score_sequence(&task, &seq).unwrap();
        let e = &plan.evaluation;
        println!(
            "{name} (stop when feasible: {stop_when_feasible}): {:?} in {} iterations, D = {:.5} ({:.3} cm, {:.3} deg), {:.1} ms",
            e.admm_status,
            e.admm_iterations,
            e.distance,
            e.error_cm,
            e.error_deg,
            e.wall_time_s * 1e3
        );
        if stop_when_feasible {
            assert!(
                matches!(e.admm_status, AdmmStatus::Converged | AdmmStatus::Feasible),
                "{name}: {:?}",
                e.admm_status
            );
        } else {
            assert_eq!(e.admm_status, AdmmStatus::Converged, "{name}");
        }
        let imbalance = balance(&plan);
        let (fres, tres) = (imbalance.force, imbalance.torque);
        assert!(fres <= 1e-6, "{name}: force residual {fres}");
        assert!(tres <= 1e-6, "{name}: torque residual {tres}");
        // Clarabel's feasibility tolerance is 1e-8 (relative); 1e-6 N is far below any force
        // that matters and far above rounding.
        let cone = cone_violation(&plan);
        assert!(cone <= 1e-6, "{name}: cone violated by {cone} N");
        // Locations on their regions, and constant while a finger stays on one region.
        for (t, step) in plan.steps.iter().enumerate() {
            for (c, f) in step.fingers.iter().enumerate() {
                if f.region == 0 {
                    assert!(f.location_object.is_none());
                    assert_eq!(f.force_world, [0.0; 3], "{name}: free finger pushes");
                    continue;
                }
                let region = &plan.regions[f.region - 1];
                let p = v(&f.location_object.unwrap()) - v(&region.center);
                assert!(
                    p.dot(&v(&region.normal)).abs() < 1e-12,
                    "{name}: off the face"
                );
                for k in 0..2 {
                    let u = p.dot(&v(&region.tangents[k]));
                    assert!(
                        u.abs() <= region.half_size[k] + 1e-12,
                        "{name}: outside region"
                    );
                }
                if t > 0 && plan.steps[t - 1].fingers[c].region == f.region {
                    assert_eq!(
                        plan.steps[t - 1].fingers[c].location_object,
                        f.location_object,
                        "{name}: finger {c} slid at step {t}"
                    );
                }
            }
        }
        assert!(e.feasible && e.reward > 0.0, "{name}");
        // The remaining D is the integration scheme's own (see tests/behaviour/desired_wrench.rs).
        assert!(e.distance <= 0.005, "{name}: D = {}", e.distance);
    }
}

#[test]
fn re_integrating_the_plan_gives_its_final_pose() {
    // An independent semi-implicit Euler on the plan's forces and levers (the wrench of each
    // step is fixed by the solution at the desired pose, SPEC §3).
    let task = common::primitive("P");
    let seq = ContactSequence::parse(HAND[4].1, 2).unwrap();
    let plan = score_sequence(&task, &seq).unwrap();
    let m = plan.object.mass;
    let inertia = Matrix3::from_fn(|i, j| plan.object.inertia[i][j]);
    let first = &plan.steps[0].desired;
    let (mut p, mut r) = (v(&first.position), rot(&first.quaternion_wxyz));
    let (mut vel, mut w) = (Vector3::zeros(), Vector3::<f64>::zeros());
    for step in &plan.steps[..plan.steps.len() - 1] {
        let (mut f, mut t) = (Vector3::zeros(), Vector3::zeros());
        let centre = v(&step.desired.position);
        for c in step.fingers.iter().filter(|f| f.region != 0) {
            let lever = v(&c.location_world.unwrap()) - centre;
            f += v(&c.force_world);
            t += lever.cross(&v(&c.force_world));
        }
        for g in &step.ground {
            f += v(&g.force_world);
            t += (v(&g.point_world) - centre).cross(&v(&g.force_world));
        }
        let rm = r.to_rotation_matrix();
        let iw = rm.matrix() * inertia * rm.matrix().transpose();
        vel += (f / m + v(&plan.object.gravity)) * plan.dt;
        w += iw.try_inverse().unwrap() * (t - w.cross(&(iw * w))) * plan.dt;
        p += vel * plan.dt;
        r = UnitQuaternion::from_scaled_axis(w * plan.dt) * r;
    }
    let e = &plan.evaluation;
    // Same arithmetic up to the order of summation: agreement to rounding.
    assert!(
        (p - v(&e.final_position)).norm() < 1e-9,
        "{p} vs {:?}",
        e.final_position
    );
    assert!(r.angle_to(&rot(&e.final_quaternion_wxyz)) < 1e-9);
}

#[test]
fn the_plan_file_round_trips_and_other_formats_are_refused() {
    let task = common::primitive("L");
    let plan = score_sequence(&task, &ContactSequence::parse(HAND[3].1, 2).unwrap()).unwrap();
    let dir = common::temp_dir("plan");
    let path = dir.join("plan.json");
    std::fs::write(&path, serde_json::to_string(&plan).unwrap()).unwrap();
    let back = ContactPlan::load(&path).unwrap();
    assert_eq!(back.sequence, plan.sequence);
    assert_eq!(back.steps.len(), 48);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("dexplan.plan/1", "dexplan.plan/9");
    std::fs::write(&path, text).unwrap();
    let err = ContactPlan::load(&path).unwrap_err().to_string();
    assert!(err.contains("dexplan.plan/9"), "{err}");
}
