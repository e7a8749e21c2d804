//! ADMM restarts (`[planner.admm] restarts`): the biconvex split ends where its start leads, so
//! a sequence whose run from the regions' centres stalls off balance can balance from other
//! contact locations. The restarted plan is checked against the equations of motion summed
//! here from its own contact points and forces (not the ADMM's residuals) and for sticking
//! contacts; a sequence the first run already makes feasible is left as it was; restarts that
//! grind far from balance are cut short without changing the verdict.

use crate::common;

use dexplan::learn::tasks::{BASE_SCENARIO, composite_task};
use dexplan::motion::Primitive;
use dexplan::plan::Problem;
use dexplan::plan::admm::{AdmmSettings, AdmmStatus};
use dexplan::plan::plan_file::{ContactPlan, PlanEvaluation};
use dexplan::plan::score::{Finish, score_sequence, score_with_memory};
use dexplan::plan::sequence::ContactSequence;
use nalgebra::Vector3;

/// The mixed table's primitives.
const MIXED: &[Primitive] = &[
    Primitive::S,
    Primitive::SC,
    Primitive::R,
    Primitive::L,
    Primitive::P,
];

/// A mixed composite of 4 segments (T = 192), motion seed 1 004 014 (the mixed table's task
/// 14).
fn task() -> Problem {
    mixed_task(1_004_014)
}

fn mixed_task(seed: u64) -> Problem {
    composite_task(&common::repo(BASE_SCENARIO), MIXED, 4, seed).unwrap()
}

/// The learned search's fifth sequence on the mixed table's task 7 (motion seed 1 004 007) at
/// search seed 6: a restart's probe ends near the goal before the torque balances.
const FEASIBLE_WHEN_CUT_SHORT: &str = "1,4 1,0 1,4 1,4 1,4 1,4 1,4 1,0 1,2 1,2 1,2 1,2 1,2 0,2 \
                                       1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2";

/// The learned search's first sequence on the mixed table's task 18 (motion seed 1 004 018) at
/// search seed 0: it stalls near 0.1 N·m from the centres and from every restart.
const STALLS_FROM_EVERY_START: &str = "0,0 1,0 1,4 1,4 1,4 1,4 1,4 0,4 3,4 3,4 3,4 3,4 3,4 3,0 \
                                       3,5 3,5 3,5 3,5 3,5 3,5 3,5 3,5 3,5 3,5";

/// The learned search's first sequence on it at search seed 0: from the centres its ADMM
/// stalls and the object leaves the motion at step 36.
const STALLS_FROM_CENTRES: &str = "0,0 0,2 1,2 1,2 1,2 1,2 1,2 1,0 1,2 1,2 1,2 1,2 1,2 1,0 \
                                   1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2 1,2";

/// Its second, feasible from the centres (converged).
const FEASIBLE_FROM_CENTRES: &str = "0,0 3,0 3,5 3,5 3,5 3,5 3,5 0,5 1,5 1,5 1,5 1,5 1,5 1,0 \
                                     1,2 1,2 1,2 1,2 1,2 1,0 1,2 1,2 1,2 1,2";

fn v(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

/// The largest force and torque errors over the integrated steps of `plan`: Σ f − f_des and
/// Σ (p − c) × f − τ_des, summed here over its finger and ground contacts (world points at the
/// desired pose, c the desired centre of mass).
fn equations_of_motion_errors(problem: &Problem, plan: &ContactPlan) -> (f64, f64) {
    let (mut force, mut torque) = (0.0f64, 0.0f64);
    let integrated = plan.steps.len() - 1;
    for (t, step) in plan.steps.iter().enumerate().take(integrated) {
        let c = v(step.desired.position);
        let (mut f, mut tau) = (Vector3::zeros(), Vector3::zeros());
        for finger in &step.fingers {
            if let Some(p) = finger.location_world {
                f += v(finger.force_world);
                tau += (v(p) - c).cross(&v(finger.force_world));
            }
        }
        for g in &step.ground {
            f += v(g.force_world);
            tau += (v(g.point_world) - c).cross(&v(g.force_world));
        }
        let desired = problem.task.wrenches[t];
        force = force.max((f - desired.force).norm());
        torque = torque.max((tau - desired.torque).norm());
    }
    (force, torque)
}

/// Every finger keeps one object-frame contact point over each run of steps on one region.
fn contacts_stick(plan: &ContactPlan) -> bool {
    let fingers = plan.steps[0].fingers.len();
    (0..fingers).all(|k| {
        plan.steps.windows(2).all(|w| {
            let (a, b) = (&w[0].fingers[k], &w[1].fingers[k]);
            match (a.region == b.region, a.location_object, b.location_object) {
                (true, Some(p), Some(q)) => (v(p) - v(q)).norm() < 1e-12,
                _ => true,
            }
        })
    })
}

#[test]
fn a_restart_balances_a_sequence_that_stalls_from_the_centres() {
    let mut problem = task();
    let seq = ContactSequence::parse(STALLS_FROM_CENTRES, 2).unwrap();
    let centred = score_sequence(&problem, &seq).unwrap().evaluation;
    assert_eq!(problem.settings().admm.restarts, 0, "the default");
    assert_eq!(centred.admm_status, AdmmStatus::Stalled);
    assert!(!centred.feasible);
    assert!(centred.diverged_at_step.is_some());

    problem.settings_mut().admm.restarts = 8;
    let memory = problem.admm_memory();
    let plan = score_with_memory(&problem, &seq, memory, Finish::EvaluationOnly).unwrap();
    let e = &plan.evaluation;
    assert!(
        matches!(e.admm_status, AdmmStatus::Converged | AdmmStatus::Feasible),
        "{:?}",
        e.admm_status
    );
    assert!(e.feasible && e.reward > 0.0);
    // The equations of motion hold at every step to the ADMM's tolerance (1e-6 N·m) and the
    // z-update's solver tolerance, summed from the plan's own contacts.
    let (force, torque) = equations_of_motion_errors(&problem, &plan);
    assert!(force < 1e-5, "force error {force} N");
    assert!(torque < 1e-5, "torque error {torque} N·m");
    assert!(contacts_stick(&plan));
    // The centres' solution, by the same sums, is far off balance.
    let centred_plan = {
        let mut p = task();
        p.settings_mut().admm.restarts = 0;
        score_with_memory(&p, &seq, p.admm_memory(), Finish::EvaluationOnly).unwrap()
    };
    let (_, centred_torque) = equations_of_motion_errors(&problem, &centred_plan);
    assert!(
        centred_torque > 1e3 * torque.max(1e-9),
        "{centred_torque} N·m"
    );
}

#[test]
fn restarts_leave_a_sequence_feasible_from_the_centres_as_it_was() {
    let seq = ContactSequence::parse(FEASIBLE_FROM_CENTRES, 2).unwrap();
    let once = score_sequence(&task(), &seq).unwrap();
    let mut problem = task();
    problem.settings_mut().admm.restarts = 8;
    let restarted = score_sequence(&problem, &seq).unwrap();
    assert!(once.evaluation.feasible);
    assert_eq!(restarted.steps, once.steps);
    assert_eq!(restarted.evaluation.reward, once.evaluation.reward);
    assert_eq!(
        restarted.evaluation.admm_iterations,
        once.evaluation.admm_iterations
    );
}

/// The evaluation of `seq` on the mixed task of motion seed `seed` with 8 restarts whose probes
/// run `probe_iterations`.
fn with_restarts(seed: u64, seq: &ContactSequence, probe_iterations: usize) -> PlanEvaluation {
    let mut problem = mixed_task(seed);
    let admm = &mut problem.settings_mut().admm;
    admm.restarts = 8;
    admm.restart_probe_iterations = probe_iterations;
    let memory = problem.admm_memory();
    score_with_memory(&problem, seq, memory, Finish::EvaluationOnly)
        .unwrap()
        .evaluation
}

#[test]
fn restarts_that_grind_far_from_balance_are_cut_short_without_changing_the_verdict() {
    let seq = ContactSequence::parse(STALLS_FROM_EVERY_START, 2).unwrap();
    let defaults = AdmmSettings::default();
    let evaluate = |probe_iterations| with_restarts(1_004_018, &seq, probe_iterations);
    // Every restart run to its end, and raced (the defaults).
    let whole = evaluate(defaults.max_iterations);
    let raced = evaluate(defaults.restart_probe_iterations);
    for e in [&whole, &raced] {
        assert!(!e.feasible);
        assert_eq!(e.restart_runs, 8, "every start was tried");
        // The verdict rests on the first run, kept when no restart is feasible.
        assert_eq!(e.admm_iterations, whole.admm_iterations);
        assert_eq!(e.distance, whole.distance);
    }
    // The race: eight probes of five iterations and at most three runs on to the end, fewer
    // iterations than eight whole runs.
    let (p, f) = (
        defaults.restart_probe_iterations,
        defaults.restart_finalists,
    );
    assert!(raced.restart_iterations <= 8 * p + f * (defaults.max_iterations - p));
    assert!(
        raced.restart_iterations < whole.restart_iterations,
        "{} vs {} restart iterations",
        raced.restart_iterations,
        whole.restart_iterations
    );
}

#[test]
fn a_probe_feasible_when_cut_short_is_run_on_and_the_better_kept() {
    let seq = ContactSequence::parse(FEASIBLE_WHEN_CUT_SHORT, 2).unwrap();
    let defaults = AdmmSettings::default();
    let evaluate = |probe_iterations| with_restarts(1_004_007, &seq, probe_iterations);
    let raced = evaluate(defaults.restart_probe_iterations);
    assert!(raced.feasible && raced.reward > 0.0);
    assert!(raced.distance <= 0.03 && raced.path_distance <= 0.03);
    // The probe that made it feasible went on past its 5 iterations before one was kept.
    let probes = raced.restart_runs * defaults.restart_probe_iterations;
    assert!(raced.restart_iterations > probes, "{raced:?}");
    assert_eq!(raced.admm_trace.len(), raced.admm_iterations);
    // Whole restarts, from the same starts, stall past the goal.
    let whole = evaluate(defaults.max_iterations);
    assert!(!whole.feasible);
}
