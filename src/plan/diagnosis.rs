//! Why a search ended without a plan, in words for its user: the first planning step that no
//! legal sequence gets past, by the mode rules (reachability, contact counts, switching) or by
//! the ADMM's per-mode tests the search ran (forces, torque), with what that step asks of the
//! fingers; or, where sequences were left to evaluate, how the evaluated ones failed and how
//! far along the motion the best of them got.

use crate::plan::Problem;
use crate::plan::admm::{AdmmStatus, ModeTest};
use crate::plan::mcts::{EvaluatedSequence, SearchStatus};
use crate::plan::modes::{Mode, ModeRules};
use crate::plan::plan_file::ContactPlan;

/// What a search knew when it ended, for [`why_no_plan`].
pub(crate) struct Ended<'a> {
    /// How it ended (not `Found`).
    pub status: SearchStatus,
    /// The test mode n with these regions failed in the search's ADMM runs, if any.
    pub failed: &'a dyn Fn(usize, &Mode) -> Option<ModeTest>,
    /// Every evaluated sequence.
    pub evaluated: &'a [EvaluatedSequence],
    /// The evaluated plan nearest the goal.
    pub nearest: Option<&'a ContactPlan>,
}

/// The explanation of a search of `problem` (with `rules`) that ended without a plan.
pub(crate) fn why_no_plan(problem: &Problem, rules: &ModeRules, ended: &Ended) -> String {
    let reach = problem.reachability();
    if let Some(end) = rules.dead_end() {
        return rules.explain(&end, reach);
    }
    let failed = |n: usize, a: usize| (ended.failed)(n, &rules.modes[a]);
    match rules.dead_end_kept(|n, a| failed(n, a).is_none()) {
        Some(end) => tests_dead_end(problem, rules, end.step, &failed),
        None => evaluations_summary(problem, ended),
    }
}

/// Planning step `n`, where every mode the rules allow failed a per-mode test or follows no
/// mode left at the step before: how many failed which test and what the step asks for.
fn tests_dead_end(
    problem: &Problem,
    rules: &ModeRules,
    n: usize,
    failed: &dyn Fn(usize, usize) -> Option<ModeTest>,
) -> String {
    let task = &problem.task;
    let admm = &problem.settings().admm;
    let range = task.trajectory.mode_range(n);
    let allowed: Vec<usize> = (0..rules.modes.len())
        .filter(|&a| rules.allowed[n][a])
        .collect();
    let count = |test: ModeTest| {
        allowed
            .iter()
            .filter(|&&a| failed(n, a) == Some(test))
            .count()
    };
    let (forces, torque) = (count(ModeTest::Forces), count(ModeTest::Torque));
    let others = allowed.len() - forces - torque;
    let wrenches = &task.wrenches[range.clone()];
    let up = wrenches.iter().map(|w| w.force.z);
    let (up_min, up_max) = up.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| {
        (lo.min(z), hi.max(z))
    });
    let sideways = (wrenches.iter().map(|w| w.force.xy()))
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .unwrap_or_default();
    let turn = wrenches.iter().map(|w| w.torque.norm()).fold(0.0, f64::max);
    let support = match rules.unsupported[n] {
        true => "by themselves",
        false => "with the ground's support",
    };
    let mut parts = Vec::new();
    if forces > 0 {
        parts.push(format!(
            "{forces} fail the force test: no finger forces within the friction cones (μ = {:.2} \
             less its {:.0} % margin) and the bound of {} N on each component ([planner.admm] \
             max_force) give, {support}, the force the motion needs there \
             ({up_min:.2} to {up_max:.2} N up, sideways up to ({:.2}, {:.2}) N in x and y)",
            task.object.mu,
            admm.friction_margin * 100.0,
            admm.max_force,
            sideways.x,
            sideways.y
        ));
    }
    if torque > 0 {
        parts.push(format!(
            "{torque} fail the torque test: their regions cannot give the torque the motion \
             needs there (up to {turn:.3} N·m) closely enough for the pose error to stay within \
             the score's threshold"
        ));
    }
    if others > 0 && n > 0 {
        let kept = |k: usize, a: usize| failed(k, a).is_none();
        let which = match parts.is_empty() {
            true => "none follows a mode".to_string(),
            false => format!("the other {others} follow none of the modes"),
        };
        parts.push(format!(
            "{which} left at planning step {} ({})",
            n - 1,
            rules.switch_detail(n, problem.reachability(), &kept)
        ));
    }
    format!(
        "planning step {n} (steps {}–{}, {}): of the {} modes the rules allow there, {}",
        range.start,
        range.end - 1,
        step_kind(rules, n),
        allowed.len(),
        parts.join("; ")
    )
}

/// What the object does in planning step `n`.
fn step_kind(rules: &ModeRules, n: usize) -> &'static str {
    match (rules.unsupported[n], rules.rotating[n], rules.is_static[n]) {
        (true, _, _) => "the object off the ground",
        (_, true, _) => "the object turning",
        (_, _, true) => "the object at rest",
        _ => "the object moving",
    }
}

/// Where the search had sequences left: how the evaluated ones ended, how far along the
/// motion the best got, and what is left.
fn evaluations_summary(problem: &Problem, ended: &Ended) -> String {
    let evaluated = ended.evaluated;
    if evaluated.is_empty() {
        return "no sequence was evaluated (the budget is 0)".into();
    }
    let statuses = [
        (AdmmStatus::Stalled, "stalled (torque not balanced)"),
        (AdmmStatus::IterationLimit, "at the iteration limit"),
        (AdmmStatus::Infeasible, "infeasible"),
        (AdmmStatus::NumericalFailure, "numerical failure"),
        (AdmmStatus::Converged, "converged"),
        (AdmmStatus::Feasible, "balanced"),
    ];
    let counts: Vec<String> = statuses
        .iter()
        .filter_map(|(status, name)| {
            let k = evaluated
                .iter()
                .filter(|e| e.admm_status == *status)
                .count();
            (k > 0).then(|| format!("{k} {name}"))
        })
        .collect();
    let mut out = format!(
        "{} evaluated, none feasible (ADMM: {})",
        match evaluated.len() {
            1 => "1 sequence".to_string(),
            k => format!("{k} sequences"),
        },
        counts.join(", ")
    );
    let traj = &problem.task.trajectory;
    let furthest = (evaluated.iter().filter(|e| solved(e.admm_status)))
        .filter_map(|e| e.diverged_at_step)
        .max();
    if let Some(t) = furthest {
        let segment = traj.goals.iter().position(|g| g.step >= t).unwrap_or(0);
        let primitive = problem
            .task
            .goals
            .get(segment)
            .map_or(String::new(), |g| format!(": {:?}", g.primitive));
        out += &format!(
            "; of those the ADMM solved that left the motion (D > D_th = {} m at some step), \
             the one that followed it furthest left at step {t} of {} (planning step {}, \
             segment {} of {}{primitive})",
            problem.settings().score.threshold,
            traj.len(),
            t / traj.timing.mode_steps,
            segment + 1,
            traj.goals.len(),
        );
    }
    if let Some(p) = ended.nearest.filter(|p| solved(p.evaluation.admm_status)) {
        out += &format!(
            "; the nearest ended D = {:.4} m from the goal",
            p.evaluation.distance
        );
    }
    out += match ended.status {
        SearchStatus::BudgetExhausted => {
            "; legal sequences were left (a larger --budget tries more)"
        }
        _ => "; no legal sequence was left to evaluate",
    };
    out
}

/// Whether an ADMM that ended so left forces to integrate: where it left none (infeasible, a
/// numerical failure) the integrated motion is not a plan's, and where it went tells nothing.
fn solved(status: AdmmStatus) -> bool {
    !matches!(
        status,
        AdmmStatus::Infeasible | AdmmStatus::NumericalFailure
    )
}
