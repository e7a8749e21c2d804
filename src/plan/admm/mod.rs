//! Contact optimisation by ADMM on the biconvex split of paper eq. 5 (SPEC §2).
//!
//! Given a contact sequence, find contact locations x (region coordinates, one per block of
//! constant region) and forces z (fingers and ground, every step) with
//! G(x, z) = Σ r_c × f_c + Σ r_e × f_e − τ_des = 0. Scaled-form ADMM:
//!
//! z ← argmin g(z) + ρ/2 ‖G(x, z) + u‖²     ([`zstep`]: conic QP, clarabel)
//! x ← argmin f(x) + ρ/2 ‖G(x, z) + u‖²     ([`xstep`]: box QP, clarabel)
//! u ← u + G(x, z)
//!
//! stopping when max_t ‖G_t‖ ≤ ε_τ and the locations moved less than ε_x, with ρ raised
//! whenever the torque residual does not shrink fast enough (see [`AdmmSettings::adapt_rho`]).

mod csc;
mod layout;
mod xstep;
mod zstep;

pub use layout::Block;

use crate::plan::sequence::ContactSequence;
use crate::settings::{Invalid, at_least_one, non_negative, positive, require};
use crate::task::Task;
use layout::Layout;
use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};
use zstep::SubproblemFailure;

/// ADMM settings, the `[planner.admm]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmmSettings {
    /// Initial penalty ρ on the torque coupling (default 1e7: on the five Table II
    /// primitives with hand-picked sequences, ρ = 1e6 needed 1–5 iterations and ρ = 1e7 1–5,
    /// four of them in one; see the closing note of the ADMM issue).
    pub rho: f64,
    /// Adapt ρ (default true): as in augmented-Lagrangian methods, ρ grows by `rho_factor`
    /// whenever an iteration fails to shrink the torque residual by the factor `decrease`.
    /// (Residual balancing against the dual residual was tried first and measured worse: the
    /// torque residual lives on a scale of 1e-6 N·m and the dual residual on ρ times that,
    /// so balancing drove ρ down and the sliding task stalled at 2e-5 N·m after 50
    /// iterations.)
    pub adapt_rho: bool,
    /// Required shrink factor of the torque residual per iteration (default 0.25).
    pub decrease: f64,
    /// Factor ρ grows by (default 10).
    pub rho_factor: f64,
    /// Largest ρ (default 1e9; all five primitives still solve at ρ = 1e9).
    pub rho_max: f64,
    /// Iterations at the largest ρ without enough decrease before giving up (default 25: with
    /// 3, sequences the ADMM balances in 12–16 iterations were given up after 6, among them
    /// the second one the learned search tried on a T = 192 test task it then failed; with 10,
    /// a T = 96 sequence that balances after 17 iterations was given up after 14, still within
    /// D ≤ 0.03 but 2.0° off instead of 0.3°. On Table I with the shipped model, 25 instead of
    /// 10 kept the trained search's evaluations (1.10 instead of 1.20 at T = 144, 5.40 instead
    /// of 9.45 at T = 288) and cut its worst plan errors from 2.0°, 9.8° and 16.6° to 0.6°,
    /// 1.1° and 1.9° at T = 96, 144 and 192, for 1.9 times the time of the whole table (343 s
    /// against 184 s); 50 gave the trained search the same evaluations and errors at
    /// T = 48–192 in 1.6 times the time of 25.
    pub stall_iterations: usize,
    /// Stop at the first iterate whose torque residual is within tolerance even if the
    /// locations are still moving (default true): the search needs feasibility, not the
    /// cheapest locations, and with ρ large the locations settle slowly (measured on the
    /// rotating task, a finger pair −x/top: torque within 1e-6 N·m after 4 iterations, the
    /// locations still moving 0.5 mm per iteration after 8).
    pub stop_when_feasible: bool,
    /// Iteration limit (default 50).
    pub max_iterations: usize,
    /// Stop when every step's torque residual ‖G_t‖ is below this [N·m] (default 1e-6: a
    /// steady 1e-6 N·m turns the paper's cube less than 0.2° in 2.4 s, SPEC §2).
    pub torque_tolerance: f64,
    /// … and no location moved more than this in the last iteration [m] (default 1e-5).
    pub location_tolerance: f64,
    /// Forces are kept in cones narrowed to (1 − margin)·μ (default 0).
    pub friction_margin: f64,
    /// Least normal force of every ground contact [N] (default 0).
    pub min_ground_normal: f64,
    /// Bound on every component of a finger force [N] (default 10).
    pub max_force: f64,
    /// Gap and feasibility tolerance of every clarabel solve (default 1e-8, clarabel's own;
    /// 1e-10 measured 2–4 times slower for no change in D on the primitives).
    pub solver_tolerance: f64,
    /// Weight of ‖f_e‖² for ground forces, which cost 4 leaves free; a small value makes the
    /// z-update strictly convex (default 1e-4).
    pub ground_force_weight: f64,
}

impl Default for AdmmSettings {
    fn default() -> Self {
        Self {
            rho: 1e7,
            adapt_rho: true,
            decrease: 0.25,
            rho_factor: 10.0,
            rho_max: 1e9,
            stall_iterations: 25,
            stop_when_feasible: true,
            max_iterations: 50,
            torque_tolerance: 1e-6,
            location_tolerance: 1e-5,
            friction_margin: 0.3,
            min_ground_normal: 1.0,
            max_force: 10.0,
            solver_tolerance: 1e-8,
            ground_force_weight: 1e-4,
        }
    }
}

impl AdmmSettings {
    /// Checks every value; on failure returns the field and why.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("rho", self.rho)?;
        let d = self.decrease;
        require("decrease", d, d > 0.0 && d < 1.0, "must be in (0, 1)")?;
        let f = self.rho_factor;
        require("rho_factor", f, f > 1.0, "must be above 1")?;
        let m = self.rho_max;
        require("rho_max", m, m >= self.rho, "must be at least rho")?;
        at_least_one("stall_iterations", self.stall_iterations)?;
        at_least_one("max_iterations", self.max_iterations)?;
        positive("torque_tolerance", self.torque_tolerance)?;
        positive("location_tolerance", self.location_tolerance)?;
        let m = self.friction_margin;
        require(
            "friction_margin",
            m,
            (0.0..1.0).contains(&m),
            "must be in [0, 1)",
        )?;
        non_negative("min_ground_normal", self.min_ground_normal)?;
        positive("max_force", self.max_force)?;
        let tol = self.solver_tolerance;
        require(
            "solver_tolerance",
            tol,
            tol > 0.0 && tol < 1e-2,
            "must be in (0, 0.01)",
        )?;
        non_negative("ground_force_weight", self.ground_force_weight)
    }
}

/// How an ADMM run ended. Never a panic: every failure is one of these.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdmmStatus {
    /// Torque residual and location change below tolerance.
    Converged,
    /// Torque residual below tolerance while the locations still move (only with
    /// `stop_when_feasible`): a valid plan, not yet the cheapest one.
    Feasible,
    /// Stopped at the iteration limit.
    IterationLimit,
    /// A sub-problem has no solution (e.g. the forces cannot balance gravity).
    Infeasible,
    /// The conic solver failed or produced non-finite numbers.
    NumericalFailure,
    /// The torque residual stopped shrinking at the largest ρ (`stall_iterations` in a row):
    /// no locations and forces the sequence allows balance the torque.
    Stalled,
}

/// State carried from one solve to another of a similar sequence.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// Locations of earlier blocks: (block, region coordinates [m]).
    pub locations: Vec<(Block, [f64; 2])>,
    /// Scaled duals per step.
    pub duals: Vec<[f64; 3]>,
    /// Penalty reached.
    pub rho: f64,
}

/// Residuals after one ADMM iteration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Largest torque residual max_t ‖G_t‖ [N·m].
    pub torque_residual: f64,
    /// Dual residual ρ‖G(x⁺, z⁺) − G(x, z⁺)‖ [N·m].
    pub dual_residual: f64,
    /// Largest location change [m].
    pub location_change: f64,
    /// Penalty used in this iteration.
    pub rho: f64,
}

/// The result of one ADMM run.
#[derive(Debug, Clone)]
pub struct AdmmSolution {
    /// How it ended.
    pub status: AdmmStatus,
    /// Iterations run.
    pub iterations: usize,
    /// Blocks of constant region, in the order of `locations`.
    pub blocks: Vec<Block>,
    /// Region coordinates of each block [m].
    pub locations: Vec<Point2<f64>>,
    /// Per step, the force of each finger (zero when free), world frame [N].
    pub finger_forces: Vec<Vec<Vector3<f64>>>,
    /// Per step, the contact point of each finger in the object frame (`None` when free) [m].
    pub finger_locations: Vec<Vec<Option<nalgebra::Point3<f64>>>>,
    /// Per step, the force of each ground contact of `task.ground_contacts[t]` [N].
    pub ground_forces: Vec<Vec<Vector3<f64>>>,
    /// Largest torque residual max_t ‖G_t‖ [N·m].
    pub torque_residual: f64,
    /// Largest force-balance residual max_t ‖Σf − f_des‖ [N].
    pub force_residual: f64,
    /// Final penalty ρ.
    pub rho: f64,
    /// State to warm-start a later solve.
    pub warm: WarmStart,
    /// Residuals of every iteration.
    pub trace: Vec<IterationRecord>,
}

/// Runs the ADMM for `seq` (checked against `task` beforehand).
pub fn solve(
    task: &Task,
    seq: &ContactSequence,
    settings: &AdmmSettings,
    warm: Option<&WarmStart>,
) -> AdmmSolution {
    let layout = Layout::new(task, seq);
    let steps = task.trajectory.len();
    let mut x: Vec<Point2<f64>> = layout
        .blocks
        .iter()
        .map(|b| {
            warm.and_then(|w| w.locations.iter().find(|(wb, _)| wb == b))
                .map_or(Point2::origin(), |(_, p)| Point2::new(p[0], p[1]))
        })
        .collect();
    let mut u: Vec<Vector3<f64>> = (0..steps)
        .map(|t| {
            warm.and_then(|w| w.duals.get(t))
                .map_or(Vector3::zeros(), |d| Vector3::from(*d))
        })
        .collect();
    let mut rho = warm.map_or(settings.rho, |w| w.rho).max(f64::MIN_POSITIVE);
    let mut z = vec![0.0; layout.n];
    let mut status = AdmmStatus::IterationLimit;
    let mut trace = Vec::new();
    let mut previous = f64::INFINITY;
    let mut stalled = 0;
    for _ in 0..settings.max_iterations {
        let levers = levers(task, &layout, &x);
        z = match zstep::solve(task, &layout, &levers, &u, rho, settings) {
            Ok(z) => z,
            Err(f) => {
                status = failure(f);
                break;
            }
        };
        let x_new = match xstep::solve(task, &layout, &z, &u, rho, settings.solver_tolerance) {
            Ok(x) => x,
            Err(f) => {
                status = failure(f);
                break;
            }
        };
        let g_old = torque_residuals(task, &layout, &x, &z);
        let g = torque_residuals(task, &layout, &x_new, &z);
        let dx = x
            .iter()
            .zip(&x_new)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        x = x_new;
        for (ut, gt) in u.iter_mut().zip(&g) {
            *ut += gt;
        }
        let worst = g.iter().map(|v| v.norm()).fold(0.0, f64::max);
        if !worst.is_finite() {
            status = AdmmStatus::NumericalFailure;
            break;
        }
        let s = rho
            * g.iter()
                .zip(&g_old)
                .map(|(a, b)| (a - b).norm_squared())
                .sum::<f64>()
                .sqrt();
        trace.push(IterationRecord {
            torque_residual: worst,
            dual_residual: s,
            location_change: dx,
            rho,
        });
        if worst <= settings.torque_tolerance {
            if dx <= settings.location_tolerance {
                status = AdmmStatus::Converged;
                break;
            }
            if settings.stop_when_feasible {
                status = AdmmStatus::Feasible;
                break;
            }
        }
        // ρ grows (and a stall is counted) only while the torque is not yet balanced.
        let slow = worst > settings.torque_tolerance && worst > settings.decrease * previous;
        stalled = if slow && rho >= settings.rho_max {
            stalled + 1
        } else {
            0
        };
        if stalled >= settings.stall_iterations {
            status = AdmmStatus::Stalled;
            break;
        }
        if settings.adapt_rho && slow {
            let new_rho = (rho * settings.rho_factor).min(settings.rho_max);
            for ut in u.iter_mut() {
                *ut *= rho / new_rho;
            }
            rho = new_rho;
        }
        previous = worst;
    }
    assemble(task, &layout, x, z, u, rho, status, trace)
}

fn failure(f: SubproblemFailure) -> AdmmStatus {
    match f {
        SubproblemFailure::Infeasible => AdmmStatus::Infeasible,
        SubproblemFailure::Numerical => AdmmStatus::NumericalFailure,
    }
}

/// Lever of every finger slot at every step for locations `x`.
fn levers(task: &Task, layout: &Layout, x: &[Point2<f64>]) -> Vec<Vec<Vector3<f64>>> {
    layout
        .steps
        .iter()
        .enumerate()
        .map(|(t, s)| {
            s.fingers
                .iter()
                .map(|f| layout.lever(task, f.block, &x[f.block], t))
                .collect()
        })
        .collect()
}

/// G_t = Σ r_c × f_c + Σ r_e × f_e − τ_des at every step, by direct cross products.
fn torque_residuals(
    task: &Task,
    layout: &Layout,
    x: &[Point2<f64>],
    z: &[f64],
) -> Vec<Vector3<f64>> {
    (0..layout.steps.len())
        .map(|t| {
            let (fingers, ground) = layout.forces(t, z);
            let s = &layout.steps[t];
            let mut g = -task.wrenches[t].1;
            for (slot, f) in s.fingers.iter().zip(&fingers) {
                g += layout.lever(task, slot.block, &x[slot.block], t).cross(f);
            }
            for (slot, f) in s.ground.iter().zip(&ground) {
                g += slot.lever.cross(f);
            }
            g
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn assemble(
    task: &Task,
    layout: &Layout,
    x: Vec<Point2<f64>>,
    z: Vec<f64>,
    u: Vec<Vector3<f64>>,
    rho: f64,
    status: AdmmStatus,
    trace: Vec<IterationRecord>,
) -> AdmmSolution {
    let n_fingers = task.fingers.len();
    let steps = layout.steps.len();
    let mut finger_forces = vec![vec![Vector3::zeros(); n_fingers]; steps];
    let mut finger_locations = vec![vec![None; n_fingers]; steps];
    let mut ground_forces = Vec::with_capacity(steps);
    let mut force_residual: f64 = 0.0;
    for (t, s) in layout.steps.iter().enumerate() {
        let (fingers, ground) = layout.forces(t, &z);
        for (slot, f) in s.fingers.iter().zip(&fingers) {
            finger_forces[t][slot.finger] = *f;
            let region = task
                .region(layout.blocks[slot.block].region)
                .expect("checked");
            finger_locations[t][slot.finger] = Some(region.point(&x[slot.block]));
        }
        let total: Vector3<f64> = fingers.iter().chain(&ground).sum();
        force_residual = force_residual.max((total - task.wrenches[t].0).norm());
        ground_forces.push(ground);
    }
    let torque_residual = torque_residuals(task, layout, &x, &z)
        .iter()
        .map(|g| g.norm())
        .fold(0.0, f64::max);
    let warm = WarmStart {
        locations: layout
            .blocks
            .iter()
            .cloned()
            .zip(x.iter().map(|p| [p.x, p.y]))
            .collect(),
        duals: u.iter().map(|v| [v.x, v.y, v.z]).collect(),
        rho,
    };
    AdmmSolution {
        status,
        iterations: trace.len(),
        blocks: layout.blocks.clone(),
        locations: x,
        finger_forces,
        finger_locations,
        ground_forces,
        torque_residual,
        force_residual,
        rho,
        warm,
        trace,
    }
}

#[cfg(test)]
mod tests {
    //! Property test: for random locations and forces, the torque the ADMM's own matrices give
    //! (the z-update's B_t z and the x-update's Σ K uv + g₀) equals Σ r × f computed directly
    //! from the region geometry and the pose.
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn torque_maps_equal_direct_cross_products() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (name, text) in [
            ("SC", "3,0 3,2 3,2 3,2 3,2 3,2"),
            ("P", "1,0 1,5 1,5 1,5 1,5 1,5"),
            ("R", "0,0 1,0 1,2 1,2 1,2 1,2"),
        ] {
            let path = dir.join(format!("scenarios/primitives/{name}.toml"));
            let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
            let seq = ContactSequence::parse(text, 2).unwrap();
            let layout = Layout::new(&task, &seq);
            for _ in 0..20 {
                let x: Vec<Point2<f64>> = layout
                    .blocks
                    .iter()
                    .map(|_| Point2::new(rng.gen_range(-0.04..0.04), rng.gen_range(-0.04..0.04)))
                    .collect();
                let z: Vec<f64> = (0..layout.n).map(|_| rng.gen_range(-5.0..5.0)).collect();
                let levers = levers(&task, &layout, &x);
                for (t, (s, step_levers)) in layout.steps.iter().zip(&levers).enumerate() {
                    // Direct: r = R_t (c + t₁u + t₂v) from the raw region data.
                    let pose = &task.trajectory.steps[t].pose;
                    let mut direct = -task.wrenches[t].1;
                    for f in &s.fingers {
                        let b = &layout.blocks[f.block];
                        let region = &task.regions[b.region - 1];
                        let p = region.center.coords
                            + region.tangents[0] * x[f.block].x
                            + region.tangents[1] * x[f.block].y;
                        let force = Vector3::new(z[f.var], z[f.var + 1], z[f.var + 2]);
                        direct += (pose.rotation * p).cross(&force);
                    }
                    for g in &s.ground {
                        let force = match g.sliding {
                            Some(d) => d * z[g.var],
                            None => Vector3::new(z[g.var], z[g.var + 1], z[g.var + 2]),
                        };
                        direct += g.lever.cross(&force);
                    }
                    // z-update matrix.
                    let mut bz = -task.wrenches[t].1;
                    for (row, var, coeff) in zstep::torque_rows(&layout, step_levers, t) {
                        bz[row] += coeff * z[var];
                    }
                    // x-update affine map.
                    let (terms, g0) = xstep::affine_torque(&task, &layout, &z, t);
                    let kx = terms.iter().fold(g0, |acc, (b, k)| acc + k * x[*b].coords);
                    let scale = 1.0 + direct.norm();
                    assert!((bz - direct).norm() < 1e-12 * scale, "{name} t={t}: B z");
                    assert!((kx - direct).norm() < 1e-12 * scale, "{name} t={t}: K x");
                }
            }
        }
    }
}
