//! The one worker pool of dexplan: suites, data collection, the tables and the search's
//! parallel evaluations all run their jobs through it.
//!
//! Jobs are handed out in order to at most `workers` scoped threads; each result comes back to
//! the calling thread as soon as it is done (so progress can be shown and results written as
//! they finish), and [`map`] returns them in job order. With one worker or one job everything
//! runs on the calling thread.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// Runs `work(&jobs[i])` for every job on up to `workers` threads and calls `done(i, result)`
/// on the calling thread as each one finishes. When `done` returns an error no further job is
/// started, the jobs under way finish, and the error is returned.
pub fn run<T, R, E>(
    jobs: &[T],
    workers: usize,
    work: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(usize, R) -> Result<(), E>,
) -> Result<(), E>
where
    T: Sync,
    R: Send,
{
    let workers = workers.clamp(1, jobs.len().max(1));
    if workers == 1 {
        for (i, job) in jobs.iter().enumerate() {
            done(i, work(job))?;
        }
        return Ok(());
    }
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (send, receive) = mpsc::channel::<(usize, R)>();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let send = send.clone();
            let (next, stop, work) = (&next, &stop, &work);
            scope.spawn(move || {
                while !stop.load(Ordering::SeqCst) {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { break };
                    if send.send((i, work(job))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(send);
        for (i, result) in receive {
            if let Err(e) = done(i, result) {
                stop.store(true, Ordering::SeqCst);
                return Err(e);
            }
        }
        Ok(())
    })
}

/// Runs `work` over every job on up to `workers` threads; `done(i, &result)` sees each result
/// as it finishes; returns the results in job order.
pub fn map<T, R>(
    jobs: &[T],
    workers: usize,
    work: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(usize, &R),
) -> Vec<R>
where
    T: Sync,
    R: Send,
{
    let mut results: Vec<Option<R>> = std::iter::repeat_with(|| None).take(jobs.len()).collect();
    let finished = run(jobs, workers, work, |i, r| {
        done(i, &r);
        results[i] = Some(r);
        Ok::<(), std::convert::Infallible>(())
    });
    let Ok(()) = finished;
    results
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_job_order_on_any_number_of_workers() {
        let jobs: Vec<u64> = (0..37).collect();
        for workers in [1, 2, 5] {
            let mut seen = Vec::new();
            let out = map(&jobs, workers, |&j| j * j, |i, _| seen.push(i));
            assert_eq!(out, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
            seen.sort();
            assert_eq!(seen, (0..37).collect::<Vec<_>>());
        }
    }

    #[test]
    fn an_error_in_done_stops_handing_out_jobs() {
        let jobs: Vec<usize> = (0..1000).collect();
        let started = AtomicUsize::new(0);
        let r = run(
            &jobs,
            2,
            |&j| {
                started.fetch_add(1, Ordering::SeqCst);
                std::thread::sleep(std::time::Duration::from_millis(1));
                j
            },
            |_, j| if j == 3 { Err(j) } else { Ok(()) },
        );
        assert_eq!(r, Err(3));
        assert!(started.load(Ordering::SeqCst) < 1000);
    }
}
