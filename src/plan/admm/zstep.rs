//! The z-update: one conic QP in all contact forces with the contact locations fixed.
//!
//! minimise   Σₜ Σ_c ‖f_c(t)‖² + w_g Σₜ Σₑ ‖f_e(t)‖² + ρ/2 Σₜ ‖B_t z − τ_des(t) + u_t‖²
//! subject to Σ f_c + Σ f_e = f_des                 (force balance, 3a)
//!            ‖f_t‖ ≤ (1 − δ) μ f_n                 (finger cones, f_n = −n·f)
//!            ‖(f_x, f_y)‖ ≤ (1 − δ) μₑ f_z ,  f_z ≥ f_min     (sticking ground contacts)
//!            f = f_n (ẑ − μₑ ŝ), f_n ≥ f_min      (sliding ground contacts)
//!            |f_c,i| ≤ F_max                       (per-component finger force bound)
//! where B_t z = Σ r_c × f_c + Σ r_e × f_e is the torque for the fixed levers r. Every step is
//! independent given x and u, so each distinct step is a small problem of its own, solved
//! through its dual ([`dual`], where `dual_steps` is on and it answers, started at the step's
//! multipliers of the run's previous iteration) or by clarabel (an answer depends on the
//! step's inputs and that start alone, not on the other steps, the threads or other runs),
//! split over threads (`AdmmSettings::threads`); steps with equal inputs are
//! solved once, and the first iteration's steps are kept between the sequences of a problem
//! ([`StepSolutions`]).

use super::conic::{Conic, SubproblemFailure, solve_conic, solve_conic_dual};
use super::csc::{Rows, Triplets};
use super::layout::{FingerSlot, Layout, StepSlots};
use super::{AdmmSettings, dual};
use crate::pool;
use crate::task::Task;
use clarabel::solver::SupportedConeT;
use nalgebra::Vector3;
use std::collections::HashMap;
use std::sync::Mutex;

/// One entry of a step's torque map B_t: torque component `row` (0..3) gains `coeff` per unit
/// of force variable `var`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TorqueEntry {
    /// Torque component (x, y, z).
    pub row: usize,
    /// Force variable.
    pub var: usize,
    /// Lever-arm coefficient [m].
    pub coeff: f64,
}

/// The sparse torque map B_t of step t (B_t z is the torque) for finger levers `levers`.
pub(crate) fn torque_rows(layout: &Layout, levers: &[Vector3<f64>], t: usize) -> Vec<TorqueEntry> {
    let s = &layout.steps[t];
    let mut rows = Vec::with_capacity(9 * (s.fingers.len() + s.ground.len()));
    for (f, r) in s.fingers.iter().zip(levers) {
        cross_entries(r, f.var, None, &mut rows);
    }
    for g in &s.ground {
        cross_entries(&g.lever, g.var, g.sliding, &mut rows);
    }
    rows
}

/// Appends the entries of r × f to `rows`: f is the 3 variables from `var` on, or, with
/// `dir`, the single variable `var` times the direction `dir`.
pub(crate) fn cross_entries(
    r: &Vector3<f64>,
    var: usize,
    dir: Option<Vector3<f64>>,
    rows: &mut Vec<TorqueEntry>,
) {
    let k = r.cross_matrix();
    match dir {
        None => {
            for i in 0..3 {
                for j in 0..3 {
                    if k[(i, j)] != 0.0 {
                        rows.push(TorqueEntry {
                            row: i,
                            var: var + j,
                            coeff: k[(i, j)],
                        });
                    }
                }
            }
        }
        Some(d) => {
            let col = k * d;
            for i in 0..3 {
                rows.push(TorqueEntry {
                    row: i,
                    var,
                    coeff: col[i],
                });
            }
        }
    }
}

/// The exact inputs of one step's sub-problem, as bits: steps with equal keys have equal
/// solutions, so each distinct step is solved once (the static holds of a motion repeat).
/// The task's friction and the ADMM settings are not in it: they are one problem's.
fn step_key(inputs: &Inputs, t: usize) -> Vec<u64> {
    let s = &inputs.layout.steps[t];
    let (levers, u) = (&inputs.levers[t], &inputs.u[t]);
    let mut key = Vec::with_capacity(64);
    key.push(inputs.rho.to_bits());
    let mut put = |v: &Vector3<f64>| key.extend(v.iter().map(|x| x.to_bits()));
    let desired = &inputs.task.wrenches[t];
    put(&desired.force);
    put(&desired.torque);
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

/// Fewest distinct steps solved on a thread of its own.
const MIN_PART_STEPS: usize = 8;

/// A step's answer: its variables and the multipliers of its equality rows.
type StepAnswer = (Vec<f64>, Vec<f64>);

/// Most step solutions a [`StepSolutions`] keeps (about 1 kB each).
const MAX_KEPT_STEPS: usize = 50_000;

/// Solutions of z-update steps whose scaled dual is zero, by their [`step_key`]: the first
/// iteration of every run started cold, where the locations are the region centres and ρ its
/// initial value, so the steps of a mode that an earlier sequence of the same problem went
/// through are solved again exactly as then. A kept solution is the very answer a new solve
/// would give (each step is solved on its own), so keeping them changes no result. Valid for
/// one task and one set of ADMM settings.
#[derive(Debug, Default)]
pub struct StepSolutions {
    known: Mutex<HashMap<Vec<u64>, StepAnswer>>,
}

impl Clone for StepSolutions {
    fn clone(&self) -> Self {
        Self {
            known: Mutex::new(self.lock().clone()),
        }
    }
}

impl StepSolutions {
    /// The table, usable even if a thread panicked while holding it (it only ever holds
    /// finished solutions).
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<Vec<u64>, StepAnswer>> {
        self.known.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn get(&self, key: &[u64]) -> Option<StepAnswer> {
        self.lock().get(key).cloned()
    }

    /// Keeps `answer` for `key` while there is room.
    fn keep(&self, key: &[u64], answer: &StepAnswer) {
        let mut known = self.lock();
        if known.len() < MAX_KEPT_STEPS {
            known.insert(key.to_vec(), answer.clone());
        }
    }
}

/// What the z-update is built from.
struct Inputs<'a> {
    task: &'a Task,
    layout: &'a Layout,
    /// `levers[t][k]`: lever of finger slot k at step t [m].
    levers: &'a [Vec<Vector3<f64>>],
    /// Scaled duals per step [N·m].
    u: &'a [Vector3<f64>],
    /// Penalty ρ.
    rho: f64,
    settings: &'a AdmmSettings,
}

/// A distinct step, whose variables in the reduced vector start at `offset`: the step's
/// force variables, then its 3 torque variables w_t.
#[derive(Debug, Clone, Copy)]
struct DistinctStep {
    step: usize,
    offset: usize,
}

/// The reduced problem: each distinct step once, and which one every step takes its forces
/// from.
struct Reduction {
    distinct: Vec<DistinctStep>,
    /// The [`step_key`] of every distinct step.
    keys: Vec<Vec<u64>>,
    /// Per step, its index in `distinct`.
    copy_of: Vec<usize>,
    /// Number of variables of the reduced problem.
    n: usize,
}

impl Reduction {
    /// Groups the steps by their [`step_key`].
    fn new(inputs: &Inputs) -> Self {
        let layout = inputs.layout;
        let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut copy_of = Vec::with_capacity(inputs.u.len());
        let mut distinct: Vec<DistinctStep> = Vec::new();
        let mut keys = Vec::new();
        let mut n = 0;
        for t in 0..inputs.u.len() {
            let key = step_key(inputs, t);
            let k = *seen.entry(key).or_insert_with_key(|key| {
                distinct.push(DistinctStep { step: t, offset: n });
                keys.push(key.clone());
                n += width(layout, t);
                distinct.len() - 1
            });
            copy_of.push(k);
        }
        Self {
            distinct,
            keys,
            copy_of,
            n,
        }
    }

    /// The indices of the distinct steps in at most `threads` contiguous parts of at least
    /// [`MIN_PART_STEPS`] steps each, solved in parallel.
    fn parts(&self, threads: usize) -> Vec<std::ops::Range<usize>> {
        let len = self.distinct.len();
        let count = threads.min(len / MIN_PART_STEPS).max(1);
        let size = len.div_ceil(count).max(1);
        (0..len)
            .step_by(size)
            .map(|a| a..(a + size).min(len))
            .collect()
    }

    /// The force variables of every step from the solution of the reduced problem.
    fn expand(&self, layout: &Layout, reduced: &[f64]) -> Vec<f64> {
        let mut z = vec![0.0; layout.n];
        for (s, &k) in layout.steps.iter().zip(&self.copy_of) {
            let offset = self.distinct[k].offset;
            z[s.vars.clone()].copy_from_slice(&reduced[offset..offset + s.vars.len()]);
        }
        z
    }
}

/// Variables of step `t` in its sub-problem: its forces, then its 3 torque variables.
fn width(layout: &Layout, t: usize) -> usize {
    layout.steps[t].vars.len() + 3
}

/// The slots of a distinct step and where their variables sit in the reduced problem.
pub(crate) struct StepVars<'a> {
    pub slots: &'a StepSlots,
    pub offset: usize,
}

impl StepVars<'_> {
    /// Reduced-problem index of the layout's variable `var`.
    pub fn local(&self, var: usize) -> usize {
        self.offset + var - self.slots.vars.start
    }

    /// First of the step's 3 torque variables w_t.
    fn torque(&self) -> usize {
        self.offset + self.slots.vars.len()
    }
}

/// The reduced QP under construction: cost ½zᵀPz (q = 0) and three kinds of rows.
#[derive(Default)]
pub(crate) struct Qp {
    pub p: Triplets,
    pub zero: Rows,
    pub nonneg: Rows,
    pub soc: Rows,
}

impl Qp {
    /// Adds the cost and constraints of the distinct step `d`.
    fn add_step(&mut self, inputs: &Inputs, d: DistinctStep) {
        let t = d.step;
        let s = StepVars {
            slots: &inputs.layout.steps[t],
            offset: d.offset,
        };
        self.torque_penalty(inputs, &s, t);
        self.force_terms(inputs.task, &s, t, inputs.settings);
    }

    /// The force cost and every constraint of step `t`, whose variables are `s`: everything
    /// of the step but the torque penalty (none of it depends on the locations).
    fn force_terms(&mut self, task: &Task, s: &StepVars, t: usize, settings: &AdmmSettings) {
        self.force_cost(s, settings.ground_force_weight);
        self.force_constraints(task, s, t, settings);
    }

    /// Every constraint of step `t` on its forces `s`: balance, bounds, floors and cones.
    pub fn force_constraints(
        &mut self,
        task: &Task,
        s: &StepVars,
        t: usize,
        settings: &AdmmSettings,
    ) {
        self.force_balance(s, task.wrenches[t].force);
        let floor = ground_floor(settings, task.wrenches[t].force.z, s.slots.ground.len());
        self.force_bounds(s, settings, floor);
        self.friction_cones(s, Friction::narrowed(task, settings));
    }

    /// Σ‖f_c‖² (+ a small weight on ground forces).
    fn force_cost(&mut self, s: &StepVars, ground_weight: f64) {
        for f in &s.slots.fingers {
            for i in 0..3 {
                self.p.push(s.local(f.var) + i, s.local(f.var) + i, 2.0);
            }
        }
        for g in &s.slots.ground {
            let len = if g.sliding.is_some() { 1 } else { 3 };
            for i in 0..len {
                let v = s.local(g.var) + i;
                self.p.push(v, v, 2.0 * ground_weight);
            }
        }
    }

    /// The torque penalty through w_t = B_t z − c_t with c_t = τ_des − u_t: ρ/2‖w_t‖², and
    /// s = c_t − (B_t z − w_t) = 0. Keeping P diagonal this way needs about half the
    /// interior-point iterations of ρ BᵀB at large ρ.
    fn torque_penalty(&mut self, inputs: &Inputs, s: &StepVars, t: usize) {
        let w = s.torque();
        for i in 0..3 {
            self.p.push(w + i, w + i, inputs.rho);
        }
        let row = self.zero.next();
        for e in torque_rows(inputs.layout, &inputs.levers[t], t) {
            self.zero.a.push(row + e.row, s.local(e.var), e.coeff);
        }
        for i in 0..3 {
            self.zero.a.push(row + i, w + i, -1.0);
        }
        let c = inputs.task.wrenches[t].torque - inputs.u[t];
        self.zero.b.extend(c.iter());
    }

    /// Force balance (3a): s = f_des − A z = 0.
    fn force_balance(&mut self, s: &StepVars, f_des: Vector3<f64>) {
        let row = self.zero.next();
        for f in &s.slots.fingers {
            for i in 0..3 {
                self.zero.a.push(row + i, s.local(f.var) + i, 1.0);
            }
        }
        for g in &s.slots.ground {
            let v = s.local(g.var);
            match g.sliding {
                Some(dir) => (0..3).for_each(|i| self.zero.a.push(row + i, v, dir[i])),
                None => (0..3).for_each(|i| self.zero.a.push(row + i, v + i, 1.0)),
            }
        }
        self.zero.b.extend(f_des.iter());
    }

    /// Finger force bounds and ground normal floors `floor`: s = b − A z ≥ 0.
    fn force_bounds(&mut self, s: &StepVars, settings: &AdmmSettings, floor: f64) {
        let rows = &mut self.nonneg;
        for f in &s.slots.fingers {
            for i in 0..3 {
                rows.a.push(rows.next(), s.local(f.var) + i, 1.0);
                rows.b.push(settings.max_force);
                rows.a.push(rows.next(), s.local(f.var) + i, -1.0);
                rows.b.push(settings.max_force);
            }
        }
        for g in &s.slots.ground {
            // A sticking contact's cone already implies f_z ≥ 0.
            if g.sliding.is_none() && floor == 0.0 {
                continue;
            }
            let normal = s.local(g.var) + if g.sliding.is_some() { 0 } else { 2 };
            rows.a.push(rows.next(), normal, -1.0);
            rows.b.push(-floor);
        }
    }

    /// Friction cones: s = −A z ∈ SOC(3), s = (μ f_n, f·t₁, f·t₂) with f_n = −n·f for
    /// fingers, s = (μₑ f_z, f_x, f_y) for sticking ground contacts.
    fn friction_cones(&mut self, s: &StepVars, mu: Friction) {
        let rows = &mut self.soc;
        for f in &s.slots.fingers {
            finger_cone(rows, mu.finger, f, &[(s.local(f.var), 1.0)]);
        }
        for g in s.slots.ground.iter().filter(|g| g.sliding.is_none()) {
            let (r, v) = (rows.next(), s.local(g.var));
            rows.a.push(r, v + 2, -mu.ground);
            rows.a.push(r + 1, v, -1.0);
            rows.a.push(r + 2, v + 1, -1.0);
            rows.b.extend([0.0; 3]);
        }
    }

    /// The finished problem in `n` variables: zero rows, then nonnegative rows, then cones.
    pub fn into_conic(self, n: usize) -> Conic {
        let Qp {
            p,
            zero,
            nonneg,
            soc,
        } = self;
        let (m0, m1, m2) = (zero.b.len(), nonneg.b.len(), soc.b.len());
        let mut a = zero.a;
        a.append(nonneg.a, m0);
        a.append(soc.a, m0 + m1);
        let mut b = zero.b;
        b.extend(nonneg.b);
        b.extend(soc.b);
        let mut cones = vec![SupportedConeT::ZeroConeT(m0)];
        if m1 > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(m1));
        }
        cones.extend((0..m2 / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
        Conic {
            p: p.into_csc(n, n),
            q: vec![0.0; n],
            a: a.into_csc(m0 + m1 + m2, n),
            b,
            cones,
        }
    }
}

/// One finger cone on the force Σ cₖ·vₖ (`terms`: the first of 3 variables vₖ and its
/// factor cₖ): s = (μ f_n, f·t₁, f·t₂) ∈ SOC(3) with f_n = −n·f.
pub(crate) fn finger_cone(rows: &mut Rows, mu: f64, slot: &FingerSlot, terms: &[(usize, f64)]) {
    let r = rows.next();
    for &(v, c) in terms {
        for i in 0..3 {
            rows.a.push(r, v + i, c * mu * slot.normal[i]);
            rows.a.push(r + 1, v + i, -c * slot.tangents[0][i]);
            rows.a.push(r + 2, v + i, -c * slot.tangents[1][i]);
        }
    }
    rows.b.extend([0.0; 3]);
}

/// The least normal force of each of a step's `contacts` ground contacts: `min_ground_normal`,
/// but all of them together at most `ground_floor_share` of the vertical force `lift` [N] the
/// step needs from its contacts. Floors above an object's weight would make the fingers press
/// it down, which no sequence asked for (a light object held by one finger from above its
/// centre could then not balance the torque of that push).
fn ground_floor(settings: &AdmmSettings, lift: f64, contacts: usize) -> f64 {
    match contacts {
        0 => 0.0,
        n => {
            (settings.min_ground_normal).min(settings.ground_floor_share * lift.max(0.0) / n as f64)
        }
    }
}

/// Friction coefficients narrowed by the friction margins.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Friction {
    /// Finger on object, (1 − δ) μ.
    pub finger: f64,
    /// Object on ground, (1 − δ) μₑ.
    pub ground: f64,
}

impl Friction {
    /// The task's coefficients narrowed by the settings' margins.
    pub fn narrowed(task: &Task, settings: &AdmmSettings) -> Self {
        Self {
            finger: (1.0 - settings.friction_margin) * task.object.mu,
            ground: (1.0 - settings.ground_friction_margin) * task.ground.mu,
        }
    }
}

/// What the z-update's step solves start from.
pub(crate) struct Starts<'a> {
    /// The first-iteration steps solved before.
    pub kept: &'a StepSolutions,
    /// Per step, the multipliers of its equality rows in the run's previous iteration
    /// (replaced by this iteration's).
    pub multipliers: &'a mut Vec<Option<Vec<f64>>>,
}

/// Solves the z-update. `levers[t][k]` is the lever of finger slot k at step t; `u` the scaled
/// duals. Returns the force variables of every step.
pub(crate) fn solve(
    task: &Task,
    layout: &Layout,
    levers: &[Vec<Vector3<f64>>],
    u: &[Vector3<f64>],
    rho: f64,
    settings: &AdmmSettings,
    from: Starts,
) -> Result<Vec<f64>, SubproblemFailure> {
    let Starts {
        kept,
        multipliers: starts,
    } = from;
    starts.resize(u.len(), None);
    let inputs = Inputs {
        task,
        layout,
        levers,
        u,
        rho,
        settings,
    };
    let reduction = Reduction::new(&inputs);
    let solve_step = |k: usize| {
        let (d, key) = (reduction.distinct[k], &reduction.keys[k]);
        let first = u[d.step] == Vector3::zeros();
        if let Some(answer) = first.then(|| kept.get(key)).flatten() {
            return Ok(answer);
        }
        let mut qp = Qp::default();
        qp.add_step(&inputs, DistinctStep { offset: 0, ..d });
        let start = (!first).then(|| starts[d.step].as_deref()).flatten();
        let answer = solve_step_conic(qp.into_conic(width(layout, d.step)), settings, start)?;
        if first {
            kept.keep(key, &answer);
        }
        Ok(answer)
    };
    let parts = reduction.parts(settings.threads);
    type Part = Result<(Vec<f64>, Vec<Vec<f64>>), SubproblemFailure>;
    let solve_part = |part: &std::ops::Range<usize>| -> Part {
        let (mut z, mut ys) = (Vec::new(), Vec::new());
        for k in part.clone() {
            let (zk, yk) = solve_step(k)?;
            z.extend(zk);
            ys.push(yk);
        }
        Ok((z, ys))
    };
    let solved = pool::map(&parts, parts.len(), solve_part, |_, _| ());
    let mut reduced = Vec::with_capacity(reduction.n);
    let mut multipliers = Vec::with_capacity(reduction.distinct.len());
    for part in solved {
        let (z, ys) = part?;
        reduced.extend(z);
        multipliers.extend(ys);
    }
    for (start, &k) in starts.iter_mut().zip(&reduction.copy_of) {
        *start = Some(multipliers[k].clone());
    }
    Ok(reduction.expand(layout, &reduced))
}

/// [`solve`] with no multipliers from a previous iteration (as a run's first iteration).
#[cfg(test)]
pub(crate) fn solve_cold(
    task: &Task,
    layout: &Layout,
    levers: &[Vec<Vector3<f64>>],
    u: &[Vector3<f64>],
    rho: f64,
    settings: &AdmmSettings,
    kept: &StepSolutions,
) -> Result<Vec<f64>, SubproblemFailure> {
    let multipliers = &mut Vec::new();
    solve(
        task,
        layout,
        levers,
        u,
        rho,
        settings,
        Starts { kept, multipliers },
    )
}

/// Whether forces exist for the steps `steps` that satisfy the z-update's constraints (force
/// balance, cones, bounds, ground floors): the z-update is infeasible exactly when some step
/// has none, whatever the locations, duals and ρ, since the torque enters only its cost.
pub(crate) fn forces_exist(
    task: &Task,
    layout: &Layout,
    steps: std::ops::Range<usize>,
    settings: &AdmmSettings,
) -> Result<bool, SubproblemFailure> {
    let mut qp = Qp::default();
    let mut n = 0;
    if steps.clone().all(|t| layout.steps[t].vars.is_empty()) {
        // No forces at all: only a step that needs none can be met.
        return Ok(steps
            .into_iter()
            .all(|t| task.wrenches[t].force == Vector3::zeros()));
    }
    for t in steps {
        let slots = &layout.steps[t];
        let s = StepVars { slots, offset: n };
        qp.force_terms(task, &s, t, settings);
        n += slots.vars.len();
    }
    match solve_conic(qp.into_conic(n), settings.solver_tolerance) {
        Ok(_) => Ok(true),
        Err(SubproblemFailure::Infeasible) => Ok(false),
        Err(e) => Err(e),
    }
}

/// Solves a z-update step: by its dual ([`dual`], from `start`) where the settings ask for it
/// and it answers, else by clarabel. Answers the variables and the multipliers y of the
/// equality rows (Px + q = Eᵀy + …; clarabel writes Px + q + Aᵀz = 0, so y = −z there).
fn solve_step_conic(
    c: Conic,
    settings: &AdmmSettings,
    start: Option<&[f64]>,
) -> Result<StepAnswer, SubproblemFailure> {
    let tolerance = settings.solver_tolerance;
    match settings
        .dual_steps
        .then(|| dual::solve(&c, tolerance, start))
        .flatten()
    {
        Some(answer) => Ok(answer),
        None => {
            let rows = equality_rows(&c);
            let (x, z) = solve_conic_dual(c, tolerance)?;
            Ok((x, z[..rows].iter().map(|v| -v).collect()))
        }
    }
}

/// Rows of `c`'s zero cone (its first cone, where it has one).
fn equality_rows(c: &Conic) -> usize {
    match c.cones.first() {
        Some(SupportedConeT::ZeroConeT(k)) => *k,
        _ => 0,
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

    /// Dense per-step maps: Σf = F z, torque = B z, and the diagonal force-cost weights.
    struct DenseMaps {
        force: DMatrix<f64>,
        torque: DMatrix<f64>,
        weight: Vec<f64>,
    }

    fn dense_maps(
        layout: &Layout,
        levers: &[Vector3<f64>],
        settings: &AdmmSettings,
        t: usize,
    ) -> DenseMaps {
        let s = &layout.steps[t];
        let n = s.vars.len();
        let at = |v: usize| v - s.vars.start;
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
        DenseMaps {
            force: fmap,
            torque: bmap,
            weight,
        }
    }

    /// One dense constraint row: s = b − a·z.
    struct DenseRow {
        a: Vec<f64>,
        b: f64,
    }

    /// Dense constraint rows of one step, by cone kind.
    #[derive(Default)]
    struct DenseRows {
        zero: Vec<DenseRow>,
        nonneg: Vec<DenseRow>,
        soc: Vec<DenseRow>,
    }

    fn dense_rows(task: &Task, layout: &Layout, settings: &AdmmSettings, t: usize) -> DenseRows {
        let s = &layout.steps[t];
        let n = s.vars.len();
        let at = |v: usize| v - s.vars.start;
        let unit = |j: usize, x: f64| {
            let mut r = vec![0.0; n];
            r[j] = x;
            r
        };
        let row = |a: Vec<f64>, b: f64| DenseRow { a, b };
        let mut rows = DenseRows::default();
        let mu = task.object.mu * (1.0 - settings.friction_margin);
        // The floor written out again: min(f_min, share · f_z / contacts).
        let contacts = s.ground.len().max(1) as f64;
        let lift = task.wrenches[t].force.z.max(0.0);
        let floor = settings
            .min_ground_normal
            .min(settings.ground_floor_share * lift / contacts);
        for f in &s.fingers {
            for i in 0..3 {
                rows.nonneg
                    .push(row(unit(at(f.var) + i, 1.0), settings.max_force));
                rows.nonneg
                    .push(row(unit(at(f.var) + i, -1.0), settings.max_force));
            }
            for dir in [-f.normal * mu, f.tangents[0], f.tangents[1]] {
                let mut r = vec![0.0; n];
                for i in 0..3 {
                    r[at(f.var) + i] = -dir[i];
                }
                rows.soc.push(row(r, 0.0));
            }
        }
        for g in &s.ground {
            match g.sliding {
                Some(_) => rows.nonneg.push(row(unit(at(g.var), -1.0), -floor)),
                None => {
                    rows.nonneg.push(row(unit(at(g.var) + 2, -1.0), -floor));
                    let mu_g = task.ground.mu * (1.0 - settings.ground_friction_margin);
                    rows.soc.push(row(unit(at(g.var) + 2, -mu_g), 0.0));
                    rows.soc.push(row(unit(at(g.var), -1.0), 0.0));
                    rows.soc.push(row(unit(at(g.var) + 1, -1.0), 0.0));
                }
            }
        }
        rows
    }

    /// One step's QP by the second formulation: min ½zᵀPz + qᵀz over the step's variables.
    struct StepQp {
        p: DMatrix<f64>,
        q: nalgebra::DVector<f64>,
        rows: DenseRows,
    }

    impl StepQp {
        fn new(
            task: &Task,
            layout: &Layout,
            levers: &[Vector3<f64>],
            u: &Vector3<f64>,
            rho: f64,
            settings: &AdmmSettings,
            t: usize,
        ) -> Self {
            let maps = dense_maps(layout, levers, settings, t);
            let c = task.wrenches[t].torque - u;
            let bmap = &maps.torque;
            let p = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(maps.weight.clone()))
                + bmap.transpose() * bmap * rho;
            let q = -(bmap.transpose() * c) * rho;
            let mut rows = dense_rows(task, layout, settings, t);
            for i in 0..3 {
                let a = maps.force.row(i).iter().copied().collect();
                rows.zero.push(DenseRow {
                    a,
                    b: task.wrenches[t].force[i],
                });
            }
            Self { p, q, rows }
        }

        fn objective(&self, z: &[f64]) -> f64 {
            let z = nalgebra::DVector::from_column_slice(z);
            0.5 * z.dot(&(&self.p * &z)) + self.q.dot(&z)
        }

        fn solve(&self, tolerance: f64) -> Vec<f64> {
            let r = &self.rows;
            let (m0, m1, m2) = (r.zero.len(), r.nonneg.len(), r.soc.len());
            let all: Vec<&DenseRow> = r.zero.iter().chain(&r.nonneg).chain(&r.soc).collect();
            let a = DMatrix::from_fn(all.len(), self.q.len(), |i, j| all[i].a[j]);
            let mut cones = vec![SupportedConeT::ZeroConeT(m0)];
            if m1 > 0 {
                cones.push(SupportedConeT::NonnegativeConeT(m1));
            }
            cones.extend((0..m2 / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
            let problem = Conic {
                p: dense_to_csc(&self.p, true),
                q: self.q.iter().copied().collect(),
                a: dense_to_csc(&a, false),
                b: all.iter().map(|r| r.b).collect(),
                cones,
            };
            solve_conic(problem, tolerance).unwrap()
        }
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
                let levers = super::super::levers(&task, &layout, &x);
                let kept = StepSolutions::default();
                let z = solve_cold(&task, &layout, &levers, &u, rho, &settings, &kept).unwrap();
                for t in 0..layout.steps.len() {
                    let qp = StepQp::new(&task, &layout, &levers[t], &u[t], rho, &settings, t);
                    let zt = qp.solve(settings.solver_tolerance);
                    let s = &layout.steps[t];
                    // Both reach the same optimal value. The batched gap of 1e-11 is shared by
                    // all steps of the batch, so one step may be off by a few 1e-10.
                    let (ja, jb) = (qp.objective(&z[s.vars.clone()]), qp.objective(&zt));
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

    #[test]
    fn answers_do_not_depend_on_threads_or_kept_steps() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let path = dir.join("scenarios/primitives/SC.toml");
        let task = crate::scenario::Scenario::load(&path).unwrap().problem.task;
        let seq = ContactSequence::parse("5,0 5,2 5,2 5,2 5,2 5,2", 2).unwrap();
        let layout = Layout::new(&task, &seq);
        let x: Vec<Point2<f64>> = layout.blocks.iter().map(|_| Point2::origin()).collect();
        let levers = super::super::levers(&task, &layout, &x);
        // Zero duals in the first half (kept), random ones in the second (never kept).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let half = task.trajectory.len() / 2;
        let u: Vec<Vector3<f64>> = (0..task.trajectory.len())
            .map(|t| match t < half {
                true => Vector3::zeros(),
                false => Vector3::from_fn(|_, _| rng.gen_range(-1e-3..1e-3)),
            })
            .collect();
        let run = |threads: usize, kept: &StepSolutions| {
            let settings = AdmmSettings {
                threads,
                ..AdmmSettings::default()
            };
            solve_cold(&task, &layout, &levers, &u, 1e7, &settings, kept).unwrap()
        };
        let kept = StepSolutions::default();
        let alone = run(1, &StepSolutions::default());
        let first = run(2, &kept);
        let n_kept = kept.lock().len();
        assert!(n_kept > 0 && n_kept <= half, "{n_kept} kept");
        let again = run(2, &kept);
        assert_eq!(alone, first);
        assert_eq!(first, again);
    }
}
