//! Paper Table I's runs: random SC composites of several lengths (none in the training data),
//! each planned by every guide (the untrained and the learned search); the same for mixed
//! composites of several primitives.

use super::{Constraints, Run};
use crate::learn::LearnError;
use crate::learn::tasks::{SC_ONLY, TEST_SEED_BASE, composite_task};
use crate::motion::Primitive;
use crate::plan::Problem;
use crate::plan::mcts::MctsSettings;
use crate::plan::modes::ModeRules;
use crate::plan::policy::PolicyValue;
use crate::plan::stages::plan;
use crate::pool;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// What the table runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Settings {
    /// The base scenario of the tasks.
    pub scenario: PathBuf,
    /// Segments per task, one row pair each (T = 48 · segments).
    pub segments: Vec<usize>,
    /// The primitives each segment is drawn from (the paper's table: SC only).
    pub primitives: Vec<Primitive>,
    /// Tasks per length (the paper: 20).
    pub tasks: usize,
    /// Index of the first motion seed tried per length (the paper's table: 0). A set drawn
    /// further on, e.g. from 500, is held apart from the table's own tasks: choices about
    /// training are judged there, so the table stays a test.
    pub first_task: usize,
    /// Evaluation budget (the paper: 50).
    pub budget: usize,
    /// Tasks planned in parallel (each search itself runs one evaluation at a time).
    pub workers: usize,
    /// Segments per stage of a staged search (`[planner.mcts] stage_segments`); `None`: the
    /// base scenario's.
    pub stage_segments: Option<usize>,
    /// Searches per task and guide, with search seeds 0, 1, … (the paper's table: 1). Each is
    /// a run of the table: with a few, a guide's average no longer hangs on the luck of one
    /// seed's random tie-breaks and draws.
    pub search_seeds: usize,
    /// ADMM restarts from other locations (`[planner.admm] restarts`); `None`: the base
    /// scenario's.
    pub admm_restarts: Option<usize>,
}

impl Default for Table1Settings {
    fn default() -> Self {
        Self {
            scenario: PathBuf::from(crate::learn::tasks::BASE_SCENARIO),
            segments: vec![1, 2, 3, 4, 6, 8],
            primitives: SC_ONLY.to_vec(),
            tasks: 20,
            first_task: 0,
            budget: 50,
            workers: 2,
            stage_segments: None,
            search_seeds: 1,
            admm_restarts: None,
        }
    }
}

/// Seeds tried per length before giving up on finding enough test tasks.
const MAX_SEEDS: usize = 1000;

/// The motion seed of test task `i` with `segments` segments (never a training seed).
pub fn test_seed(segments: usize, i: usize) -> u64 {
    TEST_SEED_BASE + 1000 * segments as u64 + i as u64
}

/// One planning run of the table (a line of its runs file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// A test task with its reachability solved.
pub struct TestTask {
    /// Motion seed.
    pub seed: u64,
    /// The planning problem.
    pub problem: Problem,
    /// Wall time of its reachability IK [s].
    pub ik_s: f64,
}

/// The test tasks of one length: the first `tasks` motion seeds whose task has a complete
/// legal sequence (a composite can wander where a finger reaches no region), and how many seeds
/// were passed over.
pub struct TestTasks {
    /// Segments per task.
    pub segments: usize,
    /// The tasks in seed order.
    pub tasks: Vec<TestTask>,
    /// Seeds passed over: no complete legal sequence exists.
    pub skipped: usize,
}

/// A drawn task and whether it has a complete legal sequence.
struct Candidate {
    task: TestTask,
    complete: bool,
}

/// Draws the test tasks of every length (in parallel over `settings.workers`).
pub fn test_tasks(settings: &Table1Settings) -> Result<Vec<TestTasks>, LearnError> {
    settings
        .segments
        .iter()
        .map(|&segments| test_tasks_of(settings, segments))
        .collect()
}

/// The test tasks of one length: candidates drawn a batch of `workers` at a time, in order.
fn test_tasks_of(settings: &Table1Settings, segments: usize) -> Result<TestTasks, LearnError> {
    let mut set = TestTasks {
        segments,
        tasks: Vec::new(),
        skipped: 0,
    };
    let mut i = settings.first_task;
    while set.tasks.len() < settings.tasks && i < settings.first_task + MAX_SEEDS {
        let batch: Vec<usize> = (i..i + settings.workers.max(1)).collect();
        i += batch.len();
        let drawn = pool::map(
            &batch,
            batch.len(),
            |&k| candidate(settings, segments, k),
            |_, _| (),
        );
        for c in drawn {
            let c = c?;
            if !c.complete {
                set.skipped += 1;
            } else if set.tasks.len() < settings.tasks {
                set.tasks.push(c.task);
            }
        }
    }
    Ok(set)
}

/// Test task `k` of a length, its reachability solved and its legal sequences checked.
fn candidate(
    settings: &Table1Settings,
    segments: usize,
    k: usize,
) -> Result<Candidate, LearnError> {
    let seed = test_seed(segments, k);
    let mut problem = composite_task(&settings.scenario, &settings.primitives, segments, seed)?;
    if let Some(k) = settings.admm_restarts {
        problem.settings_mut().admm.restarts = k;
    }
    let t0 = Instant::now();
    let complete = ModeRules::new(&problem.task, problem.reachability()).has_complete_sequence();
    let ik_s = t0.elapsed().as_secs_f64();
    Ok(Candidate {
        task: TestTask {
            seed,
            problem,
            ik_s,
        },
        complete,
    })
}

/// A guide with the name its runs carry.
#[derive(Clone, Copy)]
pub struct NamedGuide<'a> {
    /// "untrained" or the model's name.
    pub name: &'a str,
    /// The guide.
    pub guide: &'a dyn PolicyValue,
}

/// Plans every test task with every guide, `settings.workers` tasks at a time; `done` sees
/// each task's runs as it finishes. Returns the runs grouped by length, task, guide.
pub fn run_table1(
    settings: &Table1Settings,
    sets: &[TestTasks],
    guides: &[NamedGuide],
    done: &mut dyn FnMut(&[Table1Run]),
) -> Vec<Table1Run> {
    let jobs: Vec<(usize, &TestTask)> = sets
        .iter()
        .flat_map(|s| s.tasks.iter().map(move |t| (s.segments, t)))
        .collect();
    let work =
        |&(segments, task): &(usize, &TestTask)| plan_test_task(settings, guides, segments, task);
    pool::map(&jobs, settings.workers, work, |_, runs| done(runs))
        .into_iter()
        .flatten()
        .collect()
}

/// One test task planned by every guide with every search seed (one evaluation at a time).
fn plan_test_task(
    settings: &Table1Settings,
    guides: &[NamedGuide],
    segments: usize,
    task: &TestTask,
) -> Vec<Table1Run> {
    let problem = &task.problem;
    let base = &problem.settings().mcts;
    let mut runs = Vec::new();
    for seed in 0..settings.search_seeds.max(1) as u64 {
        let mcts = MctsSettings {
            budget: settings.budget,
            seed,
            threads: 1,
            stage_segments: settings.stage_segments.unwrap_or(base.stage_segments),
            ..base.clone()
        };
        for g in guides {
            let o = plan(problem, g.guide, &mcts);
            runs.push(Table1Run {
                segments,
                steps: problem.task.trajectory.len(),
                model: g.name.to_string(),
                motion_seed: task.seed,
                ik_s: task.ik_s,
                run: Run::of(
                    Constraints::Scenario,
                    &problem.task.name,
                    seed,
                    &o,
                    o.times.total - o.times.ik,
                ),
            });
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seeds(first_task: usize, tasks: usize) -> Vec<u64> {
        let settings = Table1Settings {
            segments: vec![1],
            tasks,
            first_task,
            workers: 1,
            ..Table1Settings::default()
        };
        let sets = test_tasks(&settings).unwrap();
        sets[0].tasks.iter().map(|t| t.seed).collect()
    }

    #[test]
    fn a_later_first_task_draws_the_tasks_that_follow_the_tables_own() {
        let from_zero = seeds(0, 5);
        let held_apart = seeds(3, 2);
        assert!(held_apart.iter().all(|&s| s >= test_seed(1, 3)));
        let expected: Vec<u64> = from_zero
            .into_iter()
            .filter(|&s| s >= test_seed(1, 3))
            .take(2)
            .collect();
        assert_eq!(held_apart, expected);
    }

    #[test]
    fn every_search_seed_is_a_run_of_its_own() {
        let settings = Table1Settings {
            segments: vec![2],
            tasks: 1,
            workers: 1,
            budget: 5,
            search_seeds: 3,
            ..Table1Settings::default()
        };
        let sets = test_tasks(&settings).unwrap();
        let guide = crate::plan::policy::Uniform;
        let guides = [NamedGuide {
            name: "untrained",
            guide: &guide,
        }];
        let runs = run_table1(&settings, &sets, &guides, &mut |_| {});
        let seeds: Vec<u64> = runs.iter().map(|r| r.run.seed).collect();
        assert_eq!(seeds, [0, 1, 2]);
        // Each run is the search with its seed, planned on its own.
        let problem = &sets[0].tasks[0].problem;
        for r in &runs {
            let alone = plan(
                problem,
                &guide,
                &MctsSettings {
                    budget: 5,
                    seed: r.run.seed,
                    ..problem.settings().mcts.clone()
                },
            );
            assert_eq!(r.run.evaluations, alone.evaluations);
            assert_eq!(r.run.status, alone.status);
        }
    }
}
