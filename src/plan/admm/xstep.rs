//! The x-update: a QP in the region coordinates of every block with the forces fixed.
//!
//! A block b (one finger on one region over a run of steps) has one location
//! p_b = c + T·uv_b on the object (T = [t₁ t₂], sticking), so its lever at step t is
//! r = R_t p_b and its torque r × f = −[f]× R_t (c + T uv_b): affine in uv. With
//! G_t(x) = Σ_b K_{t,b} uv_b + g₀_t the problem is
//!
//! minimise   Σ_b n_b ‖c + T uv_b‖² + ρ/2 Σ_t ‖G_t(x) + u_t‖²
//! subject to |uv_b,i| ≤ h_i                (the location stays in its region)
//!
//! with n_b the number of steps of block b (the ‖r‖² term of cost 4).

use super::csc::{Rows, Triplets};
use super::layout::Layout;
use super::zstep::{Conic, SubproblemFailure, solve_conic};
use crate::task::Task;
use clarabel::solver::SupportedConeT;
use nalgebra::{Matrix3x2, Point2, Vector3};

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

/// Solves the x-update; returns the new coordinates of every block.
pub(crate) fn solve(
    task: &Task,
    layout: &Layout,
    z: &[f64],
    u: &[Vector3<f64>],
    rho: f64,
    tolerance: f64,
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
    let bounds = region_bounds(task, layout);
    let m = bounds.b.len();
    let problem = Conic {
        p: cost.p.into_csc(n, n),
        q: cost.q,
        a: bounds.a.into_csc(m, n),
        b: bounds.b,
        cones: vec![SupportedConeT::NonnegativeConeT(m)],
    };
    let x = solve_conic(problem, tolerance)?;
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
