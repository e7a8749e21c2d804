//! Paper Table I reproduced: random SC composites of several lengths (none in the training
//! data) planned by the untrained and the learned search, next to the paper's numbers.

use super::paper::PaperTables;
use super::table3::{Constraints, Run, Summary};
use crate::learn::LearnError;
use crate::learn::tasks::{TEST_SEED_BASE, composite_task};
use crate::plan::mcts::{MctsSettings, plan};
use crate::plan::modes::ModeRules;
use crate::plan::policy::PolicyValue;
use crate::task::Task;
use serde::Serialize;
use std::fmt::Write;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What the table runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Settings {
    /// The base scenario of the tasks.
    pub scenario: PathBuf,
    /// Segments per task, one row pair each (T = 48 · segments).
    pub segments: Vec<usize>,
    /// Tasks per length (the paper: 20).
    pub tasks: usize,
    /// Evaluation budget (the paper: 50).
    pub budget: usize,
    /// Tasks planned in parallel (each search itself runs one evaluation at a time).
    pub workers: usize,
}

impl Default for Table1Settings {
    fn default() -> Self {
        Self {
            scenario: PathBuf::from(crate::learn::tasks::BASE_SCENARIO),
            segments: vec![1, 2, 3, 4, 6, 8],
            tasks: 20,
            budget: 50,
            workers: 2,
        }
    }
}

/// The motion seed of test task `i` with `segments` segments (never a training seed).
pub fn test_seed(segments: usize, i: usize) -> u64 {
    TEST_SEED_BASE + 1000 * segments as u64 + i as u64
}

/// One planning run of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table1Run {
    /// Segments in the composite.
    pub segments: usize,
    /// Steps T.
    pub steps: usize,
    /// Which guide: "untrained" or the model's name.
    pub model: String,
    /// Motion seed of the task.
    pub motion_seed: u64,
    /// Reachability IK of the task [s] (once per task, not in `run.time_s`).
    pub ik_s: f64,
    /// The search.
    pub run: Run,
}

/// The test tasks of one length: the first `tasks` motion seeds whose task has a complete
/// legal sequence (a composite can wander where a finger reaches no region), and how many seeds
/// were passed over.
pub struct TestTasks {
    /// Segments per task.
    pub segments: usize,
    /// The tasks with their motion seeds, reachability solved.
    pub tasks: Vec<(u64, Task, f64)>,
    /// Seeds passed over: no complete legal sequence exists.
    pub skipped: usize,
}

/// Draws the test tasks of every length (in parallel over `settings.workers`).
pub fn test_tasks(settings: &Table1Settings) -> Result<Vec<TestTasks>, LearnError> {
    let mut out = Vec::new();
    for &segments in &settings.segments {
        let mut set = TestTasks {
            segments,
            tasks: Vec::new(),
            skipped: 0,
        };
        let mut i = 0;
        while set.tasks.len() < settings.tasks {
            let batch: Vec<usize> = (i..i + settings.workers.max(1)).collect();
            i += batch.len();
            let built: Vec<Result<(u64, Task, f64, bool), LearnError>> =
                std::thread::scope(|scope| {
                    let handles: Vec<_> = batch
                        .iter()
                        .map(|&k| {
                            scope.spawn(move || {
                                let seed = test_seed(segments, k);
                                let task = composite_task(&settings.scenario, segments, seed)?;
                                let t0 = std::time::Instant::now();
                                let ok = ModeRules::new(&task, task.reachability())
                                    .has_complete_sequence();
                                Ok((seed, task, t0.elapsed().as_secs_f64(), ok))
                            })
                        })
                        .collect();
                    handles
                        .into_iter()
                        .map(|h| h.join().expect("no task builder panics"))
                        .collect()
                });
            for b in built {
                let (seed, task, ik, ok) = b?;
                if !ok {
                    set.skipped += 1;
                } else if set.tasks.len() < settings.tasks {
                    set.tasks.push((seed, task, ik));
                }
            }
            if i >= 1000 {
                break;
            }
        }
        out.push(set);
    }
    Ok(out)
}

/// Plans every test task with every guide (`guides[k].0` names it); `done` is called after
/// each run. Returns the runs grouped by length, task, guide.
pub fn run_table1(
    settings: &Table1Settings,
    sets: &[TestTasks],
    guides: &[(&str, &dyn PolicyValue)],
    done: &(dyn Fn(&Table1Run) + Sync),
) -> Vec<Table1Run> {
    let jobs: Vec<(usize, &(u64, Task, f64))> = sets
        .iter()
        .flat_map(|s| s.tasks.iter().map(move |t| (s.segments, t)))
        .collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Vec<Table1Run>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..settings.workers.max(1) {
            scope.spawn(|| {
                loop {
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(segments, (seed, task, ik))) = jobs.get(j) else {
                        break;
                    };
                    let r = run_task(settings, guides, segments, *seed, task, *ik, done);
                    results.lock().expect("no worker panics").push((j, r));
                }
            });
        }
    });
    let mut results = results.into_inner().expect("no worker panics");
    results.sort_by_key(|(j, _)| *j);
    results.into_iter().flat_map(|(_, r)| r).collect()
}

fn run_task(
    settings: &Table1Settings,
    guides: &[(&str, &dyn PolicyValue)],
    segments: usize,
    seed: u64,
    task: &Task,
    ik_s: f64,
    done: &(dyn Fn(&Table1Run) + Sync),
) -> Vec<Table1Run> {
    let mcts = MctsSettings {
        budget: settings.budget,
        seed: 0,
        threads: 1,
        ..task.planner.mcts.clone()
    };
    let mut out = Vec::new();
    for (name, guide) in guides {
        let o = plan(task, *guide, &mcts);
        let (error_cm, error_deg) = o.plan.as_ref().map_or((f64::NAN, f64::NAN), |p| {
            (p.evaluation.error_cm, p.evaluation.error_deg)
        });
        let run = Table1Run {
            segments,
            steps: task.trajectory.len(),
            model: name.to_string(),
            motion_seed: seed,
            ik_s,
            run: Run {
                constraints: Constraints::Scenario,
                task: task.name.clone(),
                seed: 0,
                status: o.status,
                evaluations: o.evaluations,
                time_s: o.times.total - o.times.ik,
                error_cm,
                error_deg,
            },
        };
        done(&run);
        out.push(run);
    }
    out
}

/// The Markdown report: one row per length and guide, the paper's row beside it.
pub fn markdown(
    runs: &[Table1Run],
    sets: &[TestTasks],
    settings: &Table1Settings,
    notes: &str,
    command: &str,
) -> String {
    let paper = PaperTables::load();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table I reproduced: learned vs untrained search on random SC composites\n"
    );
    let _ = writeln!(
        s,
        "{} random SC composite tasks per length (motion seeds {} + 1000·segments + i, never a \
         training seed; a seed whose task has no complete legal sequence, because the \
         composite wanders where the fingers reach no region for some mode, is passed over and \
         counted in the last column), each planned once by the untrained search (uniform prior, value 0) and \
         once by the learned one, budget {}, search seed 0, one evaluation at a time, {} tasks \
         in parallel, the other search settings the base scenario's (by default the first \
         rollout of a search takes the likeliest mode at every step, later ones draw from the \
         prior). Success: a feasible sequence (D ≤ 0.03) within the budget. Errors are the \
         plan's integrated final pose error (SPEC §3), averaged over successful runs as in the \
         paper. Times exclude the reachability IK, solved once per task before both searches \
         (its mean is given per length). Paper figures: its Table I (Python, the authors' \
         machine); it has no T = 288 or 384.\n",
        settings.tasks, TEST_SEED_BASE, settings.budget, settings.workers
    );
    let _ = writeln!(s, "Machine: {}  ", super::machine_line());
    let _ = writeln!(s, "Regenerate: `{command}`\n");
    if !notes.is_empty() {
        let _ = writeln!(s, "{notes}\n");
    }
    let _ = writeln!(
        s,
        "| T | guide | success | paper | evals avg / worst | paper | time avg / worst [s] | paper [s] | error avg [cm, °] | paper | error worst [cm, °] | paper | IK [s] | seeds passed over |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut groups: Vec<(usize, String)> = Vec::new();
    for r in runs {
        let key = (r.steps, r.model.clone());
        if !groups.contains(&key) {
            groups.push(key);
        }
    }
    groups.sort_by_key(|(t, m)| (*t, m != "untrained"));
    for (t, model) in groups {
        let these: Vec<&Table1Run> = runs
            .iter()
            .filter(|r| r.steps == t && r.model == model)
            .collect();
        let plain: Vec<Run> = these.iter().map(|r| r.run.clone()).collect();
        let m = Summary::of(&plain);
        let ik = these.iter().map(|r| r.ik_s).sum::<f64>() / these.len().max(1) as f64;
        let kind = if model == "untrained" {
            "untrained"
        } else {
            "trained"
        };
        let p = paper.table1.iter().find(|p| p.t == t && p.model == kind);
        let skipped = sets
            .iter()
            .find(|set| set.tasks.first().is_some_and(|x| x.1.trajectory.len() == t))
            .map_or(0, |set| set.skipped);
        let na = || "–".to_string();
        let _ = writeln!(
            s,
            "| {t} | {model} | {}/{} | {} | {:.2} / {} | {} | {:.2} / {:.2} | {} | {:.2}, {:.2} | {} | {:.2}, {:.2} | {} | {ik:.2} | {skipped} |",
            m.success,
            m.runs,
            p.map_or_else(na, |p| format!("{}/20", p.success)),
            m.evals.0,
            m.evals.1,
            p.map_or_else(na, |p| format!(
                "{} / {}",
                p.metrics.evals_avg, p.metrics.evals_worst
            )),
            m.time.0,
            m.time.1,
            p.map_or_else(na, |p| format!(
                "{:.2} / {:.2}",
                p.metrics.time_avg, p.metrics.time_worst
            )),
            m.error_avg.0,
            m.error_avg.1,
            p.map_or_else(na, |p| format!(
                "{:.2}, {:.2}",
                p.metrics.error_avg[0], p.metrics.error_avg[1]
            )),
            m.error_worst.0,
            m.error_worst.1,
            p.map_or_else(na, |p| format!(
                "{:.2}, {:.2}",
                p.metrics.error_worst[0], p.metrics.error_worst[1]
            )),
        );
    }
    s
}
