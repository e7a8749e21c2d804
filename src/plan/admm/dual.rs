//! The z-update's step problems solved through their dual by a semismooth Newton method.
//!
//! A step problem is min Σ_g (p_g/2)‖x_g‖² + q_gᵀx_g subject to E x = e (force balance and the
//! torque rows, 6 rows) and x_g ∈ C_g, where the variables fall into disjoint groups g with one
//! weight p_g each: a finger force in its friction cone, a sticking ground force in its cone
//! above its normal floor, a sliding ground force's magnitude above its floor, a free torque
//! variable. For a multiplier y of the equality rows the Lagrangian separates, and each
//! group's minimiser is a projection, x_g(y) = Π_g((E_gᵀy − q_g)/p_g), in closed form. The
//! dual is then a differentiable concave function of the 6 numbers y whose gradient,
//! e − E x(y), is piecewise smooth; Newton's method on it with the projections' Jacobians (a
//! semismooth Newton method), a Levenberg–Marquardt term where the pieces switch and an exact
//! line search solves a balanced step (one whose torque the forces can apply, as in feasible
//! sequences) in a few iterations of 6 × 6 solves (1–5 on the slide, lift, turn and pivot, 9–11
//! on sliding with curvature), where clarabel's interior point takes 12–14
//! iterations on a 60-row system. At the answer the primal residual is below a thousandth of
//! the solver tolerance and x is the exact minimiser of the Lagrangian, so it is optimal.
//! Steps whose torque cannot be balanced need multipliers of 10⁶ and more, and mostly run out
//! of iterations.
//!
//! The finger forces' per-component bounds are not projected on: the problem is solved
//! without them, and the answer is taken if it meets them (then it is the bounded problem's
//! answer too, being feasible for it and optimal for a larger set); a bound it breaks is held
//! as an equality and the problem solved again (an active set, [`solve`]). Where that does
//! not settle, or the problem has another shape, or Newton stalls, [`solve`] answers `None`
//! and the caller asks clarabel. Its answer is the problem's optimum to the tolerance, wherever
//! Newton starts; the ADMM starts it at the step's multipliers of the previous iteration
//! (clarabel's where clarabel answered), which from the second iteration on answers most steps
//! of sequences off balance as well (about a third less time in the training-mode search).

use super::conic::Conic;
use clarabel::solver::SupportedConeT;

/// Newton iterations at most; the primitives' answered steps needed 1–11.
const MAX_ITERATIONS: usize = 20;

/// Evaluations of the dual at most (line searches included) before clarabel takes over.
const MAX_EVALUATIONS: usize = 60;

/// The same once bounds are held: with 60 a few more steps were answered but the held problems
/// that did not settle cost what the answered ones saved; with 15, one training-mode search took
/// 6–9 % less time than before the bounds were held (side-by-side runs on two days' hours).
const HELD_EVALUATIONS: usize = 15;

/// Range and factor of the regularisation θ (relative to the Hessian's bound).
const THETA_MIN: f64 = 1e-12;
const THETA_MAX: f64 = 1.0;
const THETA_FACTOR: f64 = 10.0;

/// The primal residual must end below this share of the solver tolerance.
const RESIDUAL_SHARE: f64 = 1e-3;

/// An orthonormal 3 × 3 matrix, row-major: a cone's frame (axis first).
type Frame = [[f64; 3]; 3];

/// How a group's variables are constrained.
#[derive(Debug, Clone)]
enum Set {
    /// One variable in [lo, hi].
    Interval { lo: f64, hi: f64 },
    /// Three variables x with u = Q x in {‖(u₁, u₂)‖ ≤ μ u₀, u₀ ≥ floor}.
    Cone { frame: Frame, mu: f64, floor: f64 },
}

/// A group of variables with one weight and one set.
#[derive(Debug, Clone)]
struct Group {
    /// Its variables (1 or 3), in order.
    vars: Vec<usize>,
    weight: f64,
    set: Set,
}

/// The problem: groups, the equality rows E x = e (dense, one row per equality) and the
/// bounds checked on the answer.
struct Problem {
    n: usize,
    q: Vec<f64>,
    groups: Vec<Group>,
    e_rows: Vec<Vec<f64>>,
    e: Vec<f64>,
    /// (variable, lo, hi) bounds of cone variables, checked on the answer.
    checked: Vec<(usize, f64, f64)>,
    /// Evaluations of the dual so far.
    evaluations: std::cell::Cell<usize>,
    /// Evaluations allowed.
    max_evaluations: usize,
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Problem {
    /// The problem of `c`, if it has this solver's shape.
    fn of(c: &Conic) -> Option<Self> {
        let n = c.q.len();
        let mut weight = vec![0.0; n];
        for (j, w) in weight.iter_mut().enumerate() {
            for k in c.p.colptr[j]..c.p.colptr[j + 1] {
                if c.p.rowval[k] != j {
                    return None;
                }
                *w += c.p.nzval[k];
            }
        }
        if weight.iter().any(|&w| w <= 0.0 || !w.is_finite()) {
            return None;
        }
        let (mut zero, mut nonneg, mut socs) = (0, 0, 0);
        for (i, cone) in c.cones.iter().enumerate() {
            match *cone {
                SupportedConeT::ZeroConeT(k) if i == 0 => zero = k,
                SupportedConeT::NonnegativeConeT(k) if socs == 0 && i <= 1 => nonneg = k,
                SupportedConeT::SecondOrderConeT(3) => socs += 1,
                _ => return None,
            }
        }
        if zero + nonneg + 3 * socs != c.b.len() {
            return None;
        }
        let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); c.b.len()];
        for j in 0..n {
            for k in c.a.colptr[j]..c.a.colptr[j + 1] {
                rows[c.a.rowval[k]].push((j, c.a.nzval[k]));
            }
        }
        // Bounds from the nonnegative rows: b − a x_j ≥ 0.
        let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]);
        for (row, b) in rows[zero..zero + nonneg].iter().zip(&c.b[zero..]) {
            let [(j, a)] = row[..] else { return None };
            if a > 0.0 {
                hi[j] = hi[j].min(b / a);
            } else {
                lo[j] = lo[j].max(b / a);
            }
        }
        let mut grouped = vec![false; n];
        let mut groups = Vec::new();
        let mut checked = Vec::new();
        for k in 0..socs {
            let first = zero + nonneg + 3 * k;
            if c.b[first..first + 3].iter().any(|&b| b != 0.0) {
                return None;
            }
            let mut vars: Vec<usize> = rows[first..first + 3]
                .iter()
                .flat_map(|r| r.iter().map(|e| e.0))
                .collect();
            vars.sort_unstable();
            vars.dedup();
            if vars.len() != 3 || vars.iter().any(|&v| grouped[v]) {
                return None;
            }
            // s = −A x = D Q x with D = diag(μ, 1, 1), Q orthonormal.
            let mut m = [[0.0; 3]; 3];
            for (i, row) in rows[first..first + 3].iter().enumerate() {
                for &(j, a) in row {
                    let col = vars.iter().position(|&v| v == j)?;
                    m[i][col] = -a;
                }
            }
            let mu = dot3(&m[0], &m[0]).sqrt();
            if mu <= 0.0 {
                return None;
            }
            let frame: Frame = [m[0].map(|v| v / mu), m[1], m[2]];
            for a in 0..3 {
                for b in 0..3 {
                    let target = f64::from(u8::from(a == b));
                    if (dot3(&frame[a], &frame[b]) - target).abs() > 1e-12 {
                        return None;
                    }
                }
            }
            let w = weight[vars[0]];
            if vars.iter().any(|&v| weight[v] != w) {
                return None;
            }
            // A lower bound on a variable that is the cone's axis is the cone's floor; other
            // bounds are checked on the answer.
            let mut floor = 0.0_f64;
            for (col, &v) in vars.iter().enumerate() {
                let axis = frame[0][col] == 1.0;
                if axis && lo[v] > 0.0 {
                    floor = floor.max(lo[v]);
                } else if lo[v] > f64::NEG_INFINITY && !(axis && lo[v] <= 0.0) {
                    checked.push((v, lo[v], f64::INFINITY));
                }
                if hi[v] < f64::INFINITY {
                    checked.push((v, f64::NEG_INFINITY, hi[v]));
                }
                grouped[v] = true;
            }
            groups.push(Group {
                vars,
                weight: w,
                set: Set::Cone { frame, mu, floor },
            });
        }
        for j in (0..n).filter(|&j| !grouped[j]) {
            groups.push(Group {
                vars: vec![j],
                weight: weight[j],
                set: Set::Interval {
                    lo: lo[j],
                    hi: hi[j],
                },
            });
        }
        let mut e_rows = vec![vec![0.0; n]; zero];
        for (dense, row) in e_rows.iter_mut().zip(&rows[..zero]) {
            for &(j, a) in row {
                dense[j] += a;
            }
        }
        Some(Self {
            n,
            q: c.q.clone(),
            groups,
            e_rows,
            e: c.b[..zero].to_vec(),
            checked,
            evaluations: std::cell::Cell::new(0),
            max_evaluations: MAX_EVALUATIONS,
        })
    }
}

/// The projection of `v` onto {‖(u₁, u₂)‖ ≤ μ u₀, u₀ ≥ floor} and its Jacobian.
fn project_cone(v: &[f64; 3], mu: f64, floor: f64) -> ([f64; 3], [[f64; 3]; 3]) {
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let r = v[1].hypot(v[2]);
    let (p, jac) = if r <= mu * v[0] {
        (*v, eye)
    } else if mu * r <= -v[0] {
        ([0.0; 3], [[0.0; 3]; 3])
    } else {
        // Onto the boundary ray through v's direction: a (1, μ ŵ), a = (v₀ + μ r)/(1 + μ²).
        let w = [v[1] / r, v[2] / r];
        let k = 1.0 + mu * mu;
        let a = (v[0] + mu * r) / k;
        let mut jac = [[0.0; 3]; 3];
        jac[0][0] = 1.0 / k;
        for i in 0..2 {
            jac[0][i + 1] = mu * w[i] / k;
            jac[i + 1][0] = mu * w[i] / k;
            for j in 0..2 {
                let outer = w[i] * w[j];
                let tangent = f64::from(u8::from(i == j)) - outer;
                jac[i + 1][j + 1] = mu * mu * outer / k + mu * a / r * tangent;
            }
        }
        ([a, mu * a * w[0], mu * a * w[1]], jac)
    };
    if p[0] >= floor {
        return (p, jac);
    }
    // Below the floor: onto the disc u₀ = floor, ‖u₁‖ ≤ μ floor.
    let (radius, r) = (mu * floor, v[1].hypot(v[2]));
    let mut jac = [[0.0; 3]; 3];
    if r <= radius {
        jac[1][1] = 1.0;
        jac[2][2] = 1.0;
        ([floor, v[1], v[2]], jac)
    } else {
        let w = [v[1] / r, v[2] / r];
        for i in 0..2 {
            for j in 0..2 {
                jac[i + 1][j + 1] = radius / r * (f64::from(u8::from(i == j)) - w[i] * w[j]);
            }
        }
        ([floor, radius * w[0], radius * w[1]], jac)
    }
}

/// Cholesky factor (lower, row-major, in place) of the symmetric `m` (k × k); false unless
/// positive definite.
fn cholesky(m: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let mut d = m[j * k + j];
        for i in 0..j {
            d -= m[j * k + i] * m[j * k + i];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        m[j * k + j] = d;
        for i in j + 1..k {
            let mut v = m[i * k + j];
            for l in 0..j {
                v -= m[i * k + l] * m[j * k + l];
            }
            m[i * k + j] = v / d;
        }
    }
    true
}

/// Solves L Lᵀ x = r in place for the factor of [`cholesky`].
fn cholesky_solve(l: &[f64], k: usize, r: &mut [f64]) {
    for i in 0..k {
        let v = r[i] - (0..i).map(|j| l[i * k + j] * r[j]).sum::<f64>();
        r[i] = v / l[i * k + i];
    }
    for i in (0..k).rev() {
        let v = r[i] - (i + 1..k).map(|j| l[j * k + i] * r[j]).sum::<f64>();
        r[i] = v / l[i * k + i];
    }
}

/// What the dual gives at one multiplier y.
struct DualPoint {
    /// The Lagrangian's minimiser x(y).
    x: Vec<f64>,
    /// Its gradient F(y) = E x(y) − e.
    gradient: Vec<f64>,
}

impl Problem {
    /// x(y) and the gradient of −g at y; with `hessian`, also the generalised Hessian
    /// Σ_g E_g J_g E_gᵀ (row-major, k × k).
    fn at(&self, y: &[f64], hessian: Option<&mut Vec<f64>>) -> DualPoint {
        self.evaluations.set(self.evaluations.get() + 1);
        let k = self.e.len();
        // Eᵀy.
        let mut ety = vec![0.0; self.n];
        for (row, yi) in self.e_rows.iter().zip(y) {
            for (t, a) in ety.iter_mut().zip(row) {
                *t += a * yi;
            }
        }
        let mut x = vec![0.0; self.n];
        let mut h = hessian;
        if let Some(h) = h.as_deref_mut() {
            h.clear();
            h.resize(k * k, 0.0);
        }
        for g in &self.groups {
            match &g.set {
                Set::Interval { lo, hi } => {
                    let j = g.vars[0];
                    let v = (ety[j] - self.q[j]) / g.weight;
                    x[j] = v.clamp(*lo, *hi);
                    if let Some(h) = h.as_deref_mut()
                        && v > *lo
                        && v < *hi
                    {
                        for a in 0..k {
                            for b in 0..k {
                                h[a * k + b] += self.e_rows[a][j] * self.e_rows[b][j] / g.weight;
                            }
                        }
                    }
                }
                Set::Cone { frame, mu, floor } => {
                    let c: [f64; 3] =
                        std::array::from_fn(|i| (ety[g.vars[i]] - self.q[g.vars[i]]) / g.weight);
                    let u: [f64; 3] = std::array::from_fn(|i| dot3(&frame[i], &c));
                    let (p, jac) = project_cone(&u, *mu, *floor);
                    for (col, &v) in g.vars.iter().enumerate() {
                        x[v] = (0..3).map(|i| frame[i][col] * p[i]).sum();
                    }
                    if let Some(h) = h.as_deref_mut() {
                        // E_g Qᵀ J Q E_gᵀ / p_g: with a = Q E_gᵀ (3 × k), Σ aᵀ J a.
                        let a: Vec<[f64; 3]> = (0..k)
                            .map(|r| {
                                std::array::from_fn(|i| {
                                    (0..3)
                                        .map(|col| frame[i][col] * self.e_rows[r][g.vars[col]])
                                        .sum()
                                })
                            })
                            .collect();
                        for r in 0..k {
                            let ja: [f64; 3] = std::array::from_fn(|i| dot3(&jac[i], &a[r]));
                            for s in 0..k {
                                h[s * k + r] += dot3(&a[s], &ja) / g.weight;
                            }
                        }
                    }
                }
            }
        }
        let mut gradient: Vec<f64> = self.e.iter().map(|v| -v).collect();
        for (gi, row) in gradient.iter_mut().zip(&self.e_rows) {
            *gi += row.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
        }
        DualPoint { x, gradient }
    }
}

impl Problem {
    /// The next multiplier from `y` (at `point`, Hessian `h`) along the regularised Newton
    /// direction (H + θ diag H₀) d = −F, and the share of the full step taken; `None` if the
    /// system is singular or the search runs out of evaluations.
    ///
    /// The step length minimises −g along d (exactly enough: the directional derivative
    /// F(y + td)·d, nondecreasing in t as −g is convex, ends within a tenth of its start's
    /// size). Newton's full step is taken where it does not overshoot; where groups change
    /// their piece along the way (a ground force leaving its floor multiplies the curvature
    /// by thousands) the best step can be 10⁻⁴ of it, found by regula falsi with the Illinois
    /// rule in a few evaluations.
    fn step(
        &self,
        y: &[f64],
        point: &DualPoint,
        h: &[f64],
        theta: f64,
        diag0: &[f64],
    ) -> Option<(Vec<f64>, f64)> {
        let k = y.len();
        let mut m = h.to_vec();
        for i in 0..k {
            m[i * k + i] += theta * diag0[i];
        }
        if !cholesky(&mut m, k) {
            return None;
        }
        let mut d: Vec<f64> = point.gradient.iter().map(|v| -v).collect();
        cholesky_solve(&m, k, &mut d);
        let along = |t: f64| -> (Vec<f64>, f64) {
            let trial: Vec<f64> = y.iter().zip(&d).map(|(a, b)| a + t * b).collect();
            let g = self.at(&trial, None).gradient;
            let slope = g.iter().zip(&d).map(|(a, b)| a * b).sum();
            (trial, slope)
        };
        let start: f64 = d.iter().zip(&point.gradient).map(|(a, b)| a * b).sum();
        if start >= 0.0 {
            return None;
        }
        let (trial, slope) = along(1.0);
        if slope <= 0.1 * start.abs() {
            return Some((trial, 1.0));
        }
        // Bracket the step within a factor of 100, then regula falsi (Illinois).
        let (mut lo, mut hi) = ((0.0, start), (1.0, slope));
        while lo.0 == 0.0 && hi.0 > 1e-20 && self.evaluations.get() < self.max_evaluations {
            let t = hi.0 * 0.01;
            let (trial, slope) = along(t);
            if slope.abs() <= 0.1 * start.abs() {
                return Some((trial, t));
            }
            if slope < 0.0 {
                lo = (t, slope);
            } else {
                hi = (t, slope);
            }
        }
        let mut last_low = None;
        while self.evaluations.get() < self.max_evaluations {
            let t = (lo.0 * hi.1 - hi.0 * lo.1) / (hi.1 - lo.1);
            let (trial, slope) = along(t);
            if slope.abs() <= 0.1 * start.abs() {
                return Some((trial, t));
            }
            let low = slope < 0.0;
            if low {
                lo = (t, slope);
            } else {
                hi = (t, slope);
            }
            // The end kept twice in a row counts half (Illinois), so both ends move.
            if last_low == Some(low) {
                if low {
                    hi.1 *= 0.5;
                } else {
                    lo.1 *= 0.5;
                }
            }
            last_low = Some(low);
        }
        None
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The multiplier of the problem without sets: H₀ y = e + E P⁻¹q, for `h0` = H₀.
fn cold_start(pr: &Problem, mut h0: Vec<f64>) -> Option<Vec<f64>> {
    let k = pr.e.len();
    let mut y: Vec<f64> = (0..k)
        .map(|a| {
            let shift: f64 = pr
                .groups
                .iter()
                .flat_map(|g| g.vars.iter().map(|&v| pr.e_rows[a][v] * pr.q[v] / g.weight))
                .sum();
            pr.e[a] + shift
        })
        .collect();
    if !cholesky(&mut h0, k) {
        return None;
    }
    cholesky_solve(&h0, k, &mut y);
    Some(y)
}

/// Rounds of the bound check at most: each adds the broken bounds as equalities and drops
/// the ones whose multiplier has the wrong sign; a problem not settled by then goes to clarabel.
const MAX_BOUND_ROUNDS: usize = 4;

/// A checked bound held as an equality: x_v = value, an upper bound or a lower one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    var: usize,
    value: f64,
    upper: bool,
}

/// Solves `c` (primal residual below a thousandth of `tolerance`, relative to the equality
/// data), or `None` where the problem is not of this shape or Newton's method did not
/// converge. Answers the minimiser and the multipliers of the equality rows; `start`, where
/// given (of the right length, finite), is where Newton starts: the multipliers of the same
/// step in the previous ADMM iteration, which its small changes of locations, duals and ρ move
/// little (a step of a sequence off balance needs multipliers of 10⁶ and more, which Newton
/// from the cold start reaches slowly or not at all).
///
/// The checked bounds (a finger force's components) by an active set: the problem is solved
/// without them; a broken one is then held as an equality x_v = bound and the problem solved
/// again from the multipliers so far, and a held one whose multiplier says the bound pulls
/// instead of pushes (y_v > 0 on an upper bound, < 0 on a lower one) is let go. Where no bound
/// is broken and every held one pushes, the answer meets the bounded problem's optimality
/// conditions (the held multipliers are its bound multipliers, complementary by construction),
/// so it is its optimum.
pub(crate) fn solve(
    c: &Conic,
    tolerance: f64,
    start: Option<&[f64]>,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let base = Problem::of(c)?;
    let k = base.e.len();
    let mut y = start
        .filter(|w| w.len() == k && w.iter().all(|v| v.is_finite()))
        .map(<[f64]>::to_vec);
    let mut held: Vec<Held> = Vec::new();
    for _ in 0..MAX_BOUND_ROUNDS {
        // The first round solves the problem itself (no copy on the common path).
        let holding;
        let pr = if held.is_empty() {
            &base
        } else {
            holding = base.holding(&held);
            &holding
        };
        let (x, answer) = newton(pr, tolerance, y.as_deref())?;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let pulling = |(i, h): (usize, &Held)| {
            let m = answer[k + i];
            if h.upper { m > 0.0 } else { m < 0.0 }
        };
        let kept: Vec<(usize, Held)> = held
            .iter()
            .enumerate()
            .filter(|&p| !pulling(p))
            .map(|(i, h)| (k + i, *h))
            .collect();
        let broken: Vec<Held> = base
            .checked
            .iter()
            .filter_map(|&(var, lo, hi)| {
                let slack = tolerance * (1.0 + lo.abs().min(hi.abs()));
                let held_here = held.iter().any(|h| h.var == var);
                if held_here {
                    None
                } else if x[var] > hi + slack {
                    Some(Held {
                        var,
                        value: hi,
                        upper: true,
                    })
                } else if x[var] < lo - slack {
                    Some(Held {
                        var,
                        value: lo,
                        upper: false,
                    })
                } else {
                    None
                }
            })
            .collect();
        if broken.is_empty() && kept.len() == held.len() {
            return Some((x, answer[..k].to_vec()));
        }
        let mut next: Vec<f64> = answer[..k].to_vec();
        next.extend(kept.iter().map(|&(row, _)| answer[row]));
        next.extend(broken.iter().map(|_| 0.0));
        held = kept.into_iter().map(|(_, h)| h).chain(broken).collect();
        y = Some(next);
    }
    None
}

impl Problem {
    /// The problem with `held` bounds as further equality rows (after the problem's own), with
    /// the smaller evaluation budget.
    fn holding(&self, held: &[Held]) -> Self {
        let mut pr = Self {
            n: self.n,
            q: self.q.clone(),
            groups: self.groups.clone(),
            e_rows: self.e_rows.clone(),
            e: self.e.clone(),
            checked: Vec::new(),
            evaluations: std::cell::Cell::new(0),
            max_evaluations: HELD_EVALUATIONS,
        };
        for h in held {
            let mut row = vec![0.0; self.n];
            row[h.var] = 1.0;
            pr.e_rows.push(row);
            pr.e.push(h.value);
        }
        pr
    }
}

/// Newton's method on the dual of `pr` from `start` (the cold start without one): the
/// Lagrangian's minimiser and the multipliers where the primal residual is below the target,
/// or `None`.
fn newton(pr: &Problem, tolerance: f64, start: Option<&[f64]>) -> Option<(Vec<f64>, Vec<f64>)> {
    let k = pr.e.len();
    // H₀ = Σ_g E_g E_gᵀ / p_g, the Hessian's bound (projections do not expand).
    let mut h0 = vec![0.0; k * k];
    for g in &pr.groups {
        for &v in &g.vars {
            for a in 0..k {
                for b in 0..k {
                    h0[a * k + b] += pr.e_rows[a][v] * pr.e_rows[b][v] / g.weight;
                }
            }
        }
    }
    let diag0: Vec<f64> = (0..k).map(|i| h0[i * k + i]).collect();
    let mut y = match start {
        Some(w) => w.to_vec(),
        None => cold_start(pr, h0)?,
    };
    let scale = inf_norm(&pr.e).max(1.0);
    let target = RESIDUAL_SHARE * tolerance * scale;
    let mut theta = THETA_MIN;
    let mut h = Vec::new();
    let mut point = pr.at(&y, Some(&mut h));
    for _ in 0..MAX_ITERATIONS {
        if inf_norm(&point.gradient) <= target {
            return Some((point.x, y));
        }
        // θ (Levenberg–Marquardt): where groups sit at a cone's apex or floor H is
        // singular; θ grows where the best step is a small share of Newton's and shrinks
        // where Newton's full step is taken, so steps near the answer are Newton's.
        let (next_y, share) = pr.step(&y, &point, &h, theta, &diag0)?;
        theta = if share == 1.0 {
            (theta / THETA_FACTOR).max(THETA_MIN)
        } else if share < 0.1 {
            (theta * THETA_FACTOR).min(THETA_MAX)
        } else {
            theta
        };
        y = next_y;
        point = pr.at(&y, Some(&mut h));
    }
    None
}

#[cfg(test)]
mod tests {
    //! The solver against clarabel on problems of the z-update's shape, and its projection
    //! against its definition.
    use super::*;
    use crate::plan::admm::conic::{solve_conic, solve_conic_dual};
    use crate::plan::admm::csc::{Rows, Triplets};
    use crate::plan::admm::zstep::Qp;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_projection_is_the_closest_point_and_its_jacobian_its_derivative() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for _ in 0..300 {
            let v = [
                rng.gen_range(-2.0..2.0),
                rng.gen_range(-2.0..2.0),
                rng.gen_range(-2.0..2.0),
            ];
            let (mu, floor) = (rng.gen_range(0.2..1.5), rng.gen_range(0.0..1.0));
            let (p, jac) = project_cone(&v, mu, floor);
            assert!(p[1].hypot(p[2]) <= mu * p[0] + 1e-12 && p[0] >= floor - 1e-12);
            // No point of the set among random ones is closer.
            let dist = |u: &[f64; 3]| (0..3).map(|i| (u[i] - v[i]).powi(2)).sum::<f64>();
            for _ in 0..200 {
                let u0 = floor + rng.gen_range(0.0..3.0);
                let (r, a) = (
                    mu * u0 * rng.gen_range(0.0..1.0f64).sqrt(),
                    rng.gen_range(0.0..6.3f64),
                );
                let u = [u0, r * a.cos(), r * a.sin()];
                assert!(
                    dist(&u) >= dist(&p) - 1e-12,
                    "{v:?}: {u:?} closer than {p:?}"
                );
            }
            // Central differences, 1e-6 (away from the pieces' seams, the Jacobian is exact).
            let h = 1e-6;
            for j in 0..3 {
                let (mut a, mut b) = (v, v);
                a[j] += h;
                b[j] -= h;
                let (pa, pb) = (project_cone(&a, mu, floor).0, project_cone(&b, mu, floor).0);
                for i in 0..3 {
                    let fd = (pa[i] - pb[i]) / (2.0 * h);
                    assert!(
                        (fd - jac[i][j]).abs() < 1e-5,
                        "{v:?} {i}{j}: {fd} vs {}",
                        jac[i][j]
                    );
                }
            }
        }
    }

    /// A random problem of the z-update's shape: `k` finger forces each in a cone about a
    /// random axis, bounded per component by `bound`; a sticking ground force in its cone
    /// above a floor; a sliding one above its floor; force balance and torque rows through 3
    /// variables of weight ρ. `balanced`: the rows' right-hand side is what some forces
    /// inside every set apply with no torque error (the steps of a feasible sequence), else
    /// random (a torque error that no forces remove).
    fn random_problem(rng: &mut impl Rng, k: usize, rho: f64, bound: f64, balanced: bool) -> Conic {
        use nalgebra::Vector3;
        let (ground, sliding) = (3 * k, 3 * k + 3);
        let torque = sliding + 1;
        let n = torque + 3;
        let mut p = Triplets::default();
        (0..3 * k).for_each(|v| p.push(v, v, 2.0));
        (ground..torque).for_each(|v| p.push(v, v, 2e-4));
        (torque..n).for_each(|v| p.push(v, v, rho));
        let slide = Vector3::new(-0.5, 0.2, 1.0);
        let ground_mu = 0.6;
        let floors = [rng.gen_range(0.0..1.0), rng.gen_range(0.0..1.0)];
        // Cones (axis, tangents, μ) of the fingers, and a point inside every set.
        let mut cones = Vec::new();
        let mut inside = vec![0.0; n];
        for f in 0..k {
            let mu = rng.gen_range(0.3..1.0);
            let axis =
                Vector3::new(rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), 1.0).normalize();
            let t1 = axis.cross(&Vector3::x()).normalize();
            let t2 = axis.cross(&t1);
            let (a, r, phi) = (
                rng.gen_range(0.0..1.5),
                rng.gen_range(0.0..0.9),
                rng.gen_range(0.0..6.3f64),
            );
            let force = axis * a + (t1 * phi.cos() + t2 * phi.sin()) * (r * mu * a);
            inside[3 * f..3 * f + 3].copy_from_slice(force.as_slice());
            cones.push((axis, t1, t2, mu));
        }
        let fz = floors[0] + rng.gen_range(0.0..3.0);
        let (r, phi) = (
            rng.gen_range(0.0..0.9) * ground_mu * fz,
            rng.gen_range(0.0..6.3f64),
        );
        inside[ground..ground + 3].copy_from_slice(&[r * phi.cos(), r * phi.sin(), fz]);
        inside[sliding] = floors[1] + rng.gen_range(0.0..2.0);
        let mut zero = Triplets::default();
        let mut rows = vec![vec![0.0; n]; 6];
        for i in 0..3 {
            (0..k).for_each(|f| rows[i][3 * f + i] = 1.0);
            rows[i][ground + i] = 1.0;
            rows[i][sliding] = slide[i];
        }
        for row in &mut rows[3..] {
            for v in row.iter_mut().take(sliding + 1) {
                *v = rng.gen_range(-0.05..0.05);
            }
        }
        (0..3).for_each(|i| rows[3 + i][torque + i] = -1.0);
        let mut bz = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            row.iter()
                .enumerate()
                .for_each(|(j, &a)| zero.push(i, j, a));
            bz.push(match balanced {
                true => row.iter().zip(&inside).map(|(a, x)| a * x).sum(),
                false if i < 3 => rng.gen_range(-2.0..2.0) + if i == 2 { 5.0 } else { 0.0 },
                false => rng.gen_range(-0.1..0.1),
            });
        }
        let (mut nonneg, mut bn) = (Triplets::default(), Vec::new());
        for v in 0..3 * k {
            for sign in [1.0, -1.0] {
                nonneg.push(bn.len(), v, sign);
                bn.push(bound);
            }
        }
        for (v, floor) in [ground + 2, sliding].into_iter().zip(floors) {
            nonneg.push(bn.len(), v, -1.0);
            bn.push(-floor);
        }
        let (mut soc, mut bs) = (Triplets::default(), Vec::new());
        for (f, (axis, t1, t2, mu)) in cones.iter().enumerate() {
            let r = bs.len();
            for j in 0..3 {
                soc.push(r, 3 * f + j, -mu * axis[j]);
                soc.push(r + 1, 3 * f + j, -t1[j]);
                soc.push(r + 2, 3 * f + j, -t2[j]);
            }
            bs.extend([0.0; 3]);
        }
        let r = bs.len();
        soc.push(r, ground + 2, -ground_mu);
        soc.push(r + 1, ground, -1.0);
        soc.push(r + 2, ground + 1, -1.0);
        bs.extend([0.0; 3]);
        let rows = |a, b| Rows { a, b };
        Qp {
            p,
            zero: rows(zero, bz),
            nonneg: rows(nonneg, bn),
            soc: rows(soc, bs),
        }
        .into_conic(n)
    }

    /// ½xᵀPx + qᵀx, from the CSC data.
    fn objective(c: &Conic, x: &[f64]) -> f64 {
        let mut v = c.q.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        for j in 0..x.len() {
            for k in c.p.colptr[j]..c.p.colptr[j + 1] {
                let i = c.p.rowval[k];
                let w = if i == j { 0.5 } else { 1.0 };
                v += w * c.p.nzval[k] * x[i] * x[j];
            }
        }
        v
    }

    /// `y` is feasible for `c`, no worse than clarabel's optimum `x` (so optimal) and within
    /// 1e-4 of it.
    fn assert_optimal(c: &Conic, x: &[f64], y: &[f64], trial: usize) {
        assert!(c.violation(y) < 1e-9, "trial {trial}: {}", c.violation(y));
        let (ours, theirs) = (objective(c, y), objective(c, x));
        assert!(
            ours <= theirs + 1e-9 * (1.0 + theirs.abs()),
            "trial {trial}"
        );
        let diff = x
            .iter()
            .zip(y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-4, "trial {trial}: {diff:e}\n{x:?}\n{y:?}");
    }

    #[test]
    fn agrees_with_clarabel_and_answers_balanced_steps() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        // (balanced, force bound): answered, declined.
        let mut counts = std::collections::HashMap::new();
        for trial in 0..400 {
            let (balanced, bound) = (trial % 2 == 0, if trial % 4 < 2 { 10.0 } else { 1.0 });
            let k = rng.gen_range(1..5);
            let rho = 10f64.powi(rng.gen_range(5..10));
            let c = random_problem(&mut rng, k, rho, bound, balanced);
            let reference = solve_conic(c.clone(), 1e-10);
            let entry = counts.entry((balanced, bound as u32)).or_insert((0, 0));
            match (reference, solve(&c, 1e-8, None).map(|a| a.0)) {
                (Ok(x), Some(y)) => {
                    assert_optimal(&c, &x, &y, trial);
                    entry.0 += 1;
                }
                (Ok(_), None) => entry.1 += 1,
                (Err(_), y) => assert!(y.is_none(), "trial {trial}: answered an infeasible one"),
            }
        }
        eprintln!("(balanced, bound): (answered, declined) {counts:?}");
        // Balanced steps within a 10 N bound are what feasible sequences solve: nearly all
        // are answered.
        let (answered, declined) = counts[&(true, 10)];
        assert!(answered >= 9 * (answered + declined) / 10, "{counts:?}");
    }

    /// Steps whose unbounded optimum breaks a finger force's bound (drawn again with bounds of
    /// 0.3–1 N where the same draw's optimum without bounds exceeds them), which were all left
    /// to clarabel before the bounds were held: answered with clarabel's optimum of the bounded
    /// problem. About a quarter are answered (28 of 106 with 15 evaluations per held problem,
    /// 31 with 600): in the others Newton's line searches do not settle on the problem with the
    /// held rows (why is not known), and clarabel answers them.
    #[test]
    fn broken_force_bounds_are_held_and_the_bounded_optimum_answered() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let (mut broken, mut answered) = (0, 0);
        for trial in 0..300 {
            let k = rng.gen_range(1..5);
            let rho = 10f64.powi(rng.gen_range(5..10));
            let bound = rng.gen_range(0.3..1.0);
            let free = random_problem(&mut rng.clone(), k, rho, 1e6, true);
            let c = random_problem(&mut rng, k, rho, bound, true);
            let Ok(unbounded) = solve_conic(free, 1e-10) else {
                continue;
            };
            if unbounded[..3 * k].iter().all(|v| v.abs() <= bound) {
                continue;
            }
            let Ok(reference) = solve_conic(c.clone(), 1e-10) else {
                continue;
            };
            broken += 1;
            if let Some((x, _)) = solve(&c, 1e-8, None) {
                assert_optimal(&c, &reference, &x, trial);
                answered += 1;
            }
        }
        eprintln!("bounds broken {broken}, answered {answered}");
        assert!(broken >= 50, "{broken}");
        assert!(answered >= broken / 4, "{answered} of {broken}");
    }

    /// Started where the ADMM starts it, at the multipliers of the same step before ρ grew
    /// tenfold, it answers the same optimum as clarabel, and more of the steps off balance
    /// than from its cold start (those need multipliers of 10⁶ and more).
    #[test]
    fn a_warm_start_answers_the_same_optimum() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let (mut warm_answered, mut cold_answered) = (0, 0);
        for trial in 0..200 {
            let k = rng.gen_range(1..5);
            let rho = 10f64.powi(rng.gen_range(6..10));
            let balanced = trial % 2 == 0;
            // The same draws at ρ and at 10ρ.
            let c0 = random_problem(&mut rng.clone(), k, rho, 10.0, balanced);
            let c = random_problem(&mut rng, k, 10.0 * rho, 10.0, balanced);
            let (Ok((_, duals)), Ok(reference)) =
                (solve_conic_dual(c0, 1e-10), solve_conic(c.clone(), 1e-10))
            else {
                continue;
            };
            let before: Vec<f64> = duals[..6].iter().map(|v| -v).collect();
            if let Some((x, _)) = solve(&c, 1e-8, Some(&before)) {
                assert_optimal(&c, &reference, &x, trial);
                warm_answered += 1;
            }
            cold_answered += usize::from(solve(&c, 1e-8, None).is_some());
        }
        eprintln!("answered: warm {warm_answered}, cold {cold_answered}");
        assert!(
            warm_answered > cold_answered,
            "{warm_answered} vs {cold_answered}"
        );
    }
}
