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

use super::csc::Triplets;
use super::layout::Layout;
use super::zstep::{Conic, SubproblemFailure, solve_conic};
use crate::task::Task;
use clarabel::solver::SupportedConeT;
use nalgebra::{Matrix3x2, Point2, Vector3};

/// The torque of step t as an affine map of the block coordinates: (terms (block, K), g₀).
pub(crate) fn affine_torque(
    task: &Task,
    layout: &Layout,
    z: &[f64],
    t: usize,
) -> (Vec<(usize, Matrix3x2<f64>)>, Vector3<f64>) {
    let (fingers, ground) = layout.forces(t, z);
    let s = &layout.steps[t];
    let mut g0 = -task.wrenches[t].1;
    for (slot, f) in s.ground.iter().zip(&ground) {
        g0 += slot.lever.cross(f);
    }
    let mut terms = Vec::with_capacity(s.fingers.len());
    for (slot, f) in s.fingers.iter().zip(&fingers) {
        let centre = layout.lever(task, slot.block, &Point2::origin(), t);
        g0 += centre.cross(f);
        let k = -f.cross_matrix() * layout.lever_jacobian(task, slot.block, t);
        terms.push((slot.block, k));
    }
    (terms, g0)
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
    let mut p = Triplets::with_capacity(n * n);
    let mut q = vec![0.0; n];
    for (b, block) in layout.blocks.iter().enumerate() {
        let region = task.region(block.region).expect("checked sequence");
        let steps = block.steps.len() as f64;
        for i in 0..2 {
            p.push(2 * b + i, 2 * b + i, 2.0 * steps);
            q[2 * b + i] += 2.0 * steps * region.center.coords.dot(&region.tangents[i]);
        }
    }
    for (t, ut) in u.iter().enumerate() {
        let (terms, g0) = affine_torque(task, layout, z, t);
        let rhs = g0 + ut;
        for (bi, ki) in &terms {
            let lin = ki.transpose() * rhs * rho;
            for i in 0..2 {
                q[2 * bi + i] += lin[i];
            }
            for (bj, kj) in &terms {
                let block = ki.transpose() * kj * rho;
                for i in 0..2 {
                    for j in 0..2 {
                        p.push_upper(2 * bi + i, 2 * bj + j, block[(i, j)]);
                    }
                }
            }
        }
    }
    let mut a = Triplets::with_capacity(2 * n);
    let mut bvec = Vec::with_capacity(2 * n);
    for (b, block) in layout.blocks.iter().enumerate() {
        let region = task.region(block.region).expect("checked sequence");
        for i in 0..2 {
            a.push(bvec.len(), 2 * b + i, 1.0);
            bvec.push(region.half_size[i]);
            a.push(bvec.len(), 2 * b + i, -1.0);
            bvec.push(region.half_size[i]);
        }
    }
    let cones = [SupportedConeT::NonnegativeConeT(bvec.len())];
    let problem = Conic {
        p: p.into_csc(n, n),
        q: &q,
        a: a.into_csc(bvec.len(), n),
        b: &bvec,
        cones: &cones,
    };
    let x = solve_conic(problem, tolerance)?;
    Ok((0..nb)
        .map(|b| {
            let region = task
                .region(layout.blocks[b].region)
                .expect("checked sequence");
            // Interior-point answers sit a hair inside the box; clamp onto it exactly.
            Point2::new(
                x[2 * b].clamp(-region.half_size[0], region.half_size[0]),
                x[2 * b + 1].clamp(-region.half_size[1], region.half_size[1]),
            )
        })
        .collect())
}
