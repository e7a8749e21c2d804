//! The x-update: a QP in the region coordinates of every block with the forces fixed.
//!
//! A block b (one finger on one region over a run of steps) has one location
//! p_b = c + T·uv_b on the object (T = [t₁ t₂], sticking), so its lever at step t is
//! r = R_t p_b and its torque r × f = −[f]× R_t (c + T uv_b): affine in uv. With
//! G_t(x) = Σ_b K_{t,b} uv_b + g₀_t the problem is
//!
//! minimise   Σ_b n_b ‖c + T uv_b‖² + ρ/2 Σ_t ‖G_t(x) + u_t‖²
//! subject to |uv_b,i| ≤ h_i                (the location stays in its region)
//!            ẑ·R_t(c + T uv_b) ≥ η ẑ_top   (a pinch holds the object from above its centre)
//!
//! with n_b the number of steps of block b (the ‖r‖² term of cost 4). The last rows apply at
//! the steps where fingers alone hold the object (no ground contact, two fingers or more), to
//! every finger whose region reaches above the centre of mass there: ẑ_top is the height of
//! the region's highest point above the centre, η = `AdmmSettings::pinch_height`. Two point
//! contacts cannot resist a turn about the line through them (no torsional friction), so a
//! pinch through the centre of mass holds the object in neutral balance about that line and
//! any disturbance turns it; from above, gravity turns it back (a pendulum).

use super::AdmmSettings;
use super::conic::{Conic, SubproblemFailure, solve_conic_within};
use super::csc::{Rows, Triplets};
use super::layout::Layout;
use crate::task::Task;
use clarabel::solver::SupportedConeT;
use nalgebra::{Matrix3x2, Point2, Vector3};

/// The world's up axis (gravity is −z).
const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// The torque of one step as an affine map of the block coordinates:
/// G_t(x) = Σ K_{t,b} uv_b + g₀_t.
#[derive(Debug, Clone)]
pub(crate) struct AffineTorque {
    /// One term per finger in contact.
    pub terms: Vec<BlockTerm>,
    /// The torque with every block at its region's centre, less τ_des [N·m].
    pub g0: Vector3<f64>,
}

/// One block's term K_{t,b} uv_b of an [`AffineTorque`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct BlockTerm {
    /// Block index in [`Layout::blocks`].
    pub block: usize,
    /// K_{t,b} = −[f]× R_t T [N].
    pub k: Matrix3x2<f64>,
}

/// The torque of step t as an affine map of the block coordinates, for forces `z`.
pub(crate) fn affine_torque(task: &Task, layout: &Layout, z: &[f64], t: usize) -> AffineTorque {
    let forces = layout.forces(t, z);
    let s = &layout.steps[t];
    let mut g0 = -task.wrenches[t].torque;
    for (slot, f) in s.ground.iter().zip(&forces.ground) {
        g0 += slot.lever.cross(f);
    }
    let mut terms = Vec::with_capacity(s.fingers.len());
    for (slot, f) in s.fingers.iter().zip(&forces.fingers) {
        let centre = layout.lever(task, slot.block, &Point2::origin(), t);
        g0 += centre.cross(f);
        let k = -f.cross_matrix() * layout.lever_jacobian(task, slot.block, t);
        terms.push(BlockTerm {
            block: slot.block,
            k,
        });
    }
    AffineTorque { terms, g0 }
}

/// Solves the x-update with pinches held `settings.pinch_height` of the way up their regions
/// (0: no such rows); returns the new coordinates of every block. Where clarabel stops short
/// of its tolerances, its iterate is the answer if it leaves the regions and pinches by at
/// most `location_tolerance` (the ADMM's own resolution of locations; see
/// [`solve_conic_within`]).
pub(crate) fn solve(
    task: &Task,
    layout: &Layout,
    z: &[f64],
    u: &[Vector3<f64>],
    rho: f64,
    settings: &AdmmSettings,
) -> Result<Vec<Point2<f64>>, SubproblemFailure> {
    let nb = layout.blocks.len();
    if nb == 0 {
        return Ok(Vec::new());
    }
    let n = 2 * nb;
    let mut cost = Quadratic {
        p: Triplets::with_capacity(n * n),
        q: vec![0.0; n],
    };
    cost.lever_cost(task, layout);
    cost.torque_penalty(task, layout, z, u, rho);
    let mut bounds = region_bounds(task, layout);
    if settings.pinch_height > 0.0 {
        pinch_rows(task, layout, settings.pinch_height, &mut bounds);
    }
    let m = bounds.b.len();
    let problem = Conic {
        p: cost.p.into_csc(n, n),
        q: cost.q,
        a: bounds.a.into_csc(m, n),
        b: bounds.b,
        cones: vec![SupportedConeT::NonnegativeConeT(m)],
    };
    let x = solve_conic_within(
        problem,
        settings.solver_tolerance,
        settings.location_tolerance,
    )?;
    Ok(clamp_into_regions(task, layout, &x))
}

/// The cost ½xᵀPx + qᵀx of the x-update under construction (P upper triangular).
struct Quadratic {
    p: Triplets,
    q: Vec<f64>,
}

impl Quadratic {
    /// Σ_b n_b ‖c + T uv_b‖² up to its constant: 2 n_b on the diagonal, 2 n_b cᵀtᵢ linear.
    fn lever_cost(&mut self, task: &Task, layout: &Layout) {
        for (b, block) in layout.blocks.iter().enumerate() {
            let region = task.region(block.region).expect("checked sequence");
            let steps = block.steps.len() as f64;
            for i in 0..2 {
                self.p.push(2 * b + i, 2 * b + i, 2.0 * steps);
                self.q[2 * b + i] += 2.0 * steps * region.center.coords.dot(&region.tangents[i]);
            }
        }
    }

    /// ρ/2 Σ_t ‖G_t(x) + u_t‖²: ρ KᵢᵀKⱼ blocks in P, ρ Kᵢᵀ(g₀ + u_t) in q.
    fn torque_penalty(
        &mut self,
        task: &Task,
        layout: &Layout,
        z: &[f64],
        u: &[Vector3<f64>],
        rho: f64,
    ) {
        for (t, ut) in u.iter().enumerate() {
            let AffineTorque { terms, g0 } = affine_torque(task, layout, z, t);
            let rhs = g0 + ut;
            for ti in &terms {
                let (bi, ki) = (ti.block, ti.k);
                let lin = ki.transpose() * rhs * rho;
                for i in 0..2 {
                    self.q[2 * bi + i] += lin[i];
                }
                for tj in &terms {
                    let block = ki.transpose() * tj.k * rho;
                    for i in 0..2 {
                        for j in 0..2 {
                            self.p
                                .push_upper(2 * bi + i, 2 * tj.block + j, block[(i, j)]);
                        }
                    }
                }
            }
        }
    }
}

/// The region boxes |uv_b,i| ≤ h_i as rows s = h_i ∓ uv_b,i ≥ 0.
fn region_bounds(task: &Task, layout: &Layout) -> Rows {
    let n = 2 * layout.blocks.len();
    let mut rows = Rows {
        a: Triplets::with_capacity(2 * n),
        b: Vec::with_capacity(2 * n),
    };
    for (b, block) in layout.blocks.iter().enumerate() {
        let region = task.region(block.region).expect("checked sequence");
        for i in 0..2 {
            rows.a.push(rows.next(), 2 * b + i, 1.0);
            rows.b.push(region.half_size[i]);
            rows.a.push(rows.next(), 2 * b + i, -1.0);
            rows.b.push(region.half_size[i]);
        }
    }
    rows
}

/// The rows ẑ·R_t(c + T uv_b) − η ẑ_top ≥ 0 of every finger block at the steps where fingers
/// alone hold the object, for regions that reach above the centre of mass there (a region
/// wholly at or below it supports the object from below and gets none).
/// Equal rows (a block's steps while the object only translates) are written once: repeated
/// rows make clarabel's interior point fail numerically.
fn pinch_rows(task: &Task, layout: &Layout, share: f64, rows: &mut Rows) {
    let mut written = std::collections::HashSet::new();
    for (b, block) in layout.blocks.iter().enumerate() {
        let region = task.region(block.region).expect("checked sequence");
        for t in block.steps.clone() {
            let s = &layout.steps[t];
            if !s.ground.is_empty() || s.fingers.len() < 2 {
                continue;
            }
            let centre = UP.dot(&layout.lever(task, b, &Point2::origin(), t));
            let slope = UP.transpose() * layout.lever_jacobian(task, b, t);
            let reach = slope[0].abs() * region.half_size[0] + slope[1].abs() * region.half_size[1];
            let top = centre + reach;
            if top <= 0.0 {
                continue;
            }
            // s = (centre − η top) + slope · uv ≥ 0, as s = b − A uv.
            let rhs = centre - share * top;
            let bits = [
                b as u64,
                slope[0].to_bits(),
                slope[1].to_bits(),
                rhs.to_bits(),
            ];
            if !written.insert(bits) {
                continue;
            }
            let row = rows.next();
            for i in 0..2 {
                rows.a.push(row, 2 * b + i, -slope[i]);
            }
            rows.b.push(rhs);
        }
    }
}

/// The block coordinates from the solver's answer, clamped onto their regions: interior-point
/// answers sit a hair inside the box.
fn clamp_into_regions(task: &Task, layout: &Layout, x: &[f64]) -> Vec<Point2<f64>> {
    (0..layout.blocks.len())
        .map(|b| {
            let region = task
                .region(layout.blocks[b].region)
                .expect("checked sequence");
            Point2::new(
                x[2 * b].clamp(-region.half_size[0], region.half_size[0]),
                x[2 * b + 1].clamp(-region.half_size[1], region.half_size[1]),
            )
        })
        .collect()
}
