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
    let problem = Conic {
        p: p.into_csc(n, n),
        q: &q,
        a: a.into_csc(m0 + m1 + m2, n),
        b: &b,
        cones: &cones,
    };
    let reduced = solve_conic(problem, settings.solver_tolerance)?;
    // Every step takes the forces of its representative.
    let mut z = vec![0.0; layout.n];
    for (s, &k) in layout.steps.iter().zip(&rep_of) {
        let offset = unique[k].1;
        z[s.vars.clone()].copy_from_slice(&reduced[offset..offset + s.vars.len()]);
    }
    Ok(z)
}

/// A conic problem min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ K, in clarabel's terms.
pub(crate) struct Conic<'a> {
    /// Upper triangle of P.
    pub p: clarabel::algebra::CscMatrix<f64>,
    pub q: &'a [f64],
    pub a: clarabel::algebra::CscMatrix<f64>,
    pub b: &'a [f64],
    pub cones: &'a [SupportedConeT<f64>],
}

/// Runs clarabel with gap and feasibility tolerance `tolerance` and maps its status.
pub(crate) fn solve_conic(c: Conic, tolerance: f64) -> Result<Vec<f64>, SubproblemFailure> {
    let Conic { p, q, a, b, cones } = c;
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tolerance)
        .tol_gap_rel(tolerance)
        .tol_feas(tolerance)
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

#[cfg(test)]
mod tests {
    //! The z-update against a second formulation of the same QP: every step solved on its
    //! own, the torque penalty written as ρ/2‖Bz − c‖² = ½zᵀ(ρBᵀB)z − ρcᵀBz (no auxiliary
    //! variables, no merging of equal steps), constraints assembled from dense per-step rows.
    use super::*;
    use crate::plan::sequence::ContactSequence;
    use nalgebra::{DMatrix, Point2};
    use rand::{Rng, SeedableRng};

    fn dense_to_csc(m: &DMatrix<f64>, upper: bool) -> clarabel::algebra::CscMatrix<f64> {
        let mut t = Triplets::default();
        for c in 0..m.ncols() {
            for r in 0..m.nrows() {
                if !upper || r <= c {
                    t.push(r, c, m[(r, c)]);
                }
            }
        }
        t.into_csc(m.nrows(), m.ncols())
    }

    /// One step by the second formulation; returns the step's variables and a function
    /// giving the step's objective for any variables.
    fn solve_step(
        task: &Task,
        layout: &Layout,
        levers: &[Vector3<f64>],
        u: &Vector3<f64>,
        rho: f64,
        settings: &AdmmSettings,
        t: usize,
    ) -> (Vec<f64>, impl Fn(&[f64]) -> f64) {
        let s = &layout.steps[t];
        let n = s.vars.len();
        let at = |v: usize| v - s.vars.start;
        // Force and torque maps: Σf = F z, torque = B z.
        let mut fmap = DMatrix::zeros(3, n);
        let mut bmap = DMatrix::zeros(3, n);
        let mut weight = vec![2.0 * settings.ground_force_weight; n];
        for (f, r) in s.fingers.iter().zip(levers) {
            let k = r.cross_matrix();
            for i in 0..3 {
                weight[at(f.var) + i] = 2.0;
                fmap[(i, at(f.var) + i)] = 1.0;
                for j in 0..3 {
                    bmap[(i, at(f.var) + j)] = k[(i, j)];
                }
            }
        }
        for g in &s.ground {
            let k = g.lever.cross_matrix();
            let cols: Vec<(usize, Vector3<f64>)> = match g.sliding {
                Some(d) => vec![(at(g.var), d)],
                None => (0..3)
                    .map(|j| (at(g.var) + j, Vector3::ith(j, 1.0)))
                    .collect(),
            };
            for (col, dir) in cols {
                let torque = k * dir;
                for i in 0..3 {
                    fmap[(i, col)] = dir[i];
                    bmap[(i, col)] = torque[i];
                }
            }
        }
        let c = task.wrenches[t].1 - u;
        let p = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(weight))
            + bmap.transpose() * &bmap * rho;
        let q = -(bmap.transpose() * c) * rho;
        // Rows: balance (zero cone), finger bounds and sliding floors (nonneg), cones.
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
        for i in 0..3 {
            rows.push((fmap.row(i).iter().copied().collect(), task.wrenches[t].0[i]));
        }
        let mut nonneg: Vec<(Vec<f64>, f64)> = Vec::new();
        let mut cones: Vec<(Vec<f64>, f64)> = Vec::new();
        let unit = |j: usize, x: f64| {
            let mut r = vec![0.0; n];
            r[j] = x;
            r
        };
        let narrow = 1.0 - settings.friction_margin;
        let mu = task.object.mu * narrow;
        let floor = settings.min_ground_normal;
        for f in &s.fingers {
            for i in 0..3 {
                nonneg.push((unit(at(f.var) + i, 1.0), settings.max_force));
                nonneg.push((unit(at(f.var) + i, -1.0), settings.max_force));
            }
            let mut row = |dir: Vector3<f64>| {
                let mut r = vec![0.0; n];
                for i in 0..3 {
                    r[at(f.var) + i] = -dir[i];
                }
                cones.push((r, 0.0));
            };
            row(-f.normal * mu);
            row(f.tangents[0]);
            row(f.tangents[1]);
        }
        for g in &s.ground {
            match g.sliding {
                Some(_) => nonneg.push((unit(at(g.var), -1.0), -floor)),
                None => {
                    nonneg.push((unit(at(g.var) + 2, -1.0), -floor));
                    cones.push((unit(at(g.var) + 2, -task.ground.mu * narrow), 0.0));
                    cones.push((unit(at(g.var), -1.0), 0.0));
                    cones.push((unit(at(g.var) + 1, -1.0), 0.0));
                }
            }
        }
        let (m0, m1, m2) = (rows.len(), nonneg.len(), cones.len());
        rows.extend(nonneg);
        rows.extend(cones);
        let a = DMatrix::from_fn(rows.len(), n, |r, c| rows[r].0[c]);
        let b: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let mut k = vec![SupportedConeT::ZeroConeT(m0)];
        if m1 > 0 {
            k.push(SupportedConeT::NonnegativeConeT(m1));
        }
        k.extend((0..m2 / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
        let qv: Vec<f64> = q.iter().copied().collect();
        let problem = Conic {
            p: dense_to_csc(&p, true),
            q: &qv,
            a: dense_to_csc(&a, false),
            b: &b,
            cones: &k,
        };
        let z = solve_conic(problem, settings.solver_tolerance).unwrap();
        let objective = move |z: &[f64]| {
            let z = nalgebra::DVector::from_column_slice(z);
            0.5 * z.dot(&(&p * &z)) + q.dot(&z)
        };
        (z, objective)
    }

    #[test]
    fn batched_update_matches_per_step_solves_on_random_instances() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let cases = [
            ("S", "3,0 3,0 3,0 3,0 3,0 3,0"),
            ("R", "1,2 1,2 1,2 1,2 1,2 1,2"),
            ("P", "1,0 1,0 1,5 1,5 1,5 1,5"),
            ("L", "3,4 3,4 3,4 3,4 3,4 3,4"),
        ];
        // Both solves to a tighter tolerance than the default 1e-8, so that the comparison
        // measures the formulations rather than where the interior point stopped.
        let settings = AdmmSettings {
            solver_tolerance: 1e-11,
            ..AdmmSettings::default()
        };
        for (name, text) in cases {
            let path = dir.join(format!("scenarios/primitives/{name}.toml"));
            let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
            let seq = ContactSequence::parse(text, 2).unwrap();
            let layout = Layout::new(&task, &seq);
            for _ in 0..3 {
                // Random locations in the regions, random duals, random ρ.
                let x: Vec<Point2<f64>> = layout
                    .blocks
                    .iter()
                    .map(|_| Point2::new(rng.gen_range(-0.04..0.04), rng.gen_range(-0.04..0.04)))
                    .collect();
                let u: Vec<Vector3<f64>> = (0..task.trajectory.len())
                    .map(|_| Vector3::from_fn(|_, _| rng.gen_range(-1e-3..1e-3)))
                    .collect();
                let rho = 10f64.powf(rng.gen_range(2.0..5.0));
                let levers: Vec<Vec<Vector3<f64>>> = (0..layout.steps.len())
                    .map(|t| {
                        layout.steps[t]
                            .fingers
                            .iter()
                            .map(|f| layout.lever(&task, f.block, &x[f.block], t))
                            .collect()
                    })
                    .collect();
                let z = solve(&task, &layout, &levers, &u, rho, &settings).unwrap();
                for t in 0..layout.steps.len() {
                    let (zt, objective) =
                        solve_step(&task, &layout, &levers[t], &u[t], rho, &settings, t);
                    let s = &layout.steps[t];
                    // Both reach the same optimal value. The batched gap of 1e-11 is shared by
                    // all steps of the batch, so one step may be off by a few 1e-10.
                    let (ja, jb) = (objective(&z[s.vars.clone()]), objective(&zt));
                    assert!(
                        (ja - jb).abs() <= 1e-8 * (1.0 + ja.abs()),
                        "{name} step {t}: objective {ja} vs {jb}"
                    );
                    // Forces agree to the accuracy that gap allows: the objective's curvature
                    // is as low as the 1e-4 ground weight, so √(1e-8 / 1e-4) = 1e-2 N at
                    // worst in ground forces; finger forces (curvature 2) much closer.
                    for (a, b) in z[s.vars.clone()].iter().zip(&zt) {
                        assert!((a - b).abs() < 1e-3, "{name} step {t}: {a} vs {b}");
                    }
                }
            }
        }
    }
}
