//! The conic problems of the ADMM's sub-problems in clarabel's terms, clarabel's runs on them,
//! and how far a point violates their constraints.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// How a sub-problem failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub(crate) enum SubproblemFailure {
    /// Clarabel proved the constraints infeasible.
    #[error("clarabel proved the sub-problem infeasible")]
    Infeasible,
    /// Clarabel stopped without a usable answer.
    #[error("clarabel stopped without a usable answer")]
    Numerical,
}

/// A conic problem min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ K, in clarabel's terms.
#[derive(Clone)]
pub(crate) struct Conic {
    /// Upper triangle of P.
    pub p: CscMatrix<f64>,
    /// Linear cost.
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint right-hand side.
    pub b: Vec<f64>,
    /// Cones of the rows of A, in order.
    pub cones: Vec<SupportedConeT<f64>>,
}

impl Conic {
    /// The largest violation of s = b − Ax ∈ K at `x`, in the units of b: |s| on zero-cone
    /// rows, −s on nonnegative rows, ‖s₁..‖ − s₀ on a second-order cone; infinite for another
    /// cone or a non-finite x.
    pub fn violation(&self, x: &[f64]) -> f64 {
        if !x.iter().all(|v| v.is_finite()) {
            return f64::INFINITY;
        }
        let mut s = self.b.clone();
        for (j, xj) in x.iter().enumerate() {
            for k in self.a.colptr[j]..self.a.colptr[j + 1] {
                s[self.a.rowval[k]] -= self.a.nzval[k] * xj;
            }
        }
        let (mut worst, mut row) = (0.0_f64, 0);
        for cone in &self.cones {
            let (m, v) = match *cone {
                SupportedConeT::ZeroConeT(m) => (
                    m,
                    s[row..row + m].iter().fold(0.0_f64, |w, v| w.max(v.abs())),
                ),
                SupportedConeT::NonnegativeConeT(m) => {
                    (m, s[row..row + m].iter().fold(0.0_f64, |w, v| w.max(-v)))
                }
                SupportedConeT::SecondOrderConeT(m) => {
                    let u = &s[row..row + m];
                    (m, u[1..].iter().map(|v| v * v).sum::<f64>().sqrt() - u[0])
                }
                _ => return f64::INFINITY,
            };
            worst = worst.max(v);
            row += m;
        }
        worst
    }
}

/// Runs clarabel with gap and feasibility tolerance `tolerance` and maps its status.
pub(crate) fn solve_conic(c: Conic, tolerance: f64) -> Result<Vec<f64>, SubproblemFailure> {
    solve_conic_dual(c, tolerance).map(|a| a.0)
}

/// [`solve_conic`], also answering clarabel's dual variables (one per row of A).
pub(crate) fn solve_conic_dual(
    c: Conic,
    tolerance: f64,
) -> Result<(Vec<f64>, Vec<f64>), SubproblemFailure> {
    match run(&c, tolerance)? {
        Run::Solved(x, z) => Ok((x, z)),
        Run::Unfinished(_) => Err(SubproblemFailure::Numerical),
    }
}

/// [`solve_conic`], where an iterate clarabel stopped on before its tolerances (insufficient
/// progress, iteration limit) is the answer too when it violates the constraints by at most
/// `violation` ([`Conic::violation`]). For a problem whose cost is flat along some direction
/// next to steep ones (the x-update's levers of opposed fingers: moving both along the face
/// leaves their torque, 10⁹ times costlier than the lever cost, as it was), the gap cannot
/// close in floating point while the iterate is feasible and as good as any.
pub(crate) fn solve_conic_within(
    c: Conic,
    tolerance: f64,
    violation: f64,
) -> Result<Vec<f64>, SubproblemFailure> {
    match run(&c, tolerance)? {
        Run::Solved(x, _) => Ok(x),
        Run::Unfinished(x) if c.violation(&x) <= violation => Ok(x),
        Run::Unfinished(_) => Err(SubproblemFailure::Numerical),
    }
}

/// How a clarabel run ended, where it did not fail outright.
enum Run {
    /// Solved to the tolerances (or clarabel's reduced ones): the primal and dual answers.
    Solved(Vec<f64>, Vec<f64>),
    /// Stopped early (insufficient progress, iteration or time limit) at this finite iterate.
    Unfinished(Vec<f64>),
}

/// Clarabel on `c` with gap and feasibility tolerance `tolerance`.
fn run(c: &Conic, tolerance: f64) -> Result<Run, SubproblemFailure> {
    let Conic { p, q, a, b, cones } = c;
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tolerance)
        .tol_gap_rel(tolerance)
        .tol_feas(tolerance)
        .build()
        .map_err(|_| SubproblemFailure::Numerical)?;
    let mut solver = DefaultSolver::new(p, q, a, b, cones, settings)
        .map_err(|_| SubproblemFailure::Numerical)?;
    solver.solve();
    let x = std::mem::take(&mut solver.solution.x);
    let finite = x.iter().all(|v| v.is_finite());
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved if finite => {
            Ok(Run::Solved(x, std::mem::take(&mut solver.solution.z)))
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(SubproblemFailure::Infeasible)
        }
        SolverStatus::InsufficientProgress
        | SolverStatus::MaxIterations
        | SolverStatus::MaxTime
            if finite =>
        {
            Ok(Run::Unfinished(x))
        }
        _ => Err(SubproblemFailure::Numerical),
    }
}

#[cfg(test)]
mod tests {
    //! Clarabel's unfinished iterates against the optimum found by enumerating the active sets
    //! of a box QP.
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// The x-update of two opposed fingers on a lifted cube at ρ = 10⁷ (MIXx2-1002018, sequence
    /// 0,0 1,0 1,2 …, second iteration), as the ADMM built it: the torque penalty is flat
    /// along moving both tips the same way, 10⁹ times steeper across.
    fn opposed_fingers() -> Conic {
        let p = CscMatrix::new(
            4,
            4,
            vec![0, 1, 3, 6, 10],
            vec![0, 0, 1, 0, 1, 2, 0, 1, 2, 3],
            vec![
                181401128411.73508,
                -2.3778416415150237e-7,
                138094824341.49423,
                -94788318859.2631,
                -1.6638516997414935e-7,
                181401128392.86398,
                -2.745793658307284e-7,
                138094824163.30853,
                -3.816094249486923e-7,
                138094824323.30862,
            ],
        );
        let a = CscMatrix::new(
            12,
            4,
            vec![0, 2, 6, 8, 12],
            vec![0, 1, 2, 3, 8, 9, 4, 5, 6, 7, 10, 11],
            vec![
                1.0,
                -1.0,
                1.0,
                -1.0,
                1.0,
                0.9999999999999999,
                1.0,
                -1.0,
                1.0,
                -1.0,
                -1.0,
                -0.9999999999999999,
            ],
        );
        let mut b = vec![0.04; 8];
        b.extend([-0.02, -0.019999999999999997, -0.02, -0.019999999999999997]);
        Conic {
            p,
            q: vec![
                9.603556144571433e-9,
                0.19207199960412133,
                2.4045076126653595e-9,
                0.1483557816306216,
            ],
            a,
            b,
            cones: vec![SupportedConeT::NonnegativeConeT(12)],
        }
    }

    /// P (full, symmetric) from its upper triangle.
    fn dense_p(c: &Conic) -> DMatrix<f64> {
        let n = c.q.len();
        let mut p = DMatrix::zeros(n, n);
        for j in 0..n {
            for k in c.p.colptr[j]..c.p.colptr[j + 1] {
                let i = c.p.rowval[k];
                p[(i, j)] = c.p.nzval[k];
                p[(j, i)] = c.p.nzval[k];
            }
        }
        p
    }

    fn objective(p: &DMatrix<f64>, q: &[f64], x: &[f64]) -> f64 {
        let x = DVector::from_column_slice(x);
        0.5 * x.dot(&(p * &x)) + DVector::from_column_slice(q).dot(&x)
    }

    /// The optimum over lo ≤ x ≤ hi: every choice of each variable at its lower bound, its
    /// upper bound or free, the free ones solving their rows of Px + q = 0; the best point
    /// that stays in the box.
    fn box_optimum(p: &DMatrix<f64>, q: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
        let n = q.len();
        let mut best: Option<(f64, Vec<f64>)> = None;
        for code in 0..3usize.pow(n as u32) {
            let side: Vec<usize> = (0..n).map(|i| code / 3usize.pow(i as u32) % 3).collect();
            let free: Vec<usize> = (0..n).filter(|&i| side[i] == 2).collect();
            let mut x: Vec<f64> = (0..n).map(|i| [lo[i], hi[i], 0.0][side[i]]).collect();
            if !free.is_empty() {
                let k = free.len();
                let m = DMatrix::from_fn(k, k, |r, c| p[(free[r], free[c])]);
                let rhs = DVector::from_fn(k, |r, _| {
                    -q[free[r]]
                        - (0..n)
                            .filter(|j| side[*j] != 2)
                            .map(|j| p[(free[r], j)] * x[j])
                            .sum::<f64>()
                });
                let Some(y) = m.lu().solve(&rhs) else {
                    continue;
                };
                free.iter().zip(y.iter()).for_each(|(&i, &v)| x[i] = v);
            }
            if (0..n).any(|i| x[i] < lo[i] - 1e-15 || x[i] > hi[i] + 1e-15) {
                continue;
            }
            let f = objective(p, q, &x);
            if best.as_ref().is_none_or(|(b, _)| f < *b) {
                best = Some((f, x));
            }
        }
        best.expect("the box is not empty").1
    }

    #[test]
    fn an_unfinished_feasible_iterate_is_as_good_as_the_box_optimum() {
        let c = opposed_fingers();
        // Clarabel stops short of its tolerances here (the reason for solve_conic_within).
        assert_eq!(
            solve_conic(c.clone(), 1e-8).err(),
            Some(SubproblemFailure::Numerical)
        );
        let x = solve_conic_within(c.clone(), 1e-8, 1e-5).expect("a feasible iterate");
        assert!(c.violation(&x) <= 1e-5, "{}", c.violation(&x));
        // The rows: |x_i| ≤ 0.04, x₁ ≤ −0.02 and x₃ ≥ 0.02 (the pinches).
        let (lo, hi) = ([-0.04, -0.04, -0.04, 0.02], [0.04, -0.02, 0.04, 0.04]);
        let p = dense_p(&c);
        let best = box_optimum(&p, &c.q, &lo, &hi);
        // Within the ADMM's location resolution (1e-5 m) of the optimum, and as cheap to 0.1 %.
        let off = x
            .iter()
            .zip(&best)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off <= 1e-5, "{x:?} vs {best:?}");
        let (f, f_best) = (objective(&p, &c.q, &x), objective(&p, &c.q, &best));
        assert!(
            f >= f_best - 1e-12 && f <= f_best * 1.001,
            "{f} vs {f_best}"
        );
    }

    #[test]
    fn violation_measures_each_kind_of_cone() {
        let c = Conic {
            p: CscMatrix::zeros((2, 2)),
            q: vec![0.0; 2],
            // Rows: x₀ = 1 (zero), 2 − x₁ ≥ 0 (nonnegative), (3, x₀, x₁) in the second-order cone.
            a: CscMatrix::new(
                5,
                2,
                vec![0, 2, 4],
                vec![0, 3, 1, 4],
                vec![1.0, -1.0, 1.0, -1.0],
            ),
            b: vec![1.0, 2.0, 3.0, 0.0, 0.0],
            cones: vec![
                SupportedConeT::ZeroConeT(1),
                SupportedConeT::NonnegativeConeT(1),
                SupportedConeT::SecondOrderConeT(3),
            ],
        };
        assert_eq!(c.violation(&[1.0, 2.0]), 0.0);
        assert!((c.violation(&[1.5, 0.0]) - 0.5).abs() < 1e-15);
        assert!((c.violation(&[1.0, 2.25]) - 0.25).abs() < 1e-15);
        assert!((c.violation(&[3.0, 4.0]) - 2.0).abs() < 1e-12);
        assert_eq!(c.violation(&[f64::NAN, 0.0]), f64::INFINITY);
    }
}
