//! Internal grasp forces: among the finger forces that apply a step's wrench, the plan keeps
//! one that holds the object with friction to spare.
//!
//! The z-update's least-force answer puts a finger's force on its (narrowed) cone's boundary
//! whenever a tangential force is needed. Simulated contacts do not hold such forces: a soft,
//! iterative contact creeps under a tangential load near μ·f_n, the tip slides over the face
//! and the object is left behind (the rotating primitive on Rapier ended 10° short with tips
//! tracking their references within 1 mm). Two touching fingers i, j can add an internal force
//! s·d to f_i and −s·d to f_j, d the unit chord from p_i to p_j: the net force is unchanged and
//! so is the torque, (p_i − p_j) × s·d = 0, and on a convex object the chord points into it at
//! both ends, so both normal forces grow. Per step and pair, the least s ≥ 0 that brings both
//! friction utilisations |f_t| / (μ f_n) to `target` is taken, or where the force bound does not
//! allow it the s that makes the larger of the two least. The plan's dynamics, residuals and
//! score are those of the ADMM's forces: only what the fingers are told to push changes.

use nalgebra::{Matrix3, Point3, Vector3};

/// Iterations of the ternary and bisection searches over s (each shrinks its interval by at
/// least a third; 80 reach below 1e-12 N of a 10 N bound).
const SEARCH_ITERATIONS: usize = 80;

/// A finger force at most this large [N] is no force: it needs no friction (a finger at
/// its cone's apex would otherwise count as infinitely used, and a squeeze that makes it
/// push along a chord outside its cone would look like an improvement). 1 mN is far below
/// what moves any object here and far above the solvers' noise: with 1e-9 N, forces of
/// 1e-7 N left by the solvers in a static phase (pointing anywhere) were "squeezed" to 8.8 N
/// along a chord that leaves the top finger of SC at twice its cone, and it slid 16 mm before
/// the object moved.
const IDLE_FORCE: f64 = 1e-3;

/// Share of a joint's effort limit that a squeeze may raise its torque to: the rest is the
/// impedance controller's, for its corrections.
pub const JOINT_TORQUE_SHARE: f64 = 0.5;

/// A finger's contact at one step, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grip {
    /// Contact point [m].
    pub point: Point3<f64>,
    /// Unit normal into the object.
    pub inward: Vector3<f64>,
    /// Force on the object [N].
    pub force: Vector3<f64>,
    /// The finger's joints at the contact: the tip force's torques are Jᵀf + g.
    pub joints: Joints,
}

/// What a finger's joint torques are at a contact posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joints {
    /// Jᵀ of the tip centre.
    pub jt: Matrix3<f64>,
    /// Gravity compensation torques [N·m].
    pub gravity: Vector3<f64>,
    /// Effort limits [N·m].
    pub limits: Vector3<f64>,
}

impl Grip {
    /// |f_t| / (μ f_n): the share of the friction cone the force uses (none for a finger
    /// that pushes nothing, infinite for one that pulls).
    pub fn utilisation(&self, mu: f64) -> f64 {
        if self.force.norm() <= IDLE_FORCE {
            return 0.0;
        }
        let fn_ = self.force.dot(&self.inward);
        let ft = (self.force - self.inward * fn_).norm();
        if fn_ <= 0.0 {
            return f64::INFINITY;
        }
        ft / (mu * fn_)
    }
}

/// Adds internal forces between every pair of `grips` in turn (see the module docs), keeping
/// every force component within ±`max_force`.
pub fn squeeze(grips: &mut [Grip], mu: f64, target: f64, max_force: f64) {
    for i in 0..grips.len() {
        for j in i + 1..grips.len() {
            let chord = grips[j].point - grips[i].point;
            if chord.norm() < 1e-9 {
                continue;
            }
            let d = chord.normalize();
            let s = pair_squeeze(&grips[i], &grips[j], d, mu, target, max_force);
            grips[i].force += d * s;
            grips[j].force -= d * s;
        }
    }
}

/// The internal force s along `d` for grips a, b (see [`squeeze`]).
fn pair_squeeze(a: &Grip, b: &Grip, d: Vector3<f64>, mu: f64, target: f64, max_force: f64) -> f64 {
    let worst = |s: f64| {
        let fa = Grip {
            force: a.force + d * s,
            ..*a
        };
        let fb = Grip {
            force: b.force - d * s,
            ..*b
        };
        fa.utilisation(mu).max(fb.utilisation(mu))
    };
    if worst(0.0) <= target {
        return 0.0;
    }
    let s_max = bound(a, &d, max_force).min(bound(b, &(-d), max_force));
    if s_max <= 0.0 {
        return 0.0;
    }
    // The larger utilisation is quasi-convex in s (each one's sublevel sets are second-order
    // cone constraints on s), so a ternary search finds its least value on [0, s_max] …
    let (mut lo, mut hi) = (0.0, s_max);
    for _ in 0..SEARCH_ITERATIONS {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if worst(m1) <= worst(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let best = (lo + hi) / 2.0;
    if worst(best) >= worst(0.0) {
        return 0.0;
    }
    if worst(best) > target {
        return best;
    }
    // … and it decreases on [0, best], where a bisection finds the least s that meets the
    // target.
    let (mut lo, mut hi) = (0.0, best);
    for _ in 0..SEARCH_ITERATIONS {
        let m = (lo + hi) / 2.0;
        if worst(m) <= target {
            hi = m;
        } else {
            lo = m;
        }
    }
    hi
}

/// The largest s ≥ 0 with every component of the grip's force f + s·d within ±`max_force`
/// and every joint torque within [`JOINT_TORQUE_SHARE`] of its limit, or as far from it as
/// the plan's own force already is (0 when there is no room).
fn bound(g: &Grip, d: &Vector3<f64>, max_force: f64) -> f64 {
    let j = &g.joints;
    let tau = j.jt * g.force + j.gravity;
    let dtau = j.jt * d;
    let force_room = (0..3).map(|k| room(g.force[k], d[k], max_force));
    let torque_room = (0..3).map(|k| {
        let limit = (JOINT_TORQUE_SHARE * j.limits[k]).max(tau[k].abs());
        room(tau[k], dtau[k], limit)
    });
    force_room
        .chain(torque_room)
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
}

/// The largest s with |x + s·dx| ≤ limit.
fn room(x: f64, dx: f64, limit: f64) -> f64 {
    match dx {
        v if v > 0.0 => (limit - x) / v,
        v if v < 0.0 => (-limit - x) / v,
        _ => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Joints that never limit: Jᵀ = 0.1·I, no gravity, 100 N·m limits.
    const FREE: Joints = Joints {
        jt: Matrix3::new(0.1, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.1),
        gravity: Vector3::new(0.0, 0.0, 0.0),
        limits: Vector3::new(100.0, 100.0, 100.0),
    };

    /// Two fingers on opposite faces of a 10 cm cube turning it about z: each pushes 2 N in
    /// and 1.5 N along y (utilisation 0.94 at μ = 0.8).
    fn turning_pair() -> [Grip; 2] {
        [
            Grip {
                point: Point3::new(-0.05, 0.01, 0.0),
                inward: Vector3::x(),
                force: Vector3::new(2.0, -1.5, 0.0),
                joints: FREE,
            },
            Grip {
                point: Point3::new(0.05, -0.01, 0.0),
                inward: -Vector3::x(),
                force: Vector3::new(-2.0, 1.5, 0.0),
                joints: FREE,
            },
        ]
    }

    fn wrench(g: &[Grip]) -> (Vector3<f64>, Vector3<f64>) {
        let f = g.iter().map(|g| g.force).sum();
        let t = g.iter().map(|g| g.point.coords.cross(&g.force)).sum();
        (f, t)
    }

    #[test]
    fn the_wrench_is_kept_and_the_target_met_with_the_least_force() {
        let mut g = turning_pair();
        let before = wrench(&g);
        squeeze(&mut g, 0.8, 0.5, 10.0);
        let after = wrench(&g);
        assert!((before.0 - after.0).norm() < 1e-12);
        assert!((before.1 - after.1).norm() < 1e-12);
        for x in &g {
            assert!(
                (x.utilisation(0.8) - 0.5).abs() < 1e-6,
                "{}",
                x.utilisation(0.8)
            );
        }
        // By hand: the chord d = (0.1, −0.02)/|·| adds s·d; with f_n = 2 + s·0.9806 and
        // f_t = 1.5 + s·0.1961 (the chord leans along −y at finger 1, with its force, so the
        // tangential part grows too), utilisation 0.5 needs 1.5 + 0.1961 s = 0.4·(2 + 0.9806 s):
        // s = 0.7 / 0.19614 = 3.5689 N.
        let s = (g[0].force - Vector3::new(2.0, -1.5, 0.0)).norm();
        let d = Vector3::new(0.1, -0.02, 0.0).normalize();
        let expected = (1.5 - 0.8) / (0.4 * d.x + d.y);
        assert!((s - expected).abs() < 1e-6, "{s} vs {expected}");
    }

    #[test]
    fn a_finger_that_pushes_nothing_is_not_squeezed_out_of_its_cone() {
        // Finger 0 idle on its face; finger 1 at utilisation 0.9; the chord leans 56° off
        // finger 0's normal (tan = 1.5, utilisation 1.875 at μ = 0.8 for any squeeze), so no
        // squeeze lowers the larger utilisation below 0.9.
        let mut g = turning_pair();
        g[0].force = Vector3::zeros();
        g[1].point = Point3::new(0.05, 0.15, 0.0);
        g[1].force = Vector3::new(-2.0, 1.44, 0.0);
        assert_eq!(g[0].utilisation(0.8), 0.0);
        squeeze(&mut g, 0.8, 0.5, 10.0);
        assert!(g[0].force.norm() <= 1e-9, "{}", g[0].force);
        assert!((g[1].utilisation(0.8) - 0.9).abs() < 1e-12);
    }

    #[test]
    fn solver_noise_in_a_static_phase_is_not_squeezed() {
        // A static step: both fingers touch with forces of 1e-7 N pointing anywhere (what the
        // solvers leave where nothing needs pushing). Nothing moves, so nothing is squeezed.
        let mut g = turning_pair();
        g[0].force = Vector3::new(0.6e-7, 0.8e-7, 0.0);
        g[1].force = Vector3::new(0.0, -0.6e-7, 0.8e-7);
        let before = g;
        squeeze(&mut g, 0.8, 0.5, 10.0);
        assert_eq!(g, before);
    }

    #[test]
    fn the_force_bound_limits_the_squeeze() {
        let mut g = turning_pair();
        squeeze(&mut g, 0.8, 0.1, 3.0);
        for x in &g {
            assert!(x.force.amax() <= 3.0 + 1e-9, "{}", x.force);
            assert!(x.utilisation(0.8) < 0.94);
        }
    }

    #[test]
    fn joint_torque_limits_bound_the_squeeze() {
        // Jᵀ = 0.1·I and 0.3 N·m limits: a squeeze may raise the torques to 0.15 N·m, the
        // force components to 1.5 N; the forces start at 2 N (0.2 N·m), so x may not grow.
        let mut g = turning_pair();
        for x in &mut g {
            x.joints.limits = Vector3::repeat(0.3);
        }
        let before = g;
        squeeze(&mut g, 0.8, 0.5, 10.0);
        assert_eq!(g, before);
        // With 1 N·m limits the room is 0.5 N·m, 5 N along x: s·0.9806 ≤ 3 N, below the
        // 3.569 N the target needs, so the squeeze stops at the torque bound.
        let mut g = turning_pair();
        for x in &mut g {
            x.joints.limits = Vector3::repeat(1.0);
        }
        squeeze(&mut g, 0.8, 0.5, 10.0);
        let tau = g[0].joints.jt * g[0].force;
        assert!((tau.x.abs() - 0.5).abs() < 1e-9, "{tau}");
    }

    #[test]
    fn forces_within_the_target_are_left_alone() {
        let mut g = turning_pair();
        g[0].force = Vector3::new(4.0, -1.0, 0.0);
        g[1].force = Vector3::new(-4.0, 1.0, 0.0);
        let before = g;
        squeeze(&mut g, 0.8, 0.5, 10.0);
        assert_eq!(g, before);
    }
}
