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
//! Failing sequences end early: a mode whose forces cannot meet the z-update's constraints
//! ends the run before any iteration ([`forces`]); a run still far from balance at the largest
//! ρ tests its modes' torques on a convex relaxation and ends `Infeasible` when one cannot turn
//! the object closely enough for any plan through it to be feasible ([`relaxation`]); and a run
//! at the largest ρ whose torque residuals no longer change ends as `Stalled`
//! ([`AdmmSettings::fixed_point_window`]). What one run learns about modes holds for every
//! sequence of the problem and is kept in a [`Memory`] ([`ModeVerdicts`]).

mod conic;
mod csc;
mod dual;
mod forces;
mod layout;
mod relaxation;
pub mod starts;
mod verdicts;
mod xstep;
mod zstep;

pub use layout::Block;
pub(crate) use verdicts::ModeTest;
pub use verdicts::ModeVerdicts;
pub use zstep::StepSolutions;

use crate::plan::sequence::ContactSequence;
use crate::settings::{Invalid, at_least_one, non_negative, positive, require};
use crate::task::Task;
use conic::SubproblemFailure;
use layout::Layout;
use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// ADMM settings, the `[planner.admm]` table of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmmSettings {
    /// Initial penalty ρ on the torque coupling (default 1e7, chosen on hand-picked feasible
    /// sequences of the five Table II primitives: fewest iterations).
    pub rho: f64,
    /// Adapt ρ (default true): as in augmented-Lagrangian methods, ρ grows by `rho_factor`
    /// whenever an iteration fails to shrink the torque residual by the factor `decrease`.
    /// (Not residual balancing: the dual residual is ρ times the torque scale, so balancing
    /// drives ρ down.)
    pub adapt_rho: bool,
    /// Required shrink factor of the torque residual per iteration (default 0.25).
    pub decrease: f64,
    /// Factor ρ grows by (default 10).
    pub rho_factor: f64,
    /// Largest ρ (default 1e9).
    pub rho_max: f64,
    /// Iterations in a row at the largest ρ without enough decrease before giving up as
    /// `Stalled` (default 25): some sequences balance only slowly, and giving them up early
    /// leaves plans off balance and far from the goal (`tests/behaviour/admm_stall.rs`).
    pub stall_iterations: usize,
    /// Iterations in a row at the largest ρ whose torque residuals (every step's G_t, as one
    /// vector) changed by less than `fixed_point_change` of their size before the run ends as
    /// `Stalled`, or 0 for no such test (default 3). The run is then at a fixed point with the
    /// torque off balance: the dual u grows by the same G every iteration, the signature of a
    /// problem without a balanced solution for these locations (as in convex ADMM, where the
    /// successive dual differences converge to a certificate of infeasibility), and the wrench
    /// the forces apply, which is all the verdict (D) depends on, is what further iterations
    /// would leave. Residuals that plateau and later drop to tolerance keep changing by 5–50 %
    /// an iteration while they wait (`tests/behaviour/admm_stall.rs`), so they are not cut.
    pub fixed_point_window: usize,
    /// Largest relative change ‖G − G_prev‖/‖G‖ of an iteration counted by
    /// `fixed_point_window` (default 1e-3).
    pub fixed_point_change: f64,
    /// Stop at the first iterate whose torque residual is within tolerance even if the
    /// locations are still moving (default true): the search needs feasibility, not the
    /// cheapest locations, and with ρ large the locations settle slowly.
    pub stop_when_feasible: bool,
    /// Iteration limit (default 50).
    pub max_iterations: usize,
    /// Stop when every step's torque residual ‖G_t‖ is below this [N·m] (default 1e-6: a
    /// steady 1e-6 N·m turns the paper's cube less than 0.2° in 2.4 s, SPEC §2).
    pub torque_tolerance: f64,
    /// … and no location moved more than this in the last iteration [m] (default 1e-5). Also
    /// the most an x-update's iterate that clarabel did not finish may leave the regions and
    /// pinch rows by and still be taken (`xstep::solve`).
    pub location_tolerance: f64,
    /// Finger forces are kept in cones narrowed to (1 − margin)·μ (default 0.3, chosen from
    /// simulations; 0 is the paper's problem). What the margin leaves is the fingertips'
    /// reserve for the impedance controller's corrections in simulation (0.5 turns the shipped
    /// R within 0.1° on Rapier instead of 10°, but not the campaign's variants: see
    /// `reports/campaigns/history.md`).
    pub friction_margin: f64,
    /// Ground forces are kept in cones narrowed to (1 − margin)·μₑ (default 0.3; 0 is the
    /// paper's problem).
    pub ground_friction_margin: f64,
    /// Least normal force of every ground contact [N] (default 1, chosen from simulations;
    /// 0 is the paper's problem).
    pub min_ground_normal: f64,
    /// The ground floors of a step together take at most this share of the vertical force
    /// its contacts must supply (default 0.85, which leaves the 0.5 kg cube's 1 N floors as
    /// they are): a light object is not pressed down by the fingers to meet them.
    pub ground_floor_share: f64,
    /// Bound on every component of a finger force [N] (default 10).
    pub max_force: f64,
    /// After the ADMM, the plan's finger forces get internal forces between touching fingers
    /// until each uses at most this share of its friction cone, |f_t| ≤ u·μ·f_n, where the
    /// force bound allows (default 0.5; 1 keeps the ADMM's forces; see `plan::squeeze`).
    pub grip_utilisation: f64,
    /// After the ADMM, a feasible plan's contact locations roll with the fingertips: a tip
    /// that sticks rolls over the face as its finger's last link turns against the object, and
    /// the finger forces are corrected to keep each step's torque there (default true; false
    /// keeps every location where the ADMM put it; see `plan::roll`).
    pub roll_tips: bool,
    /// Where fingers alone hold the object (no ground contact, two fingers or more), every
    /// finger whose region reaches above the centre of mass touches at least this share of the
    /// way from the centre's height to the region's top (default 0.5; 0 is the paper's
    /// problem): two point contacts cannot resist a turn about the line through them, and a
    /// line above the centre of mass makes gravity turn the object back (see `xstep`).
    pub pinch_height: f64,
    /// Solve each z-update step through its dual first (default true; see `dual`: a
    /// semismooth Newton method on the 6 multipliers of its force and torque rows, 4–6 times
    /// faster than clarabel on the steps of balanced modes), clarabel where that declines
    /// (another shape, a force bound that binds, no convergence in 20 iterations); false
    /// solves every step with clarabel.
    pub dual_steps: bool,
    /// Gap and feasibility tolerance of every clarabel solve (default 1e-8, clarabel's own;
    /// tighter costs time for no change in D).
    pub solver_tolerance: f64,
    /// Threads of the z-update (default 2, this project's machines' cores): its steps are
    /// independent problems, split into this many parts of at least 8 steps solved in
    /// parallel. The answers do not depend on it.
    pub threads: usize,
    /// Weight of ‖f_e‖² for ground forces, which cost 4 leaves free; a small value makes the
    /// z-update strictly convex (default 1e-4).
    pub ground_force_weight: f64,
    /// Test the torques of a run's modes on a convex relaxation once its torque residual is
    /// above `torque_test_residual` after an iteration and shrank by less than `decrease` in it
    /// (default true; see `relaxation`). The
    /// test decides nothing a run could change: a mode that fails it admits no feasible plan.
    pub torque_test: bool,
    /// See `torque_test` [N·m] (default 1e-3, a thousand times `torque_tolerance`: runs that
    /// balance within a few iterations are not held up).
    pub torque_test_residual: f64,
    /// Runs from other contact locations after a run whose solution the score finds
    /// infeasible, up to this many, until one is feasible (default 0: one run from the regions'
    /// centres). The split is biconvex, so a run ends at a stationary point that depends on
    /// where its locations start: from the centres a finger's lever is short and a rotation's
    /// run can stall far from balance where a start nearer an edge balances (see
    /// [`starts`]). Each restart costs up to a whole run.
    pub restarts: usize,
    /// Iterations of each restart's probe (default 5): the restarts race, every start run this
    /// far (in 5 iterations ρ can reach its largest value and spend two iterations there),
    /// then only the `restart_finalists` probes whose integrated motions stayed closest to the
    /// desired one go on (and a probe feasible when cut short, to keep its end if better). A
    /// value of `max_iterations` or more runs every restart to its end, in turn.
    pub restart_probe_iterations: usize,
    /// Probes that go on to their end after the race (default 3).
    pub restart_finalists: usize,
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
            fixed_point_window: 3,
            fixed_point_change: 1e-3,
            stop_when_feasible: true,
            max_iterations: 50,
            torque_tolerance: 1e-6,
            location_tolerance: 1e-5,
            friction_margin: 0.3,
            ground_friction_margin: 0.3,
            min_ground_normal: 1.0,
            ground_floor_share: 0.85,
            max_force: 10.0,
            grip_utilisation: 0.5,
            roll_tips: true,
            pinch_height: 0.5,
            dual_steps: true,
            solver_tolerance: 1e-8,
            threads: 2,
            ground_force_weight: 1e-4,
            torque_test: true,
            torque_test_residual: 1e-3,
            restarts: 0,
            restart_probe_iterations: 5,
            restart_finalists: 3,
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
        at_least_one("restart_probe_iterations", self.restart_probe_iterations)?;
        let c = self.fixed_point_change;
        require(
            "fixed_point_change",
            c,
            (0.0..1.0).contains(&c),
            "must be in [0, 1)",
        )?;
        at_least_one("max_iterations", self.max_iterations)?;
        positive("torque_tolerance", self.torque_tolerance)?;
        positive("location_tolerance", self.location_tolerance)?;
        for (name, m) in [
            ("friction_margin", self.friction_margin),
            ("ground_friction_margin", self.ground_friction_margin),
        ] {
            require(name, m, (0.0..1.0).contains(&m), "must be in [0, 1)")?;
        }
        non_negative("min_ground_normal", self.min_ground_normal)?;
        let share = self.ground_floor_share;
        let valid = share > 0.0 && share <= 1.0;
        require("ground_floor_share", share, valid, "must be in (0, 1]")?;
        positive("max_force", self.max_force)?;
        let u = self.grip_utilisation;
        require(
            "grip_utilisation",
            u,
            u > 0.0 && u <= 1.0,
            "must be in (0, 1]",
        )?;
        let h = self.pinch_height;
        require(
            "pinch_height",
            h,
            (0.0..1.0).contains(&h),
            "must be in [0, 1)",
        )?;
        let tol = self.solver_tolerance;
        require(
            "solver_tolerance",
            tol,
            tol > 0.0 && tol < 1e-2,
            "must be in (0, 0.01)",
        )?;
        at_least_one("threads", self.threads)?;
        let r = self.torque_test_residual;
        positive("torque_test_residual", r)?;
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
    /// A sub-problem has no solution (e.g. the forces cannot balance gravity), or a mode's
    /// regions cannot give the torque the motion needs closely enough for any plan through it
    /// to be feasible (the torque test of `relaxation`).
    Infeasible,
    /// The conic solver failed or produced non-finite numbers.
    NumericalFailure,
    /// The torque residual stopped shrinking at the largest ρ (`stall_iterations` in a row, or
    /// stopped changing at all, see `fixed_point_window`): no locations and forces the
    /// sequence allows balance the torque.
    Stalled,
}

/// State carried from one solve to another of a similar sequence.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// Locations of earlier blocks.
    pub locations: Vec<WarmLocation>,
    /// Scaled duals per step.
    pub duals: Vec<[f64; 3]>,
    /// Penalty reached.
    pub rho: f64,
}

/// The location of one block in a [`WarmStart`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmLocation {
    /// The block.
    pub block: Block,
    /// Its region coordinates [m].
    pub uv: [f64; 2],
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
    /// Relative change of the torque residuals since the previous iteration,
    /// ‖G − G_prev‖/‖G‖ over every step (none in the first).
    #[serde(default)]
    pub residual_change: Option<f64>,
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

/// What the runs of one problem (a task and ADMM settings) learn for the later ones: the
/// modes' force verdicts and the first iteration's step solutions. Neither changes a result,
/// only how long it takes.
#[derive(Debug, Clone, Default)]
pub struct Memory {
    /// The verdicts of the force and torque tests of modes seen before.
    pub modes: ModeVerdicts,
    /// The first z-update's steps solved before.
    pub steps: StepSolutions,
}

/// Runs the ADMM for `seq` (checked against `task` beforehand). `memory` must belong to this
/// task and these settings; `allowance` is the angle error the score tolerates along the way
/// [rad] (`inf`: no torque test, see [`relaxation`]), and the same for every run of `memory`.
pub fn solve(
    task: &Task,
    seq: &ContactSequence,
    settings: &AdmmSettings,
    warm: Option<&WarmStart>,
    memory: &Memory,
    allowance: f64,
) -> AdmmSolution {
    let modes = &memory.modes;
    let admm = Admm {
        task,
        seq,
        layout: Layout::new(task, seq),
        settings,
        kept: &memory.steps,
        modes,
        allowance,
    };
    let mut iterate = Iterate::start(&admm.layout, task.trajectory.len(), settings, warm);
    let mut trace = Vec::new();
    if modes.known_infeasible(seq) {
        return assemble(task, &admm.layout, iterate, AdmmStatus::Infeasible, trace);
    }
    let status = admm.run(&mut iterate, &mut trace);
    let layout = &admm.layout;
    match (iterate.forces_found, status) {
        (true, _) => forces::learn(modes, task, layout, seq, settings, true),
        (false, AdmmStatus::Infeasible) => forces::learn(modes, task, layout, seq, settings, false),
        (false, _) => {}
    }
    assemble(task, &admm.layout, iterate, status, trace)
}

/// The ADMM's per-mode tests run on mode index `m` with `regions` alone, before any sequence
/// through it is solved: forces that meet the z-update's constraints exist ([`forces`]) and,
/// with the torque test on and a finite `allowance` (as in [`solve`]), the regions can give the
/// torque the motion needs closely enough ([`relaxation`]). Each holds whatever the rest of the
/// sequence is, so a mode that fails one makes every sequence through it infeasible. Verdicts
/// are read from `memory` and the new ones kept there; a test that fails numerically counts as
/// passed. Returns whether the mode passes.
pub fn mode_passes(
    task: &Task,
    m: usize,
    regions: &[usize],
    settings: &AdmmSettings,
    memory: &Memory,
    allowance: f64,
) -> bool {
    let verdicts = &memory.modes;
    let known = |test| verdicts.get(test, m, regions);
    let torque = settings.torque_test && allowance.is_finite();
    let (forces_known, torque_known) = (known(ModeTest::Forces), known(ModeTest::Torque));
    if forces_known == Some(false) || torque_known == Some(false) {
        return false;
    }
    if forces_known.is_some() && (torque_known.is_some() || !torque) {
        return true;
    }
    // The mode throughout: its steps get its slots, as in any sequence through it.
    let seq = ContactSequence {
        modes: vec![regions.to_vec(); task.trajectory.modes()],
    };
    let layout = Layout::new(task, &seq);
    let steps = forces::mode_steps(task, &layout, m);
    let fails = |test, verdict: Result<bool, SubproblemFailure>| {
        verdict.is_ok_and(|v| {
            verdicts.insert(test, m, regions, v);
            !v
        })
    };
    if forces_known.is_none()
        && fails(
            ModeTest::Forces,
            zstep::forces_exist(task, &layout, steps.clone(), settings),
        )
    {
        return false;
    }
    let test = || relaxation::torque_within_reach(task, &layout, steps, settings, allowance, None);
    !(torque && torque_known.is_none() && fails(ModeTest::Torque, test()))
}

/// What stays fixed during a run: the task, its variable layout and the settings.
struct Admm<'a> {
    task: &'a Task,
    seq: &'a ContactSequence,
    layout: Layout,
    settings: &'a AdmmSettings,
    kept: &'a StepSolutions,
    modes: &'a ModeVerdicts,
    /// The angle error the score tolerates along the way [rad].
    allowance: f64,
}

impl Admm<'_> {
    /// Iterates from `it` until a stopping test or a failure ends the run, or the iteration
    /// limit; records every iteration in `trace`.
    fn run(&self, it: &mut Iterate, trace: &mut Vec<IterationRecord>) -> AdmmStatus {
        let mut penalty = Penalty::new();
        for _ in 0..self.settings.max_iterations {
            if let ControlFlow::Break(status) = self.iteration(it, &mut penalty, trace) {
                return status;
            }
        }
        AdmmStatus::IterationLimit
    }

    /// One ADMM iteration: z-update, x-update, residuals, dual update, stopping test,
    /// penalty adaptation. Breaks with the status when the run ends here.
    fn iteration(
        &self,
        it: &mut Iterate,
        penalty: &mut Penalty,
        trace: &mut Vec<IterationRecord>,
    ) -> ControlFlow<AdmmStatus> {
        it.z = self.z_update(it)?;
        it.forces_found = true;
        let x_new = self.x_update(it)?;
        let r = Residuals::new(self.task, &self.layout, &it.x, &x_new, &it.z);
        it.x = x_new;
        dual_update(&mut it.u, &r.g);
        let record = r.record(it.rho, penalty.residual_change(&r.g));
        if !record.torque_residual.is_finite() {
            return ControlFlow::Break(AdmmStatus::NumericalFailure);
        }
        trace.push(record);
        stopping_test(self.settings, &record)?;
        self.torque_test(&record, &r.g, penalty)?;
        penalty.fixed_point_test(self.settings, &record)?;
        penalty.adapt(self.settings, record.torque_residual, it)
    }

    /// Once per run, at the first iteration whose torque residual is above
    /// `torque_test_residual` and shrank by less than the factor `decrease` (runs on their way
    /// to balance are not held up): tests the torques of the modes not tested yet, and breaks
    /// with `Infeasible` if one cannot turn the object closely enough ([`relaxation`]).
    fn torque_test(
        &self,
        r: &IterationRecord,
        errors: &[Vector3<f64>],
        penalty: &mut Penalty,
    ) -> ControlFlow<AdmmStatus> {
        let s = self.settings;
        let slow = r.torque_residual > s.decrease * penalty.previous;
        if !s.torque_test
            || penalty.torque_tested
            || !slow
            || r.torque_residual <= s.torque_test_residual
        {
            return ControlFlow::Continue(());
        }
        penalty.torque_tested = true;
        let (task, layout) = (self.task, &self.layout);
        match relaxation::learn(
            self.modes,
            task,
            layout,
            self.seq,
            s,
            self.allowance,
            errors,
        ) {
            true => ControlFlow::Break(AdmmStatus::Infeasible),
            false => ControlFlow::Continue(()),
        }
    }

    /// z ← argmin g(z) + ρ/2 ‖G(x, z) + u‖² at the current locations.
    fn z_update(&self, it: &mut Iterate) -> ControlFlow<AdmmStatus, Vec<f64>> {
        let (task, layout) = (self.task, &self.layout);
        let levers = levers(task, layout, &it.x);
        let z = zstep::solve(
            task,
            layout,
            &levers,
            &it.u,
            it.rho,
            self.settings,
            zstep::Starts {
                kept: self.kept,
                multipliers: &mut it.multipliers,
            },
        );
        ended(z)
    }

    /// x ← argmin f(x) + ρ/2 ‖G(x, z) + u‖² at the current forces.
    fn x_update(&self, it: &Iterate) -> ControlFlow<AdmmStatus, Vec<Point2<f64>>> {
        let x = xstep::solve(self.task, &self.layout, &it.z, &it.u, it.rho, self.settings);
        ended(x)
    }
}

/// The ADMM's variables: locations x, forces z, scaled duals u and the penalty ρ.
struct Iterate {
    /// Region coordinates of every block [m].
    x: Vec<Point2<f64>>,
    /// Force variables of every step [N].
    z: Vec<f64>,
    /// Scaled dual of every step's torque coupling [N·m].
    u: Vec<Vector3<f64>>,
    /// Penalty ρ.
    rho: f64,
    /// Whether a z-update has had a solution.
    forces_found: bool,
    /// Per step, the multipliers of its z-update's equality rows in the last iteration.
    multipliers: Vec<Option<Vec<f64>>>,
}

impl Iterate {
    /// Locations and duals from `warm` where it has them (the region centre and 0
    /// otherwise), no forces yet, ρ from `warm` or the settings.
    fn start(
        layout: &Layout,
        steps: usize,
        settings: &AdmmSettings,
        warm: Option<&WarmStart>,
    ) -> Self {
        let x = layout
            .blocks
            .iter()
            .map(|b| {
                warm.and_then(|w| w.locations.iter().find(|l| l.block == *b))
                    .map_or(Point2::origin(), |l| Point2::new(l.uv[0], l.uv[1]))
            })
            .collect();
        let u = (0..steps)
            .map(|t| {
                warm.and_then(|w| w.duals.get(t))
                    .map_or(Vector3::zeros(), |d| Vector3::from(*d))
            })
            .collect();
        let rho = warm.map_or(settings.rho, |w| w.rho).max(f64::MIN_POSITIVE);
        Self {
            x,
            z: vec![0.0; layout.n],
            u,
            rho,
            forces_found: false,
            multipliers: Vec::new(),
        }
    }
}

/// The sub-problem's answer, or the status a failed sub-problem ends the run with.
fn ended<T>(result: Result<T, SubproblemFailure>) -> ControlFlow<AdmmStatus, T> {
    match result {
        Ok(v) => ControlFlow::Continue(v),
        Err(f) => ControlFlow::Break(f.into()),
    }
}

impl From<SubproblemFailure> for AdmmStatus {
    fn from(f: SubproblemFailure) -> Self {
        match f {
            SubproblemFailure::Infeasible => AdmmStatus::Infeasible,
            SubproblemFailure::Numerical => AdmmStatus::NumericalFailure,
        }
    }
}

/// The residuals of one iteration, from the new forces z⁺ and the old and new locations.
struct Residuals {
    /// G_t(x⁺, z⁺) per step [N·m].
    g: Vec<Vector3<f64>>,
    /// G_t(x, z⁺) per step [N·m].
    g_old: Vec<Vector3<f64>>,
    /// max_b ‖x⁺_b − x_b‖ [m].
    location_change: f64,
}

impl Residuals {
    fn new(
        task: &Task,
        layout: &Layout,
        x: &[Point2<f64>],
        x_new: &[Point2<f64>],
        z: &[f64],
    ) -> Self {
        let g_old = torque_residuals(task, layout, x, z);
        let g = torque_residuals(task, layout, x_new, z);
        let location_change = x
            .iter()
            .zip(x_new)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        Self {
            g,
            g_old,
            location_change,
        }
    }

    /// The iteration's record at penalty ρ: max_t ‖G_t‖, the dual residual
    /// ρ‖G(x⁺, z⁺) − G(x, z⁺)‖, the location change and the residuals' relative `change`.
    fn record(&self, rho: f64, change: Option<f64>) -> IterationRecord {
        let dual = self
            .g
            .iter()
            .zip(&self.g_old)
            .map(|(a, b)| (a - b).norm_squared())
            .sum::<f64>()
            .sqrt();
        IterationRecord {
            torque_residual: largest_norm(&self.g),
            dual_residual: rho * dual,
            location_change: self.location_change,
            residual_change: change,
            rho,
        }
    }
}

/// max_t ‖v_t‖ (0 for none).
fn largest_norm(v: &[Vector3<f64>]) -> f64 {
    v.iter().map(|v| v.norm()).fold(0.0, f64::max)
}

/// u ← u + G(x⁺, z⁺).
fn dual_update(u: &mut [Vector3<f64>], g: &[Vector3<f64>]) {
    for (ut, gt) in u.iter_mut().zip(g) {
        *ut += gt;
    }
}

/// Ends the run once the torque is balanced: `Converged` if the locations also settled,
/// `Feasible` if they still move and `stop_when_feasible` is set.
fn stopping_test(settings: &AdmmSettings, r: &IterationRecord) -> ControlFlow<AdmmStatus> {
    if r.torque_residual <= settings.torque_tolerance {
        if r.location_change <= settings.location_tolerance {
            return ControlFlow::Break(AdmmStatus::Converged);
        }
        if settings.stop_when_feasible {
            return ControlFlow::Break(AdmmStatus::Feasible);
        }
    }
    ControlFlow::Continue(())
}

/// Penalty adaptation and the fixed-point test: what they remember between iterations.
struct Penalty {
    /// The previous iteration's torque residual [N·m].
    previous: f64,
    /// Iterations in a row at the largest ρ without enough decrease.
    stalled: usize,
    /// The previous iteration's torque residuals G_t [N·m].
    previous_g: Vec<Vector3<f64>>,
    /// Iterations in a row at the largest ρ whose residuals did not change.
    steady: usize,
    /// Whether this run has tested its modes' torques.
    torque_tested: bool,
}

impl Penalty {
    fn new() -> Self {
        Self {
            previous: f64::INFINITY,
            stalled: 0,
            previous_g: Vec::new(),
            steady: 0,
            torque_tested: false,
        }
    }

    /// ‖G − G_prev‖/‖G‖ over every step against the previous iteration's residuals (none in
    /// the first iteration, 0 when both are equal); remembers `g`.
    fn residual_change(&mut self, g: &[Vector3<f64>]) -> Option<f64> {
        let change = (self.previous_g.len() == g.len()).then(|| {
            let (diff, size) = (g.iter().zip(&self.previous_g))
                .fold((0.0, 0.0), |(d, s), (a, b)| {
                    (d + (a - b).norm_squared(), s + a.norm_squared())
                });
            if diff == 0.0 {
                0.0
            } else {
                (diff / size).sqrt()
            }
        });
        self.previous_g = g.to_vec();
        change
    }

    /// Breaks with `Stalled` after `fixed_point_window` iterations in a row at the largest ρ
    /// whose residuals changed by less than `fixed_point_change` (the torque is off balance
    /// here: the stopping test came first).
    fn fixed_point_test(
        &mut self,
        settings: &AdmmSettings,
        r: &IterationRecord,
    ) -> ControlFlow<AdmmStatus> {
        let steady = r.rho >= settings.rho_max
            && r.residual_change
                .is_some_and(|c| c < settings.fixed_point_change);
        self.steady = if steady { self.steady + 1 } else { 0 };
        if settings.fixed_point_window > 0 && self.steady >= settings.fixed_point_window {
            return ControlFlow::Break(AdmmStatus::Stalled);
        }
        ControlFlow::Continue(())
    }

    /// Counts a stall and raises ρ (rescaling u = y/ρ) when the torque residual `worst` did
    /// not shrink by the factor `decrease`; both only while the torque is not yet balanced.
    /// Breaks with `Stalled` after `stall_iterations` stalls in a row.
    fn adapt(
        &mut self,
        settings: &AdmmSettings,
        worst: f64,
        it: &mut Iterate,
    ) -> ControlFlow<AdmmStatus> {
        let slow = worst > settings.torque_tolerance && worst > settings.decrease * self.previous;
        self.stalled = if slow && it.rho >= settings.rho_max {
            self.stalled + 1
        } else {
            0
        };
        if self.stalled >= settings.stall_iterations {
            return ControlFlow::Break(AdmmStatus::Stalled);
        }
        if settings.adapt_rho && slow {
            let new_rho = (it.rho * settings.rho_factor).min(settings.rho_max);
            for ut in it.u.iter_mut() {
                *ut *= it.rho / new_rho;
            }
            it.rho = new_rho;
        }
        self.previous = worst;
        ControlFlow::Continue(())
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
            let forces = layout.forces(t, z);
            let s = &layout.steps[t];
            let mut g = -task.wrenches[t].torque;
            for (slot, f) in s.fingers.iter().zip(&forces.fingers) {
                g += layout.lever(task, slot.block, &x[slot.block], t).cross(f);
            }
            for (slot, f) in s.ground.iter().zip(&forces.ground) {
                g += slot.lever.cross(f);
            }
            g
        })
        .collect()
}

/// The solution from the last iterate: per-finger forces and contact points, ground forces,
/// residuals and the warm start.
fn assemble(
    task: &Task,
    layout: &Layout,
    it: Iterate,
    status: AdmmStatus,
    trace: Vec<IterationRecord>,
) -> AdmmSolution {
    let Iterate { x, z, u, rho, .. } = it;
    let n_fingers = task.fingers.len();
    let steps = layout.steps.len();
    let mut finger_forces = vec![vec![Vector3::zeros(); n_fingers]; steps];
    let mut finger_locations = vec![vec![None; n_fingers]; steps];
    let mut ground_forces = Vec::with_capacity(steps);
    let mut force_residual: f64 = 0.0;
    for (t, s) in layout.steps.iter().enumerate() {
        let forces = layout.forces(t, &z);
        for (slot, f) in s.fingers.iter().zip(&forces.fingers) {
            finger_forces[t][slot.finger] = *f;
            let region = task
                .region(layout.blocks[slot.block].region)
                .expect("checked");
            finger_locations[t][slot.finger] = Some(region.point(&x[slot.block]));
        }
        let total: Vector3<f64> = forces.fingers.iter().chain(&forces.ground).sum();
        force_residual = force_residual.max((total - task.wrenches[t].force).norm());
        ground_forces.push(forces.ground);
    }
    let torque_residual = largest_norm(&torque_residuals(task, layout, &x, &z));
    let warm = WarmStart {
        locations: layout
            .blocks
            .iter()
            .zip(&x)
            .map(|(b, p)| WarmLocation {
                block: b.clone(),
                uv: [p.x, p.y],
            })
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
                    let mut direct = -task.wrenches[t].torque;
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
                    let mut bz = -task.wrenches[t].torque;
                    for e in zstep::torque_rows(&layout, step_levers, t) {
                        bz[e.row] += e.coeff * z[e.var];
                    }
                    // x-update affine map.
                    let affine = xstep::affine_torque(&task, &layout, &z, t);
                    let kx = (affine.terms.iter())
                        .fold(affine.g0, |acc, term| acc + term.k * x[term.block].coords);
                    let scale = 1.0 + direct.norm();
                    assert!((bz - direct).norm() < 1e-12 * scale, "{name} t={t}: B z");
                    assert!((kx - direct).norm() < 1e-12 * scale, "{name} t={t}: K x");
                }
            }
        }
    }
}
