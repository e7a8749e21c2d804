//! A necessary condition on a mode's torque, tested where a run is still far from balance at
//! the largest ρ: a convex relaxation of the bilinear torque r × f over the mode's regions.
//!
//! A finger on a region touches p = c + a t₁ + b t₂ with |a| ≤ h₁, |b| ≤ h₂ (object frame,
//! rotated by R at each step), so its torque is (R c) × f + (R t₁) × g₁ + (R t₂) × g₂ with
//! g₁ = a f and g₂ = b f. As f lies in the narrowed friction cone K and h₁ ± a ≥ 0, both
//! h₁ f ± g₁ lie in K (likewise for g₂), and |g_i| ≤ h F_max. With the z-update's own
//! constraints (force balance, bounds, floors, ground cones) these are convex, and every force
//! and location an ADMM iterate can hold satisfies them (the relaxation splits the finger's
//! force between its region's edges, and forgets that a sticking contact keeps one location for
//! the whole mode). So the torques they allow at step t, a convex set W_t, contain every torque
//! an iterate applies there.
//!
//! The test of a mode over the steps S (W = |S|·Δt seconds): at every step the point of
//! W_t − τ_des closest to 0, w*_t, and n the mean of their directions; at every step t ∈ S the
//! least n·(τ − τ_des) over W_t, δ_t, is a linear programme. If δ = min δ_t > 0, every iterate's
//! torque falls short of the desired one along n by at least δ at every step of the mode, so
//! the object integrated under it gains angular momentum along n at least δ·Δt a step faster
//! than the desired motion does. With the inertia I constant over the mode (its largest
//! principal value λ_max), the vector of angle errors then has a second difference over the
//! mode (start, middle, end) of norm at least δ W²/(4 λ_max): if the error stayed within α at
//! those three steps, δ ≤ 16 α λ_max / W². The mode fails the test when δ is more than
//! [`SAFETY`]·(λ_max/λ_min)² times that bound, with α the angle error the score tolerates along
//! the way (D_th/β): no sequence through it can then be feasible, however its ADMM ends. A mode
//! passes as soon as some step's error is known to be within the bound: the running ADMM
//! iterate's own (a point of the relaxation, so no solve; most modes pass so), else the closest
//! one, the middle step's first.

use super::AdmmSettings;
use super::conic::{SubproblemFailure, solve_conic};
use super::forces::mode_steps;
use super::layout::Layout;
use super::verdicts::{ModeTest, ModeVerdicts};
use super::zstep::{Friction, Qp, StepVars, cross_entries, finger_cone, torque_rows};
use crate::plan::sequence::ContactSequence;
use crate::pool;
use crate::task::Task;
use nalgebra::{Point2, Vector3};

/// How many times the bound a mode's torque shortfall must exceed before the mode fails, for a
/// cube: the bound is exact for an isotropic inertia in continuous time, and this covers the
/// integrator's discretisation and the angle's nonlinearity. For other boxes it is multiplied
/// by (λ_max/λ_min)², since their world inertia turns with them during the mode.
pub const SAFETY: f64 = 2.0;

/// Tests the modes of `seq` whose torque verdict is not known yet, in order, up to the first
/// that fails, and records their verdicts; `allowance` is the angle error the score tolerates
/// along the way [rad], `errors` an iterate's torque errors τ − τ_des per step (points of the
/// relaxation: a mode where one is within the bound passes without a solve). Returns whether
/// some mode failed.
pub(crate) fn learn(
    verdicts: &ModeVerdicts,
    task: &Task,
    layout: &Layout,
    seq: &ContactSequence,
    settings: &AdmmSettings,
    allowance: f64,
    errors: &[Vector3<f64>],
) -> bool {
    for (m, regions) in seq.modes.iter().enumerate() {
        let verdict = match verdicts.get(ModeTest::Torque, m, regions) {
            Some(v) => Ok(v),
            None => torque_within_reach(
                task,
                layout,
                mode_steps(task, layout, m),
                settings,
                allowance,
                Some(errors),
            ),
        };
        // A numerical failure (or a mode without forces, the force test's business) teaches
        // nothing.
        if let Ok(v) = verdict {
            verdicts.insert(ModeTest::Torque, m, regions, v);
            if !v {
                return true;
            }
        }
    }
    false
}

/// Whether the steps `steps` of one mode may apply torques close enough to the desired ones
/// (module doc); `Ok(false)` when the relaxation proves they cannot. `errors`: torque errors
/// per step that some forces and locations meeting the constraints give, if any are known
/// (`None`: the relaxation is solved from the middle step on).
pub(crate) fn torque_within_reach(
    task: &Task,
    layout: &Layout,
    steps: std::ops::Range<usize>,
    settings: &AdmmSettings,
    allowance: f64,
    errors: Option<&[Vector3<f64>]>,
) -> Result<bool, SubproblemFailure> {
    // The last step's wrench is not integrated.
    let steps = steps.start..steps.end.min(task.trajectory.len().saturating_sub(1));
    if steps.is_empty() || !allowance.is_finite() {
        return Ok(true);
    }
    let window = steps.len() as f64 * task.trajectory.timing.dt;
    let principal = task.object.inertia.symmetric_eigenvalues();
    let (largest, smallest) = (principal.max(), principal.min());
    let anisotropy = (largest / smallest).powi(2);
    let bound = SAFETY * anisotropy * 16.0 * allowance * largest / (window * window);
    // A mode fails only on finite numbers above the bound: NaN or an infinite error passes.
    let beyond = |x: f64| x.is_finite() && x > bound;
    if errors.is_some_and(|e| !steps.clone().all(|t| beyond(e[t].norm()))) {
        return Ok(true);
    }
    // The closest errors, the middle step's first: most modes pass there. The other steps'
    // solves are independent and run on the z-update's threads.
    let middle = steps.start + steps.len() / 2;
    let first = relaxed_torque_error(task, layout, middle, settings, None)?;
    if !beyond(first.norm()) {
        return Ok(true);
    }
    let others: Vec<usize> = steps.clone().filter(|&t| t != middle).collect();
    let solve_all = |direction: Option<&Vector3<f64>>, steps: &[usize]| {
        let solve = |&t: &usize| relaxed_torque_error(task, layout, t, settings, direction);
        pool::map(steps, settings.threads, solve, |_, _| ())
            .into_iter()
            .collect::<Result<Vec<_>, _>>()
    };
    let closest = solve_all(None, &others)?;
    if !closest.iter().all(|w| beyond(w.norm())) {
        return Ok(true);
    }
    let sum = (closest.iter().map(|w| w.normalize())).fold(first.normalize(), |sum, n| sum + n);
    // Directions that cancel leave no common one along which to prove anything.
    let Some(direction) = sum.try_normalize(1e-9) else {
        return Ok(true);
    };
    let steps: Vec<usize> = steps.collect();
    let least = solve_all(Some(&direction), &steps)?;
    Ok(!least.iter().all(|w| beyond(direction.dot(w))))
}

/// Over the relaxation of step `t`, the torque error τ − τ_des that is closest to zero
/// (`direction` none) or least along `direction`.
fn relaxed_torque_error(
    task: &Task,
    layout: &Layout,
    t: usize,
    settings: &AdmmSettings,
    direction: Option<&Vector3<f64>>,
) -> Result<Vector3<f64>, SubproblemFailure> {
    let slots = &layout.steps[t];
    let s = StepVars { slots, offset: 0 };
    let mut qp = Qp::default();
    qp.force_constraints(task, &s, t, settings);
    let mu = Friction::narrowed(task, settings).finger;
    let lifted = slots.vars.len();
    let w = lifted + 6 * slots.fingers.len();
    let centres: Vec<_> = (slots.fingers.iter())
        .map(|f| layout.lever(task, f.block, &Point2::origin(), t))
        .collect();
    let row = qp.zero.next();
    for e in torque_rows(layout, &centres, t) {
        qp.zero.a.push(row + e.row, s.local(e.var), e.coeff);
    }
    let mut lifted_entries = Vec::new();
    for (k, f) in slots.fingers.iter().enumerate() {
        let region = (task.region(layout.blocks[f.block].region)).expect("checked sequence");
        for (j, h) in region.half_size.iter().enumerate() {
            let g = lifted + 6 * k + 3 * j;
            cross_entries(&f.tangents[j], g, None, &mut lifted_entries);
            for sign in [1.0, -1.0] {
                finger_cone(&mut qp.soc, mu, f, &[(s.local(f.var), *h), (g, sign)]);
            }
            for i in 0..3 {
                for sign in [1.0, -1.0] {
                    let r = qp.nonneg.next();
                    qp.nonneg.a.push(r, g + i, sign);
                    qp.nonneg.b.push(h * settings.max_force);
                }
            }
        }
    }
    for e in lifted_entries {
        qp.zero.a.push(row + e.row, e.var, e.coeff);
    }
    for i in 0..3 {
        qp.zero.a.push(row + i, w + i, -1.0);
        if direction.is_none() {
            qp.p.push(w + i, w + i, 1.0);
        }
    }
    qp.zero.b.extend(task.wrenches[t].torque.iter());
    let mut conic = qp.into_conic(w + 3);
    if let Some(n) = direction {
        conic.q[w..w + 3].copy_from_slice(n.as_slice());
    }
    let x = solve_conic(conic, settings.solver_tolerance)?;
    Ok(Vector3::new(x[w], x[w + 1], x[w + 2]))
}

#[cfg(test)]
mod tests {
    //! The relaxation against the bilinear problem it relaxes: forces and locations that meet
    //! the ADMM's constraints (the z-update's answers for random locations and duals, a second
    //! formulation) never have a torque error below the relaxation's least one along any
    //! direction; and the bound's constant against the integrator.
    use super::*;
    use crate::dynamics::integrate;
    use crate::motion::Wrench;
    use crate::plan::admm::zstep::{self, StepSolutions};
    use crate::world::{BoxObject, GRAVITY};
    use nalgebra::{Isometry3, Point2};
    use rand::{Rng, SeedableRng};

    #[test]
    fn no_forces_and_locations_of_the_admm_fall_below_the_relaxed_bound() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let settings = AdmmSettings::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut proved = 0;
        for (name, text) in [
            ("R", "1,4 1,0 1,5 1,5 1,5 1,5"),
            ("P", "1,0 1,5 1,5 1,5 1,5 1,5"),
            ("SC", "3,0 3,2 3,2 3,2 3,2 3,2"),
        ] {
            let path = dir.join(format!("scenarios/primitives/{name}.toml"));
            let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
            let seq = ContactSequence::parse(text, 2).unwrap();
            let layout = Layout::new(&task, &seq);
            let mut directions: Vec<Vector3<f64>> = (0..3)
                .flat_map(|i| [Vector3::ith(i, 1.0), Vector3::ith(i, -1.0)])
                .collect();
            directions.extend(
                (0..4).map(|_| Vector3::from_fn(|_, _| rng.gen_range(-1.0..1.0)).normalize()),
            );
            let steps: Vec<usize> = (1..layout.steps.len()).step_by(5).collect();
            // The closest errors' directions too: along them the bound is largest.
            for &t in &steps {
                let closest = relaxed_torque_error(&task, &layout, t, &settings, None).unwrap();
                if closest.norm() > 1e-6 {
                    directions.push(closest.normalize());
                }
            }
            let bounds: Vec<Vec<f64>> = (steps.iter())
                .map(|&t| {
                    (directions.iter())
                        .map(|n| {
                            let least = relaxed_torque_error(&task, &layout, t, &settings, Some(n));
                            n.dot(&least.unwrap())
                        })
                        .collect()
                })
                .collect();
            proved += bounds.iter().flatten().filter(|&&b| b > 1e-3).count();
            for _ in 0..8 {
                let x: Vec<Point2<f64>> = (layout.blocks.iter())
                    .map(|b| {
                        let h = task.region(b.region).unwrap().half_size;
                        Point2::new(rng.gen_range(-h[0]..h[0]), rng.gen_range(-h[1]..h[1]))
                    })
                    .collect();
                let u: Vec<Vector3<f64>> = (0..layout.steps.len())
                    .map(|_| Vector3::from_fn(|_, _| rng.gen_range(-0.05..0.05)))
                    .collect();
                let levers = super::super::levers(&task, &layout, &x);
                let kept = StepSolutions::default();
                let z =
                    zstep::solve_cold(&task, &layout, &levers, &u, 1e7, &settings, &kept).unwrap();
                for (&t, step_bounds) in steps.iter().zip(&bounds) {
                    let forces = layout.forces(t, &z);
                    let mut error = -task.wrenches[t].torque;
                    for (r, f) in levers[t].iter().zip(&forces.fingers) {
                        error += r.cross(f);
                    }
                    for (g, f) in layout.steps[t].ground.iter().zip(&forces.ground) {
                        error += g.lever.cross(f);
                    }
                    for (n, bound) in directions.iter().zip(step_bounds) {
                        let along = n.dot(&error);
                        assert!(along >= bound - 1e-6, "{name} t {t}: {along} < {bound}");
                    }
                }
            }
        }
        // The bounds are not all trivial: the rotation's top finger leaves a shortfall.
        assert!(proved > 0);
    }

    #[test]
    fn a_steady_shortfall_bends_the_angle_by_the_bounds_second_difference() {
        // A cube held against gravity, a constant torque δ about z from rest: the yaw after
        // 0, N/2 and N steps has the second difference δ (NΔt)²/(4I) (exactly, for the
        // semi-implicit integrator), whatever the initial angle and rate.
        let cube = BoxObject::solid(Vector3::repeat(0.1), 0.5, 0.8);
        let (delta, dt, n) = (0.002, 0.1, 8);
        let hold = Wrench {
            force: -cube.mass * GRAVITY,
            torque: Vector3::new(0.0, 0.0, delta),
        };
        let poses = integrate(&cube, &Isometry3::identity(), &vec![hold; n], dt);
        let yaw = |k: usize| poses[k].rotation.scaled_axis().z;
        let second = yaw(n) - 2.0 * yaw(n / 2) + yaw(0);
        let w = n as f64 * dt;
        let expected = delta * w * w / (4.0 * cube.inertia[(2, 2)]);
        assert!(
            (second - expected).abs() < 1e-9 * expected,
            "{second} vs {expected}"
        );
    }
}
