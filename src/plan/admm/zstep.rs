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
use std::collections::HashMap;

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

/// The exact inputs of one step's sub-problem, as bits: steps with equal keys have equal
/// solutions, so each distinct step is solved once (the static holds of a motion repeat).
fn step_key(
    task: &Task,
    layout: &Layout,
    levers: &[Vector3<f64>],
    u: &Vector3<f64>,
    t: usize,
) -> Vec<u64> {
    let s = &layout.steps[t];
    let mut key = Vec::with_capacity(64);
    let mut put = |v: &Vector3<f64>| key.extend(v.iter().map(|x| x.to_bits()));
    let (f, tau) = &task.wrenches[t];
    put(f);
    put(tau);
    put(u);
    for (slot, r) in s.fingers.iter().zip(levers) {
        put(r);
        put(&slot.normal);
        put(&slot.tangents[0]);
        put(&slot.tangents[1]);
    }
    for g in &s.ground {
        put(&g.lever);
        put(&g.sliding.unwrap_or(Vector3::repeat(f64::NAN)));
    }
    key.push(s.fingers.len() as u64);
    key
}

/// Solves the z-update. `levers[t][k]` is the lever of finger slot k at step t; `u` the scaled
/// duals; returns the force variables of every step.
pub(crate) fn solve(
    task: &Task,
    layout: &Layout,
    levers: &[Vec<Vector3<f64>>],
    u: &[Vector3<f64>],
    rho: f64,
    settings: &AdmmSettings,
) -> Result<Vec<f64>, SubproblemFailure> {
    // Distinct steps and where their variables go in the reduced problem: the step's force
    // variables, then its 3 torque variables w_t.
    let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut rep_of = Vec::with_capacity(u.len());
    let mut unique: Vec<(usize, usize)> = Vec::new(); // (step, offset)
    let mut n = 0;
    for t in 0..u.len() {
        let key = step_key(task, layout, &levers[t], &u[t], t);
        let k = *seen.entry(key).or_insert_with(|| {
            unique.push((t, n));
            n += layout.steps[t].vars.len() + 3;
            unique.len() - 1
        });
        rep_of.push(k);
    }
    let mut p = Triplets::with_capacity(n * 2);
    let q = vec![0.0; n];
    let mu_f = (1.0 - settings.friction_margin) * task.object.mu;
    let mu_g = (1.0 - settings.friction_margin) * task.ground.mu;
    let mut zero = Triplets::default();
    let mut nonneg = Triplets::default();
    let mut soc = Triplets::default();
    let (mut b_zero, mut b_nonneg, mut b_soc) = (Vec::new(), Vec::new(), Vec::new());
    for &(t, offset) in &unique {
        let s = &layout.steps[t];
        let local = |var: usize| offset + var - s.vars.start;
        // Force cost: Σ‖f_c‖² (+ a small weight on ground forces).
        for f in &s.fingers {
            for i in 0..3 {
                p.push(local(f.var) + i, local(f.var) + i, 2.0);
            }
        }
        for g in &s.ground {
            let len = if g.sliding.is_some() { 1 } else { 3 };
            for i in 0..len {
                let v = local(g.var) + i;
                p.push(v, v, 2.0 * settings.ground_force_weight);
            }
        }
        // Torque penalty through w_t = B_t z − c_t with c_t = τ_des − u_t: ρ/2‖w_t‖², and
        // s = c_t − (B_t z − w_t) = 0. Keeping P diagonal this way needs about half the
        // interior-point iterations of ρ BᵀB at large ρ (measured: 12 against 41 at ρ = 1e7).
        let w = offset + s.vars.len();
        for i in 0..3 {
            p.push(w + i, w + i, rho);
        }
        let row = b_zero.len();
        for (ri, vi, wi) in torque_rows(layout, &levers[t], t) {
            zero.push(row + ri, local(vi), wi);
        }
        for i in 0..3 {
            zero.push(row + i, w + i, -1.0);
        }
        b_zero.extend((task.wrenches[t].1 - u[t]).iter());
        // Force balance: s = f_des − A z = 0.
        let row = b_zero.len();
        for f in &s.fingers {
            for i in 0..3 {
                zero.push(row + i, local(f.var) + i, 1.0);
            }
        }
        for g in &s.ground {
            let v = local(g.var);
            match g.sliding {
                Some(dir) => (0..3).for_each(|i| zero.push(row + i, v, dir[i])),
                None => (0..3).for_each(|i| zero.push(row + i, v + i, 1.0)),
            }
        }
        b_zero.extend(task.wrenches[t].0.iter());
        // Bounds and floors: s = b − A z ≥ 0.
        for f in &s.fingers {
            for i in 0..3 {
                nonneg.push(b_nonneg.len(), local(f.var) + i, 1.0);
                b_nonneg.push(settings.max_force);
                nonneg.push(b_nonneg.len(), local(f.var) + i, -1.0);
                b_nonneg.push(settings.max_force);
            }
        }
        for g in &s.ground {
            // A sticking contact's cone already implies f_z ≥ 0.
            if g.sliding.is_none() && settings.min_ground_normal == 0.0 {
                continue;
            }
            let normal = local(g.var) + if g.sliding.is_some() { 0 } else { 2 };
            nonneg.push(b_nonneg.len(), normal, -1.0);
            b_nonneg.push(-settings.min_ground_normal);
        }
        // Cones: s = −A z ∈ SOC(3), s = (μ f_n, f·t₁, f·t₂) with f_n = −n·f.
        for f in &s.fingers {
            let (r, v) = (b_soc.len(), local(f.var));
            for i in 0..3 {
                soc.push(r, v + i, mu_f * f.normal[i]);
                soc.push(r + 1, v + i, -f.tangents[0][i]);
                soc.push(r + 2, v + i, -f.tangents[1][i]);
            }
            b_soc.extend([0.0; 3]);
        }
        for g in s.ground.iter().filter(|g| g.sliding.is_none()) {
            let (r, v) = (b_soc.len(), local(g.var));
            soc.push(r, v + 2, -mu_g);
            soc.push(r + 1, v, -1.0);
            soc.push(r + 2, v + 1, -1.0);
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
    let reduced = solve_conic(
        p.into_csc(n, n),
        &q,
        a.into_csc(m0 + m1 + m2, n),
        &b,
        &cones,
    )?;
    // Every step takes the forces of its representative.
    let mut z = vec![0.0; layout.n];
    for (s, &k) in layout.steps.iter().zip(&rep_of) {
        let offset = unique[k].1;
        z[s.vars.clone()].copy_from_slice(&reduced[offset..offset + s.vars.len()]);
    }
    Ok(z)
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
