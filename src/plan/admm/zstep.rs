//! The z-update: one conic QP in all contact forces with the contact locations fixed.
//!
//! minimise   Σₜ Σ_c ‖f_c(t)‖² + w_g Σₜ Σₑ ‖f_e(t)‖² + ρ/2 Σₜ ‖B_t z − τ_des(t) + u_t‖²
//! subject to Σ f_c + Σ f_e = f_des                 (force balance, 3a)
//!            ‖f_t‖ ≤ (1 − δ) μ f_n                 (finger cones, f_n = −n·f)
//!            ‖(f_x, f_y)‖ ≤ (1 − δ) μₑ f_z ,  f_z ≥ f_min     (sticking ground contacts)
//!            f = f_n (ẑ − μₑ ŝ), f_n ≥ f_min      (sliding ground contacts)
//!            |f_c,i| ≤ F_max                       (per-component finger force bound)
//! where B_t z = Σ r_c × f_c + Σ r_e × f_e is the torque for the fixed levers r. Every step is
//! independent given x and u, but all steps go to clarabel as one block-diagonal problem:
//! one factorisation pattern, one call per ADMM iteration.

use super::AdmmSettings;
use super::csc::Triplets;
use super::layout::Layout;
use crate::task::Task;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Vector3;

/// How a sub-problem failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SubproblemFailure {
    /// Clarabel proved the constraints infeasible.
    Infeasible,
    /// Clarabel stopped without a usable answer.
    Numerical,
}

/// Sparse torque map of one step: (row 0..3, variable, coefficient) with B_t z the torque.
pub(crate) fn torque_rows(
    layout: &Layout,
    levers: &[Vector3<f64>],
    t: usize,
) -> Vec<(usize, usize, f64)> {
    let s = &layout.steps[t];
    let mut rows = Vec::with_capacity(9 * (s.fingers.len() + s.ground.len()));
    let mut cross = |r: &Vector3<f64>, var: usize, dir: Option<Vector3<f64>>| {
        let k = r.cross_matrix();
        match dir {
            None => {
                for i in 0..3 {
                    for j in 0..3 {
                        if k[(i, j)] != 0.0 {
                            rows.push((i, var + j, k[(i, j)]));
                        }
                    }
                }
            }
            Some(d) => {
                let col = k * d;
                for i in 0..3 {
                    rows.push((i, var, col[i]));
                }
            }
        }
    };
    for (f, r) in s.fingers.iter().zip(levers) {
        cross(r, f.var, None);
    }
    for g in &s.ground {
        cross(&g.lever, g.var, g.sliding);
    }
    rows
}

/// Solves the z-update. `levers[t][k]` is the lever of finger slot k at step t; `u` the scaled
/// duals; returns the force variables.
pub(crate) fn solve(
    task: &Task,
    layout: &Layout,
    levers: &[Vec<Vector3<f64>>],
    u: &[Vector3<f64>],
    rho: f64,
    settings: &AdmmSettings,
) -> Result<Vec<f64>, SubproblemFailure> {
    let n = layout.n;
    let mut p = Triplets::with_capacity(n * 10);
    let mut q = vec![0.0; n];
    let mu_f = (1.0 - settings.friction_margin) * task.object.mu;
    let mu_g = (1.0 - settings.friction_margin) * task.ground.mu;
    let (mut zero, mut nonneg, mut soc) = (
        Triplets::default(),
        Triplets::default(),
        Triplets::default(),
    );
    let (mut b_zero, mut b_nonneg, mut b_soc) = (Vec::new(), Vec::new(), Vec::new());
    for (t, s) in layout.steps.iter().enumerate() {
        // Objective: force cost and the torque penalty ρ/2‖B z − c‖², c = τ_des − u.
        for f in &s.fingers {
            for i in 0..3 {
                p.push(f.var + i, f.var + i, 2.0);
            }
        }
        for g in &s.ground {
            let len = if g.sliding.is_some() { 1 } else { 3 };
            for i in 0..len {
                p.push(g.var + i, g.var + i, 2.0 * settings.ground_force_weight);
            }
        }
        let b = torque_rows(layout, &levers[t], t);
        let c = task.wrenches[t].1 - u[t];
        for &(ri, vi, wi) in &b {
            q[vi] -= rho * wi * c[ri];
            for &(rj, vj, wj) in &b {
                if ri == rj {
                    p.push_upper(vi, vj, rho * wi * wj);
                }
            }
        }
        // Force balance: s = f_des − A z = 0.
        let base = b_zero.len();
        for f in &s.fingers {
            for i in 0..3 {
                zero.push(base + i, f.var + i, 1.0);
            }
        }
        for g in &s.ground {
            match g.sliding {
                Some(dir) => (0..3).for_each(|i| zero.push(base + i, g.var, dir[i])),
                None => (0..3).for_each(|i| zero.push(base + i, g.var + i, 1.0)),
            }
        }
        b_zero.extend(task.wrenches[t].0.iter());
        // Bounds and floors: s = b − A z ≥ 0.
        for f in &s.fingers {
            for i in 0..3 {
                nonneg.push(b_nonneg.len(), f.var + i, 1.0);
                b_nonneg.push(settings.max_force);
                nonneg.push(b_nonneg.len(), f.var + i, -1.0);
                b_nonneg.push(settings.max_force);
            }
        }
        for g in &s.ground {
            let normal_var = if g.sliding.is_some() {
                g.var
            } else {
                g.var + 2
            };
            nonneg.push(b_nonneg.len(), normal_var, -1.0);
            b_nonneg.push(-settings.min_ground_normal);
        }
        // Cones: s = −A z ∈ SOC(3), s = (μ f_n, f·t₁, f·t₂).
        for f in &s.fingers {
            let r = b_soc.len();
            for i in 0..3 {
                soc.push(r, f.var + i, mu_f * f.normal[i]);
                soc.push(r + 1, f.var + i, -f.tangents[0][i]);
                soc.push(r + 2, f.var + i, -f.tangents[1][i]);
            }
            b_soc.extend([0.0; 3]);
        }
        for g in s.ground.iter().filter(|g| g.sliding.is_none()) {
            let r = b_soc.len();
            soc.push(r, g.var + 2, -mu_g);
            soc.push(r + 1, g.var, -1.0);
            soc.push(r + 2, g.var + 1, -1.0);
            b_soc.extend([0.0; 3]);
        }
    }
    let (m0, m1, m2) = (b_zero.len(), b_nonneg.len(), b_soc.len());
    let mut a = Triplets::with_capacity(0);
    for (rows, offset) in [(zero, 0), (nonneg, m0), (soc, m0 + m1)] {
        for (r, c, v) in rows.into_entries() {
            a.push(r + offset, c, v);
        }
    }
    let mut b = b_zero;
    b.extend(b_nonneg);
    b.extend(b_soc);
    let mut cones = vec![SupportedConeT::ZeroConeT(m0)];
    if m1 > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(m1));
    }
    cones.extend((0..m2 / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
    solve_conic(
        p.into_csc(n, n),
        &q,
        a.into_csc(m0 + m1 + m2, n),
        &b,
        &cones,
    )
}

/// Runs clarabel on min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ K and maps its status.
pub(crate) fn solve_conic(
    p: clarabel::algebra::CscMatrix<f64>,
    q: &[f64],
    a: clarabel::algebra::CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<Vec<f64>, SubproblemFailure> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|_| SubproblemFailure::Numerical)?;
    let mut solver = DefaultSolver::new(&p, q, &a, b, cones, settings)
        .map_err(|_| SubproblemFailure::Numerical)?;
    solver.solve();
    let x = solver.solution.x.clone();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved if x.iter().all(|v| v.is_finite()) => {
            Ok(x)
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(SubproblemFailure::Infeasible)
        }
        _ => Err(SubproblemFailure::Numerical),
    }
}
