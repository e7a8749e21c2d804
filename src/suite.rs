//! Running scenarios end to end (plan, then execute in simulation, optionally recorded) and
//! suites of them: results appended as JSON lines as each task finishes, so an interrupted
//! suite keeps what it had and resumes where it stopped.

use crate::plan::mcts::{SearchOutcome, SearchStatus};
use crate::plan::plan_file::ContactPlan;
use crate::plan::policy::PolicyValue;
use crate::plan::stages::StagedSearch;
use crate::pool;
use crate::record::{RecordError, Recorder};
use crate::scenario::{GoalTask, Inputs, Judgement, Loaded, MotionSearch, Scenario, ScenarioError};
use crate::sim::execute::{Execution, ExecutionInputs, execute};
use crate::sim::{Backend, Scene, SimError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a scenario could not be run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The simulator could not be made.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A results file with a line that is not a result.
    #[error("{file}: line {line}: not a result ({reason}); move the file away or pass --fresh")]
    Results {
        /// The results file.
        file: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What the JSON reader said.
        reason: String,
    },
    /// A result of this task made from other inputs than the current run's.
    #[error(
        "{file}: line {line}: task `{task}` was run with {changed}; pass --fresh to run the \
         suite again, or choose another --out"
    )]
    Stale {
        /// The results file.
        file: PathBuf,
        /// The line (1-based).
        line: usize,
        /// The task.
        task: String,
        /// What differs, in words.
        changed: &'static str,
    },
    /// Writing results failed.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// The line a task leaves in `results.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// Task name.
    pub task: String,
    /// Scenario file.
    pub scenario: PathBuf,
    /// Backend the plan was executed on.
    pub backend: Backend,
    /// Search status.
    pub status: SearchStatus,
    /// Evaluations the search used.
    pub evaluations: usize,
    /// Feasible plans the search found.
    pub feasible_plans: usize,
    /// Plans executed in simulation.
    pub plans_executed: usize,
    /// The kept execution ended within the scenario's acceptance.
    pub accepted: bool,
    /// The kept plan's contact sequence.
    pub sequence: Option<String>,
    /// Wall time of the search [s].
    pub plan_time_s: f64,
    /// The plan's integrated pose error [cm, deg] (none without a plan).
    pub plan_error: Option<[f64; 2]>,
    /// The simulated final pose error [cm, deg] (none when nothing was executed).
    pub sim_error: Option<[f64; 2]>,
    /// The object ended more than `[sim] drop_m` below its goal height.
    pub dropped: bool,
    /// The object's up axis ended tilted more than `[sim] tipped_deg` from the goal's.
    pub tipped: bool,
    /// RMS fingertip tracking error [m] (none when nothing was executed).
    pub tracking_rms_m: Option<f64>,
    /// Wall time of the kept execution [s].
    pub sim_time_s: f64,
    /// Simulated time per wall time.
    pub realtime_factor: f64,
    /// The recording, if one was written.
    pub recording: Option<PathBuf>,
    /// A goal-only task's motion search (absent for a task with a motion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<MotionSearch>,
    /// Where the found motion was written as an ordinary scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_file: Option<PathBuf>,
    /// Why the search found no plan ([`crate::plan::mcts::SearchOutcome::why`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// The format tag of the results lines this version writes and reads.
pub const RESULTS_FORMAT: &str = "dexplan.results/2";

/// A line of `results.jsonl`: a task's result and the inputs it was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultLine {
    /// [`RESULTS_FORMAT`].
    pub format: String,
    /// The result.
    #[serde(flatten)]
    pub result: TaskResult,
    /// What it was made from.
    pub inputs: Inputs,
}

/// A planned and executed scenario.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The summary line.
    pub result: TaskResult,
    /// The plan (if the search produced one).
    pub plan: Option<ContactPlan>,
    /// The execution (if there was a plan).
    pub execution: Option<Execution>,
    /// The simulated error of the first plan executed [cm, deg] (none when nothing was).
    pub first_sim_error: Option<[f64; 2]>,
}

/// Plans a scenario with `policy` and proves the plans in simulation: each feasible plan the search
/// yields is executed on `backend` until one ends within the scenario's acceptance
/// (`[sim] accept_cm`, `accept_deg`), also with the fingers' friction `[sim] robust_mu` lower
/// and higher, or `max_plans` have been tried; of the plans accepted as executed, the one
/// whose worst execution ended closest to the goal is kept (with none, the closest one). Without a feasible plan, the search's best plan is executed once. Records the kept
/// plan and its execution to `record` when given. The planner never sees the simulator: the
/// loop only asks it for its next feasible plan.
pub fn run_scenario(
    scenario: &Scenario,
    path: &Path,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
) -> Result<RunOutput, RunError> {
    run_in_world(scenario, None, path, policy, backend, record)
}

/// [`run_scenario`] with the world apart from the belief (a campaign's planner–simulator
/// mismatch): the plans are proved in the planner's own simulation of `scenario`, what it
/// believes, and the kept plan, and the first, then run once in `world` (the same task with
/// the simulated world's own parameters), open-loop as on a robot; that run is the result.
/// With no `world`, the proof is the result.
pub fn run_in_world(
    scenario: &Scenario,
    world: Option<&Scenario>,
    path: &Path,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
) -> Result<RunOutput, RunError> {
    run_task(scenario, world, path, policy, backend, record, true)
}

/// [`run_in_world`]; without a feasible plan the search's best plan is executed only when
/// `execute_best` (a motion search skips it: a motion without a feasible plan is not kept).
fn run_task(
    scenario: &Scenario,
    world: Option<&Scenario>,
    path: &Path,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
    execute_best: bool,
) -> Result<RunOutput, RunError> {
    let problem = &scenario.problem;
    let mut search = StagedSearch::new(problem, policy, problem.settings().mcts.clone());
    let mut proof = prove_plans(&mut search, scenario, backend)?;
    let outcome = search.outcome();
    let best = outcome.plan.as_ref().filter(|_| execute_best);
    if let (None, Some(plan)) = (&proof.kept, best) {
        let execution = execute_plan(scenario, plan, backend, None)?;
        proof.executed += 1;
        proof.first = Some((plan.clone(), error_of(&execution)));
        proof.kept = Some(Kept {
            plan: plan.clone(),
            execution,
        });
    }
    let target = world.unwrap_or(scenario);
    if let (Some(world), Some(kept)) = (world, proof.kept.as_mut()) {
        kept.execution = execute_plan(world, &kept.plan, backend, None)?;
        if let Some((first, error)) = proof.first.as_mut() {
            *error = match *first == kept.plan {
                true => error_of(&kept.execution),
                false => error_of(&execute_plan(world, first, backend, None)?),
            };
        }
    }
    let recording = match (record, &proof.kept) {
        (Some(file), Some(kept)) => Some(record_kept(target, &kept.plan, backend, file)?),
        _ => None,
    };
    let (plan, execution) = match proof.kept {
        Some(k) => (Some(k.plan), Some(k.execution)),
        None => (None, None),
    };
    let result = TaskResult::of(&RunRecord {
        scenario,
        path,
        backend,
        outcome: &outcome,
        feasible_plans: search.feasible_found(),
        plans_executed: proof.executed,
        plan: plan.as_ref(),
        execution: execution.as_ref(),
        recording,
    });
    Ok(RunOutput {
        result,
        plan,
        execution,
        first_sim_error: proof.first.map(|(_, e)| e),
    })
}

/// An execution's final error [cm, deg].
fn error_of(e: &Execution) -> [f64; 2] {
    [e.error_cm, e.error_deg]
}

/// What a result line is made from.
struct RunRecord<'a> {
    scenario: &'a Scenario,
    path: &'a Path,
    backend: Backend,
    outcome: &'a SearchOutcome,
    feasible_plans: usize,
    plans_executed: usize,
    plan: Option<&'a ContactPlan>,
    execution: Option<&'a Execution>,
    recording: Option<PathBuf>,
}

/// A plan with its execution.
struct Kept {
    plan: ContactPlan,
    execution: Execution,
}

/// The plans executed so far, the best of them, and the first one with its error.
struct Proof {
    kept: Option<Kept>,
    executed: usize,
    first: Option<(ContactPlan, [f64; 2])>,
}

/// The execution ended within the scenario's acceptance.
fn accepted(scenario: &Scenario, e: &Execution) -> bool {
    e.error_cm <= scenario.sim.accept_cm && e.error_deg <= scenario.sim.accept_deg
}

/// Executes the search's feasible plans until one is accepted or `max_plans` were tried. A
/// plan accepted as executed is tried again with the fingers' friction `robust_mu` lower and
/// higher, and accepted only if those end within the acceptance too. Keeps, of the plans
/// accepted as executed, the one whose worst execution ended closest to the goal, and when
/// there is none the one that ended closest.
fn prove_plans(
    search: &mut StagedSearch,
    scenario: &Scenario,
    backend: Backend,
) -> Result<Proof, RunError> {
    let mut proof = Proof {
        kept: None,
        executed: 0,
        first: None,
    };
    // The kept plan's rank: whether its execution in the planner's world failed the
    // acceptance, then its worst distance.
    let mut kept_rank = (true, f64::INFINITY);
    while proof.executed < scenario.sim.max_plans {
        let Some(plan) = search.next_feasible() else {
            break;
        };
        let execution = execute_plan(scenario, &plan, backend, None)?;
        if proof.first.is_none() {
            proof.first = Some((plan.clone(), error_of(&execution)));
        }
        proof.executed += 1;
        let nominal = accepted(scenario, &execution);
        let mut ok = nominal;
        let mut worst = execution.final_error.distance;
        let r = scenario.sim.robust_mu;
        if ok && r > 0.0 {
            for factor in [1.0 - r, 1.0 + r] {
                let e = execute_with_friction(scenario, &plan, backend, factor)?;
                ok &= accepted(scenario, &e);
                worst = worst.max(e.final_error.distance);
            }
        }
        let rank = (!nominal, worst);
        if proof.kept.is_none() || rank < kept_rank {
            kept_rank = rank;
            proof.kept = Some(Kept { plan, execution });
        }
        if ok {
            break;
        }
    }
    Ok(proof)
}

/// Executes `plan` with the object's friction against the fingers scaled by `factor` in the
/// simulation (the ground's is the scenario's).
fn execute_with_friction(
    scenario: &Scenario,
    plan: &ContactPlan,
    backend: Backend,
    factor: f64,
) -> Result<Execution, RunError> {
    let mut scene = Scene::of(scenario.task());
    scene.object.mu *= factor;
    execute_in(&scene, scenario, plan, backend, None)
}

/// Executes the kept plan once more with a recorder; returns the recording.
fn record_kept(
    scenario: &Scenario,
    plan: &ContactPlan,
    backend: Backend,
    file: &Path,
) -> Result<PathBuf, RunError> {
    let mut recorder = Recorder::create(file, scenario.task())?;
    recorder.plan(plan);
    execute_plan(scenario, plan, backend, Some(&mut recorder))?;
    Ok(recorder.finish()?)
}

impl TaskResult {
    /// The result line of a run.
    fn of(r: &RunRecord) -> Self {
        let execution = r.execution;
        Self {
            task: r.scenario.task().name.clone(),
            scenario: r.path.to_path_buf(),
            backend: r.backend,
            status: r.outcome.status,
            evaluations: r.outcome.evaluations,
            feasible_plans: r.feasible_plans,
            plans_executed: r.plans_executed,
            accepted: execution.is_some_and(|e| accepted(r.scenario, e)),
            sequence: r.plan.map(|p| p.contact_sequence().to_text()),
            plan_time_s: r.outcome.times.total,
            plan_error: r
                .plan
                .map(|p| [p.evaluation.error_cm, p.evaluation.error_deg]),
            sim_error: execution.map(|e| [e.error_cm, e.error_deg]),
            dropped: execution.is_some_and(|e| e.dropped),
            tipped: execution.is_some_and(|e| e.tipped),
            tracking_rms_m: execution.map(|e| e.tracking_rms_m),
            sim_time_s: execution.map_or(0.0, |e| e.wall_time_s),
            realtime_factor: execution.map_or(0.0, |e| e.realtime_factor),
            recording: r.recording.clone(),
            motion: None,
            motion_file: None,
            why: r.outcome.why.clone(),
        }
    }

    /// The line of a goal-only task for which no motion was planned: its search's totals.
    fn without_motion(goal: &GoalTask, backend: Backend, search: MotionSearch) -> Self {
        Self {
            task: goal.name.clone(),
            scenario: goal.path.clone(),
            backend,
            // No legal sequence when nothing could be tried or every contact search was
            // exhausted; else some search ran out of budget.
            status: match search.tried.iter().all(|t| t.exhausted) {
                true => SearchStatus::NoLegalSequence,
                false => SearchStatus::BudgetExhausted,
            },
            evaluations: search.evaluations,
            feasible_plans: 0,
            plans_executed: 0,
            accepted: false,
            sequence: None,
            plan_time_s: search.tried.iter().fold(0.0, |a, t| a + t.plan_time_s),
            plan_error: None,
            sim_error: None,
            dropped: false,
            tipped: false,
            tracking_rms_m: None,
            sim_time_s: 0.0,
            realtime_factor: 0.0,
            recording: None,
            motion: Some(search),
            motion_file: None,
            why: None,
        }
    }
}

/// Plans and proves the scenario file `path` of either kind (see [`run_scenario`] and
/// [`run_goal_in_world`]); `tune` adjusts every scenario before it is planned (search overrides).
/// A goal-only task's found motion is written to `motion_out` as an ordinary scenario.
pub fn run_path(
    path: &Path,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
    motion_out: Option<&Path>,
    tune: &dyn Fn(&mut Scenario),
) -> Result<RunOutput, RunError> {
    match Loaded::load(path)? {
        Loaded::Motion(mut scenario) => {
            tune(&mut scenario);
            run_scenario(&scenario, path, policy, backend, record)
        }
        Loaded::Goal(goal) => {
            run_goal_in_world(&goal, None, policy, backend, record, motion_out, tune)
        }
    }
}

/// A goal-only task: its motion searched with the whole run as the oracle (each candidate
/// motion planned and its feasible plans proved in simulation as [`run_scenario`] does; one
/// without a feasible plan is not simulated), until a
/// motion is planned and its execution accepted. The kept motion is the accepted one, else the
/// planned one whose execution ended closest to the goal; it is recorded to `record` and
/// written to `motion_out`. The result's evaluations and plan time are the whole search's.
/// With a `world` (a campaign's mismatch), the motion is searched and proved in the belief,
/// then the kept motion is run as [`run_in_world`] runs a task (planned again, the same way,
/// and its kept plan executed once in the world's version of the motion): that is the result.
pub fn run_goal_in_world(
    goal: &GoalTask,
    world: Option<&GoalTask>,
    policy: &dyn PolicyValue,
    backend: Backend,
    record: Option<&Path>,
    motion_out: Option<&Path>,
    tune: &dyn Fn(&mut Scenario),
) -> Result<RunOutput, RunError> {
    let (search, kept) = goal.search(|candidate| {
        let mut scenario = candidate.clone();
        tune(&mut scenario);
        let out = run_task(&scenario, None, &goal.path, policy, backend, None, false)?;
        let judgement = judge(&out);
        Ok::<_, RunError>(((scenario, out), judgement))
    })?;
    let Some(kept) = kept else {
        return Ok(RunOutput {
            result: TaskResult::without_motion(goal, backend, search),
            plan: None,
            execution: None,
            first_sim_error: None,
        });
    };
    let (scenario, mut out) = kept.result;
    if let Some(world) = world {
        let real = world.scenario(&kept.candidate)?;
        out = run_in_world(&scenario, Some(&real), &goal.path, policy, backend, record)?;
    } else if let (Some(file), Some(plan)) = (record, &out.plan) {
        out.result.recording = Some(record_kept(&scenario, plan, backend, file)?);
    }
    if let Some(file) = motion_out {
        let text = goal.motion_toml(&kept.candidate)?;
        crate::atomic::write(file, text.as_bytes()).map_err(|source| RunError::Io {
            file: file.to_path_buf(),
            source,
        })?;
        out.result.motion_file = Some(file.to_path_buf());
    }
    out.result.evaluations = search.evaluations;
    out.result.plan_time_s = search.tried.iter().fold(0.0, |a, t| a + t.plan_time_s);
    out.result.motion = Some(search);
    Ok(out)
}

/// What a run says of its motion: planned when the search found a feasible plan, accepted
/// when that plan's execution was accepted as well.
fn judge(out: &RunOutput) -> Judgement {
    let r = &out.result;
    let planned = r.status == SearchStatus::Found;
    let simulated = match r.sim_error {
        Some([cm, deg]) => format!("simulated {cm:.2} cm, {deg:.2} deg"),
        None => "not simulated".into(),
    };
    Judgement {
        planned,
        accepted: planned && r.accepted,
        exhausted: r.status == SearchStatus::NoLegalSequence,
        evaluations: r.evaluations,
        plan_time_s: r.plan_time_s,
        score: out
            .execution
            .as_ref()
            .map_or(f64::INFINITY, |e| e.final_error.distance),
        outcome: format!(
            "{:?} after {} evaluations; {simulated}{}{}",
            r.status,
            r.evaluations,
            if planned && !r.accepted {
                " (not accepted)"
            } else {
                ""
            },
            r.why
                .as_ref()
                .map_or(String::new(), |w| format!("; why: {w}"))
        ),
    }
}

/// Executes a plan of `scenario` on `backend`, feeding `recorder` if given.
pub fn execute_plan(
    scenario: &Scenario,
    plan: &ContactPlan,
    backend: Backend,
    recorder: Option<&mut Recorder>,
) -> Result<Execution, RunError> {
    execute_in(
        &Scene::of(scenario.task()),
        scenario,
        plan,
        backend,
        recorder,
    )
}

/// Executes `plan` open-loop in `scene` with the scenario's simulation settings.
fn execute_in(
    scene: &Scene,
    scenario: &Scenario,
    plan: &ContactPlan,
    backend: Backend,
    recorder: Option<&mut Recorder>,
) -> Result<Execution, RunError> {
    let mut sim = backend.build(scene, &scenario.sim)?;
    let mut none = ();
    let observer: &mut dyn crate::sim::execute::ExecutionObserver = match recorder {
        Some(r) => r,
        None => &mut none,
    };
    let inputs = ExecutionInputs {
        plan,
        fingers: &scene.fingers,
        settings: &scenario.sim,
        beta: scenario.problem.settings().score.beta,
    };
    Ok(execute(&inputs, sim.as_mut(), observer))
}

/// The lines of a results file, for resuming (none when there is no file).
#[derive(Debug, Default)]
pub struct EarlierResults {
    /// The complete lines, in file order.
    pub lines: Vec<ResultLine>,
    /// A last line without its newline (a run killed while writing it) was cut off the file.
    pub torn: bool,
}

/// Results already in a results file, for resuming. A last line without its newline is cut
/// off the file, so the next result starts a line of its own, and its task runs again; any
/// other line that is not a result is an error naming the line.
pub fn read_results(path: &Path) -> Result<EarlierResults, RunError> {
    let io = |source| RunError::Io {
        file: path.to_path_buf(),
        source,
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(EarlierResults::default()),
        Err(e) => return Err(io(e)),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let torn = complete < text.len();
    if torn {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        file.set_len(complete as u64).map_err(io)?;
    }
    let lines = text[..complete]
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let bad = |reason: String| RunError::Results {
                file: path.to_path_buf(),
                line: i + 1,
                reason,
            };
            let read: ResultLine = serde_json::from_str(line).map_err(|e| bad(e.to_string()))?;
            match read.format == RESULTS_FORMAT {
                true => Ok(read),
                false => Err(bad(format!(
                    "format `{}`, this dexplan reads `{RESULTS_FORMAT}`",
                    read.format
                ))),
            }
        })
        .collect::<Result<_, _>>()?;
    Ok(EarlierResults { lines, torn })
}

/// Appends one result line and flushes it to disk.
pub fn append_result(path: &Path, line: &ResultLine) -> Result<(), RunError> {
    let text = serde_json::to_string(line).expect("results serialise");
    crate::atomic::append_line(path, &text).map_err(|source| RunError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// How to run a suite.
#[derive(Debug, Clone)]
pub struct SuiteOptions {
    /// Backend to execute on.
    pub backend: Backend,
    /// Scenarios run in parallel.
    pub threads: usize,
    /// Output folder (results.jsonl, summary.md, plots, recordings).
    pub out: PathBuf,
    /// Write a recording per task into the output folder.
    pub record: bool,
    /// The model file guiding the searches (its bytes are part of each result's inputs).
    pub model: Option<PathBuf>,
}

/// What happened to one scenario of a suite.
#[derive(Debug)]
pub enum SuiteEvent {
    /// Already in the results file from an earlier run.
    Resumed(TaskResult),
    /// Run now.
    Done(TaskResult),
    /// Could not be run (the error names the scenario); the suite goes on.
    Failed(PathBuf, RunError),
    /// The results file ended in a torn line (a run killed while writing it), now dropped.
    TornLine(PathBuf),
}

/// Runs every scenario of `scenarios` not yet in `out/results.jsonl` with the same inputs
/// (planned with `policy`, executed on the backend), appending each result as soon as it is
/// done; `on_event` sees every scenario (for progress). An earlier result of a scenario on this
/// backend made from other inputs is an error: nothing is run. Returns the results in suite
/// order.
pub fn run_suite(
    scenarios: &[PathBuf],
    policy: &dyn PolicyValue,
    options: &SuiteOptions,
    on_event: &mut dyn FnMut(&SuiteEvent),
) -> Result<Vec<TaskResult>, RunError> {
    std::fs::create_dir_all(&options.out).map_err(|source| RunError::Io {
        file: options.out.clone(),
        source,
    })?;
    let results_file = options.out.join("results.jsonl");
    let inputs = scenarios
        .iter()
        .map(|s| Inputs::of(s, options.model.as_deref()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| RunError::Io {
            file: options.model.clone().unwrap_or_default(),
            source,
        })?;
    let earlier = read_results(&results_file)?;
    if earlier.torn {
        on_event(&SuiteEvent::TornLine(results_file.clone()));
    }
    let mut done = resumed(scenarios, &inputs, options.backend, &earlier, &results_file)?;
    for r in done.iter().flatten() {
        on_event(&SuiteEvent::Resumed(r.clone()));
    }
    let todo: Vec<usize> = (0..scenarios.len())
        .filter(|&i| done[i].is_none())
        .collect();
    let work = |&i: &usize| {
        let path = &scenarios[i];
        let record = options
            .record
            .then(|| options.out.join(format!("{}.rrd", file_stem(path))));
        let motion = options.out.join(format!("{}.motion.toml", file_stem(path)));
        run_path(
            path,
            policy,
            options.backend,
            record.as_deref(),
            Some(&motion),
            &|_| {},
        )
        .map(|o| o.result)
    };
    pool::run(&todo, options.threads, work, |k, result| {
        let i = todo[k];
        match result {
            Ok(r) => {
                let line = ResultLine {
                    format: RESULTS_FORMAT.into(),
                    result: r,
                    inputs: inputs[i].clone(),
                };
                append_result(&results_file, &line)?;
                on_event(&SuiteEvent::Done(line.result.clone()));
                done[i] = Some(line.result);
            }
            Err(e) => on_event(&SuiteEvent::Failed(scenarios[i].clone(), e)),
        }
        Ok::<(), RunError>(())
    })?;
    Ok(done.into_iter().flatten().collect())
}

/// The earlier result of each scenario on `backend` (the first line of it); an error when one
/// was made from other inputs.
fn resumed(
    scenarios: &[PathBuf],
    inputs: &[Inputs],
    backend: Backend,
    earlier: &EarlierResults,
    file: &Path,
) -> Result<Vec<Option<TaskResult>>, RunError> {
    scenarios
        .iter()
        .zip(inputs)
        .map(|(s, now)| {
            let found = earlier
                .lines
                .iter()
                .enumerate()
                .find(|(_, l)| &l.result.scenario == s && l.result.backend == backend);
            let Some((i, line)) = found else {
                return Ok(None);
            };
            match now.changed(&line.inputs) {
                None => Ok(Some(line.result.clone())),
                Some(changed) => Err(RunError::Stale {
                    file: file.to_path_buf(),
                    line: i + 1,
                    task: line.result.task.clone(),
                    changed,
                }),
            }
        })
        .collect()
}

fn file_stem(path: &Path) -> String {
    path.file_stem()
        .map_or("task".into(), |s| s.to_string_lossy().into_owned())
}
