//! `inspect`, `evaluate` and `plan`: a task mode by mode, one contact sequence scored, and the
//! contact search.

use super::{
    CommandError, SearchOptions, guide, record_plan, scenario_paths, write_file, write_plan,
};
use crate::inspect::InspectReport;
use crate::plan::mcts::{EvaluatedSequence, SearchOutcome, SearchStatus};
use crate::plan::plan_file::ContactPlan;
use crate::plan::score::score_sequence;
use crate::plan::sequence::ContactSequence;
use crate::plan::stages::plan;
use crate::scenario::{GoalTask, Judgement, Loaded, MotionSearch, Scenario};
use serde::Serialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// What `inspect` says of one scenario file.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Inspected {
    /// A task with a motion, mode by mode.
    Task(Box<InspectReport>),
    /// A goal-only task: the goal and the candidate motions in the order they are tried.
    Goal(GoalReport),
}

/// A goal-only task before its motion search (nothing is planned).
#[derive(Debug, Clone, Serialize)]
pub struct GoalReport {
    /// Task name.
    pub name: String,
    /// Goal position [m].
    pub goal_position: [f64; 3],
    /// Goal orientation, rotation vector [deg].
    pub goal_rotation_deg: [f64; 3],
    /// The candidate motions with their static steps per segment, in search order.
    pub candidates: Vec<(String, usize)>,
    /// Why no motion of the allowed primitives reaches the goal.
    pub unreachable: Option<String>,
}

/// The reports of every scenario in `paths` (suite files expanded).
pub fn inspect(paths: &[PathBuf]) -> Result<Vec<Inspected>, CommandError> {
    scenario_paths(paths)?
        .iter()
        .map(|p| {
            Ok(match Loaded::load(p)? {
                Loaded::Motion(s) => Inspected::Task(Box::new(InspectReport::new(&s.problem))),
                Loaded::Goal(g) => Inspected::Goal(GoalReport::of(&g)),
            })
        })
        .collect()
}

impl GoalReport {
    fn of(g: &GoalTask) -> Self {
        let (candidates, unreachable) = match g.candidates() {
            Ok(c) => (
                c.iter()
                    .map(|c| (c.composition.to_string(), c.static_steps))
                    .collect(),
                None,
            ),
            Err(why) => (Vec::new(), Some(why)),
        };
        Self {
            name: g.name.clone(),
            goal_position: g.goal.translation.vector.into(),
            goal_rotation_deg: g.goal.rotation.scaled_axis().map(f64::to_degrees).into(),
            candidates,
            unreachable,
        }
    }
}

impl fmt::Display for Inspected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let g = match self {
            Inspected::Task(r) => return write!(f, "{r}"),
            Inspected::Goal(g) => g,
        };
        let [x, y, z] = g.goal_position;
        let [a, b, c] = g.goal_rotation_deg;
        writeln!(
            f,
            "task {}: goal only, position [{x:.4}, {y:.4}, {z:.4}] m, rotation [{a:.2}, {b:.2}, {c:.2}] deg",
            g.name
        )?;
        if let Some(why) = &g.unreachable {
            return writeln!(f, "  unreachable: {why}");
        }
        writeln!(
            f,
            "  candidate motions in search order (static steps per segment):"
        )?;
        for (i, (motion, statics)) in g.candidates.iter().enumerate() {
            writeln!(f, "  {:>3}  {motion} ({statics})", i + 1)?;
        }
        Ok(())
    }
}

/// Where a planning command writes its plan.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanOutputs {
    /// The plan file (`dexplan.plan/1`).
    pub plan: Option<PathBuf>,
    /// A Rerun recording of the plan.
    pub record: Option<PathBuf>,
}

/// What `evaluate` does: score one contact sequence of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluateOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// One `a,b` group of region numbers per mode.
    pub sequence: String,
    /// What to write.
    pub outputs: PlanOutputs,
}

/// A scored sequence and the files written.
#[derive(Debug, Clone)]
pub struct EvaluateReport {
    /// Task name.
    pub task: String,
    /// The plan with its evaluation.
    pub plan: ContactPlan,
    /// The files written.
    pub written: WrittenFiles,
}

/// Solves the contact optimisation for the sequence and scores it (SPEC §2, §3).
pub fn evaluate(o: &EvaluateOptions) -> Result<EvaluateReport, CommandError> {
    let scenario = Scenario::load(&o.scenario)?;
    let task = scenario.task();
    let seq = ContactSequence::parse(&o.sequence, task.fingers.len())
        .and_then(|s| s.check(task).map(|()| s))
        .map_err(|why| CommandError::Sequence {
            text: o.sequence.clone(),
            why,
        })?;
    let plan = score_sequence(&scenario.problem, &seq).map_err(|why| CommandError::Sequence {
        text: o.sequence.clone(),
        why,
    })?;
    let written = write_outputs(&o.outputs, &scenario, &plan)?;
    Ok(EvaluateReport {
        task: task.name.clone(),
        plan,
        written,
    })
}

/// What `evaluate --sequences` does: score many contact sequences of one scenario in order,
/// in one process, as a search would (the modes' force verdicts are shared).
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluateManyOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// A text file with one sequence per line (blank lines and `#` comments skipped).
    pub sequences: PathBuf,
}

/// Scores every sequence of the file in order; `each` sees every result as it is made. A line
/// that is not a sequence of this task is an error naming the file and line, before any is
/// scored.
pub fn evaluate_many(
    o: &EvaluateManyOptions,
    each: &mut dyn FnMut(&EvaluatedSequence),
) -> Result<Vec<EvaluatedSequence>, CommandError> {
    let scenario = Scenario::load(&o.scenario)?;
    let task = scenario.task();
    let text = std::fs::read_to_string(&o.sequences).map_err(|source| CommandError::Read {
        path: o.sequences.clone(),
        source,
    })?;
    let mut sequences = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let seq = ContactSequence::parse(line, task.fingers.len())
            .and_then(|s| s.check(task).map(|()| s))
            .map_err(|why| CommandError::SequenceLine {
                path: o.sequences.clone(),
                line: i + 1,
                why,
            })?;
        sequences.push(seq);
    }
    let mut out = Vec::with_capacity(sequences.len());
    for seq in &sequences {
        let plan = score_sequence(&scenario.problem, seq).expect("checked against the task");
        let e = EvaluatedSequence::of(seq, &plan);
        each(&e);
        out.push(e);
    }
    Ok(out)
}

/// The files a planning command wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WrittenFiles {
    /// The plan file.
    pub plan: Option<PathBuf>,
    /// The recording.
    pub recording: Option<PathBuf>,
    /// A goal-only task's found motion, as a scenario file.
    pub motion: Option<PathBuf>,
}

impl fmt::Display for WrittenFiles {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        written(f, "plan", self.plan.as_deref())?;
        written(f, "recording", self.recording.as_deref())?;
        written(f, "motion", self.motion.as_deref())
    }
}

/// Writes the plan file and the recording asked for.
fn write_outputs(
    outputs: &PlanOutputs,
    scenario: &Scenario,
    plan: &ContactPlan,
) -> Result<WrittenFiles, CommandError> {
    if let Some(path) = &outputs.plan {
        write_plan(path, plan)?;
    }
    Ok(WrittenFiles {
        plan: outputs.plan.clone(),
        recording: record_plan(outputs.record.as_deref(), scenario, plan)?,
        motion: None,
    })
}

impl fmt::Display for EvaluateReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = &self.plan.evaluation;
        writeln!(
            f,
            "{}: {} | ADMM {:?} after {} iterations, torque residual {:.1e} N·m, force residual {:.1e} N",
            self.task,
            self.plan.contact_sequence().to_text(),
            e.admm_status,
            e.admm_iterations,
            e.torque_residual,
            e.force_residual
        )?;
        writeln!(
            f,
            "  final pose error {:.3} cm, {:.3} deg, D = {:.5} (largest on the way {:.5}) -> reward {:.4}, {} | {:.1} ms (ADMM {:.1} ms)",
            e.error_cm,
            e.error_deg,
            e.distance,
            e.path_distance,
            e.reward,
            if e.feasible { "feasible" } else { "infeasible" },
            e.wall_time_s * 1e3,
            e.admm_time_s * 1e3
        )?;
        if e.restart_runs > 0 {
            writeln!(
                f,
                "  ADMM restarts: {} runs, {} iterations",
                e.restart_runs, e.restart_iterations
            )?;
        }
        write!(f, "{}", self.written)
    }
}

/// The line saying a file was written, if it was.
pub(crate) fn written(f: &mut fmt::Formatter<'_>, what: &str, path: Option<&Path>) -> fmt::Result {
    match path {
        Some(p) => writeln!(f, "  {what} written to {}", p.display()),
        None => Ok(()),
    }
}

/// What `plan` does: search a scenario's contact sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Search overrides and guide.
    pub search: SearchOptions,
    /// What to write.
    pub outputs: PlanOutputs,
    /// Where a goal-only scenario's found motion is written as an ordinary scenario.
    pub motion_out: Option<PathBuf>,
}

/// A search's outcome and the files written.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// Task name.
    pub task: String,
    /// The search's outcome (status, statistics, every evaluated sequence, the plan); for a
    /// goal-only task the outcome of the motion kept, none if no motion was planned.
    pub outcome: Option<SearchOutcome>,
    /// A goal-only task's motion search, with the contact planner as its oracle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<MotionSearch>,
    /// The files written.
    #[serde(skip)]
    pub written: WrittenFiles,
}

impl PlanReport {
    /// A feasible plan was found.
    pub fn found(&self) -> bool {
        self.outcome
            .as_ref()
            .is_some_and(|o| o.status == SearchStatus::Found)
    }
}

/// Runs PVMCTS on the scenario (SPEC §4) and writes the plan found. A goal-only scenario's
/// motion is searched first, each candidate motion planned until one has a feasible plan.
pub fn plan_scenario(o: &PlanOptions) -> Result<PlanReport, CommandError> {
    let goal = match Loaded::load(&o.scenario)? {
        Loaded::Motion(scenario) => return plan_motion(o, &scenario),
        Loaded::Goal(goal) => goal,
    };
    let settings = o.search.overridden(&goal.planner().mcts)?;
    let policy = guide(o.search.model.as_deref(), &[goal.probe()])?;
    let (search, kept) = goal.search(|scenario| {
        let outcome = plan(&scenario.problem, policy.as_ref(), &settings);
        let found = outcome.status == SearchStatus::Found;
        let judgement = Judgement {
            planned: found,
            accepted: found,
            exhausted: outcome.status == SearchStatus::NoLegalSequence,
            evaluations: outcome.evaluations,
            plan_time_s: outcome.times.total,
            score: f64::INFINITY,
            outcome: format!(
                "{:?} after {} evaluations{}",
                outcome.status,
                outcome.evaluations,
                outcome
                    .why
                    .as_ref()
                    .map_or(String::new(), |w| format!(": {w}"))
            ),
        };
        Ok::<_, CommandError>((outcome, judgement))
    })?;
    let mut written = WrittenFiles::default();
    let outcome = match kept {
        None => None,
        Some(k) => {
            if let Some(p) = &k.result.plan {
                written = write_outputs(&o.outputs, &k.scenario, p)?;
            }
            if let Some(path) = &o.motion_out {
                write_file(path, &goal.motion_toml(&k.candidate)?)?;
                written.motion = Some(path.clone());
            }
            Some(k.result)
        }
    };
    Ok(PlanReport {
        task: goal.name.clone(),
        outcome,
        motion: Some(search),
        written,
    })
}

/// Plans a scenario with a motion.
fn plan_motion(o: &PlanOptions, scenario: &Scenario) -> Result<PlanReport, CommandError> {
    let settings = o.search.settings(&scenario.problem)?;
    let policy = guide(o.search.model.as_deref(), &[&scenario.problem])?;
    let outcome = plan(&scenario.problem, policy.as_ref(), &settings);
    let written = match &outcome.plan {
        Some(p) => write_outputs(&o.outputs, scenario, p)?,
        None => WrittenFiles::default(),
    };
    Ok(PlanReport {
        task: scenario.task().name.clone(),
        outcome: Some(outcome),
        motion: None,
        written,
    })
}

impl fmt::Display for PlanReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(m) = &self.motion {
            writeln!(f, "{}: {}", self.task, m.summary())?;
            for t in &m.tried {
                writeln!(
                    f,
                    "  tried {} ({} static steps): {}",
                    t.motion, t.static_steps, t.outcome
                )?;
            }
        }
        let Some(o) = &self.outcome else {
            return write!(f, "{}", self.written);
        };
        let t = &o.times;
        writeln!(
            f,
            "{}: {:?} after {} evaluations in {:.1} ms (IK {:.1} ms, evaluation {:.1} ms, mode tests {:.1} ms, search {:.1} ms)",
            self.task,
            o.status,
            o.evaluations,
            t.total * 1e3,
            t.ik * 1e3,
            t.evaluation * 1e3,
            t.mode_tests * 1e3,
            t.search * 1e3
        )?;
        let s = &o.stats;
        let past_limit = match s.cut_short {
            0 => String::new(),
            n => format!(", {n} rollouts walked past the node limit (remembering dead states)"),
        };
        writeln!(
            f,
            "  tree: {} nodes, {} expanded, {} dead ends, {} memo hits, {} pruned by failed mode tests{past_limit}; legal actions per node {:.1} on average, {} at most",
            s.nodes,
            s.expanded,
            s.dead_ends,
            s.memo_hits,
            s.pruned,
            s.legal_actions_mean,
            s.legal_actions_max
        )?;
        if let (SearchStatus::BudgetExhausted, Some(left)) = (o.status, o.sequences_left) {
            writeln!(
                f,
                "  {} complete legal sequences not evaluated nor through a mode that failed a test: --budget {} is enough to settle this search",
                count(left),
                count(left + o.evaluations as f64)
            )?;
        }
        if let Some(why) = &o.why {
            writeln!(f, "  why: {why}")?;
        }
        if let Some(p) = &o.plan {
            let e = &p.evaluation;
            writeln!(
                f,
                "  {} plan: {} | error {:.3} cm, {:.3} deg, D = {:.5}, reward {:.4}",
                if e.feasible {
                    "feasible"
                } else {
                    "best (infeasible)"
                },
                p.contact_sequence().to_text(),
                e.error_cm,
                e.error_deg,
                e.distance,
                e.reward
            )?;
        }
        write!(f, "{}", self.written)
    }
}

/// A count as an integer, or in scientific notation from 10¹² on.
fn count(x: f64) -> String {
    match x < 1e12 {
        true => format!("{x:.0}"),
        false => format!("{x:.2e}"),
    }
}
