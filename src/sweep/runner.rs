//! Running a sweep: validate and plan every point to run before touching anything,
//! then run the points `jobs` at a time (each through `crate::run`, quiet), report
//! progress, and write the summary.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use super::disk::{check_summaries, lock_dir, plan_point, remove_stale, Plan};
use super::plan::{open, Sweep};
use super::progress::{duration_text, SweepProgress};
use super::summary::{read_row, write_summary};
use super::usr1::Running;
use super::{Action, Point, PointReport, SweepReport};
use crate::driver::control::LIMIT_FRACTION;
use crate::driver::{Progress, ResumeOptions, RunOptions};
use crate::error::{InputError, RunError};

/// How to run a sweep (the command line's options).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    /// Run only this point (a SLURM job-array task).
    pub task_index: Option<usize>,
    /// Points run at the same time (>= 1).
    pub jobs: usize,
    /// Also re-run points whose complete output was made by another scene.
    pub force: bool,
    /// `--max-hours`: the wall-time limit of the whole sweep, from its start.
    pub max_hours: Option<f64>,
    /// `Auto`: a timestamped line per finished point with the overall progress and ETA
    /// on stderr (above a progress bar on a terminal); `Quiet`: nothing.
    pub progress: Progress,
}

/// [`run_sweep_with`] with progress lines on stderr (`Progress::Auto`).
pub fn run_sweep(
    file: &Path,
    dir: &Path,
    task_index: Option<usize>,
    jobs: usize,
    force: bool,
) -> Result<SweepReport, RunError> {
    run_sweep_with(
        file,
        dir,
        &SweepOptions {
            task_index,
            jobs,
            force,
            max_hours: None,
            progress: Progress::Auto,
        },
    )
}

/// Runs a sweep: every point (or, with `task_index = Some(i)`, only point i, for a SLURM
/// job array) into `dir/point_<i>.h5`, `jobs` points at a time, each through
/// `crate::driver::run` (quiet).
///
/// Before anything runs or is created, the sweep's scenes are validated (an error names
/// the sweep file, the point and the key: `RunError::Input`, exit code 2): every point
/// without `task_index`; with it, the task's point and every value of every key at its
/// first point ([`Sweep::first_occurrences`]), so a task of a large array does not
/// parse the whole grid. Then the existing outputs of the points to run are looked at:
/// a complete one made by the same scene is skipped, a complete one made by another
/// scene is an input error (with `force`: run again), an incomplete one is resumed from
/// its checkpoint when it has one and its scene is the point's, otherwise removed (with
/// its checkpoint) and run afresh. `force` changes nothing else: complete points of the
/// same scene are still skipped and interrupted ones resumed. A resume refused by
/// `crate::driver::resume` (a damaged checkpoint) falls back to a fresh run. An output that
/// another process has open for writing (HDF5's file lock: a task still running) is an
/// input error, even with `force`: it is never removed under a running writer.
///
/// Then `dir/summary.csv` and `dir/summary.h5` are written (atomically), one row per
/// point: always without `task_index`; with it, only once every point of the sweep is
/// complete (so the last task of a job array writes it).
///
/// A point that fails does not stop the others; the summary is still written (the
/// point's status says what its file holds) and the call returns `RunError::Failed`
/// naming the failed points. On SIGINT/SIGTERM the running points checkpoint, no new
/// point starts, no summary is written, and the first `RunError::Interrupted` is
/// returned: running the same sweep again resumes them. With `max_hours`, each point
/// runs with the time left until the sweep's own deadline (`--max-hours` of a run,
/// counted from the sweep's start), no point starts after it, and the call returns
/// `RunError::SweepTimeLimit` (exit 3) if any point was stopped or never started.
pub fn run_sweep_with(
    file: &Path,
    dir: &Path,
    opts: &SweepOptions,
) -> Result<SweepReport, RunError> {
    let started = Instant::now();
    let SweepOptions {
        task_index,
        jobs,
        force,
        max_hours,
        progress,
    } = *opts;
    if jobs == 0 {
        return Err(InputError("--jobs: must be >= 1".into()).into());
    }
    let sweep = open(file)?;
    let n = sweep.len();
    if let Some(i) = task_index {
        if i >= n {
            return Err(InputError(format!(
                "{}: --task-index {i}: the sweep has {n} points (0 to {})",
                file.display(),
                n - 1
            ))
            .into());
        }
    }
    if dir.exists() && !dir.is_dir() {
        return Err(InputError(format!("{}: not a directory", dir.display())).into());
    }

    // Validate every point to run (all of them without a task index) before touching
    // anything; then take the directory (no other sweep may plan or run in it
    // meanwhile) and decide what to do with each point's output.
    let mine: Vec<usize> = match task_index {
        Some(i) => vec![i],
        None => (0..n).collect(),
    };
    for &i in &mine {
        let p = sweep.point(i)?;
        // Memory too, before anything is created: named by the sweep file and point.
        let sc = &p.scene.scene;
        let n = crate::spec::vertex_count(sc.mesh.p, sc.mesh.q) as usize;
        crate::spec::check_memory(file, sc, n)
            .map_err(|e| InputError(format!("{} (point {i}: {})", e.0, p.label(&sweep.keys))))?;
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| InputError(format!("{}: cannot create directory: {e}", dir.display())))?;
    let _lock = lock_dir(dir, task_index.is_none())?;
    check_summaries(file, dir, &super::summary::csv_header(&sweep.keys), force)?;
    let mut plans: Vec<(usize, Plan)> = Vec::with_capacity(mine.len());
    for &i in &mine {
        let p = sweep.point(i)?;
        let output = dir.join(&p.file_name);
        let label = p.label(&sweep.keys);
        plans.push((
            i,
            plan_point(file, &label, i, &output, &p.scene.scene, force)?,
        ));
    }

    let mut actions: Vec<Action> = vec![Action::NotMine; n];
    let mut queue: Vec<(usize, Plan)> = Vec::with_capacity(plans.len());
    for &(i, plan) in &plans {
        if plan == Plan::Skip {
            // What a kill after its finish left: its checkpoint and lock file (best
            // effort: a point another task holds is left to it).
            let p = sweep.point(i)?;
            let _ = crate::driver::tidy_complete(&dir.join(&p.file_name), false);
            actions[i] = Action::Skipped;
        } else {
            queue.push((i, plan));
        }
    }
    let reporter = SweepProgress::new(progress, queue.len());
    let resumes = queue.iter().filter(|q| q.1 == Plan::Resume).count();
    reporter.line(&format!(
        "{}: {} of {n} points to run ({resumes} to resume), {} complete already, {} at a time",
        file.display(),
        queue.len(),
        plans.len() - queue.len(),
        jobs.min(queue.len()).max(1)
    ));
    let limit = max_hours.map(|hours| SweepLimit { hours, started });
    let results = run_queue(&sweep, dir, &queue, jobs, limit, &reporter);
    reporter.finish();

    let results_len = results.len();
    let mut errors: Vec<(usize, RunError)> = Vec::new();
    for (i, r) in results {
        match r {
            Ok(a) => actions[i] = a,
            Err(e) => {
                actions[i] = Action::Failed;
                errors.push((i, e));
            }
        }
    }
    if let Some(pos) = errors
        .iter()
        .position(|(_, e)| matches!(e, RunError::Interrupted { .. }))
    {
        return Err(errors.swap_remove(pos).1);
    }
    let stopped = errors
        .iter()
        .filter(|(_, e)| matches!(e, RunError::TimeLimit { .. }))
        .count();
    let waiting = queue.len() - results_len;
    if let Some(hours) = max_hours.filter(|_| stopped + waiting > 0) {
        return Err(RunError::SweepTimeLimit {
            dir: dir.to_path_buf(),
            hours,
            points: plans.len(),
            // Skipped, plus started and not failed or stopped.
            complete: plans.len() - waiting - errors.len(),
            stopped,
            waiting,
            failed: errors.len() - stopped,
        });
    }

    let mut rows: Vec<PointReport> = (0..n)
        .map(|i| read_row(&sweep, i, dir, actions[i]))
        .collect();
    for (i, e) in &errors {
        rows[*i].error = Some(e.to_string().replace('\n', " "));
    }
    let all_complete = rows.iter().all(|r| r.complete());
    let summary = if task_index.is_none() || all_complete {
        Some(write_summary(&sweep, dir, &rows)?)
    } else {
        None
    };
    let report = SweepReport {
        file: file.to_path_buf(),
        dir: dir.to_path_buf(),
        keys: sweep.keys.clone(),
        points: rows,
        summary,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    if !errors.is_empty() {
        let list = errors
            .iter()
            .map(|(i, e)| format!("point {i}: {}", e.to_string().replace('\n', " ")))
            .collect::<Vec<_>>()
            .join("; ");
        let msg = format!(
            "{}: {} of {} points failed ({list}){}",
            file.display(),
            errors.len(),
            plans.len(),
            if report.summary.is_some() {
                "; the summary lists every point's status"
            } else {
                ""
            }
        );
        // An input error found only while running (rare: validation is up front) keeps
        // its exit code.
        return Err(
            if errors.iter().all(|(_, e)| matches!(e, RunError::Input(_))) {
                InputError(msg).into()
            } else {
                RunError::Failed(msg)
            },
        );
    }
    Ok(report)
}

/// `sweep --max-hours`: one deadline for the whole sweep.
#[derive(Debug, Clone, Copy)]
struct SweepLimit {
    hours: f64,
    started: Instant,
}

impl SweepLimit {
    /// The `--max-hours` of a point starting now, so that its own deadline (the
    /// LIMIT_FRACTION of its hours after its start) is the sweep's; None once the
    /// sweep's deadline has passed.
    fn point_hours(&self) -> Option<f64> {
        let elapsed = self.started.elapsed().as_secs_f64() / 3600.0;
        let left = self.hours - elapsed / LIMIT_FRACTION;
        (left > 0.0).then_some(left)
    }
}

/// Runs the queue `jobs` points at a time; the results in index order, for the points
/// that started. After an interrupt, a point stopped by the time limit or the sweep's
/// deadline, no new point starts.
fn run_queue(
    sweep: &Sweep,
    dir: &Path,
    queue: &[(usize, Plan)],
    jobs: usize,
    limit: Option<SweepLimit>,
    reporter: &SweepProgress,
) -> Vec<(usize, Result<Action, RunError>)> {
    let next = AtomicUsize::new(0);
    let interrupted = AtomicBool::new(false);
    let launched = AtomicBool::new(false);
    let results: Mutex<Vec<(usize, Result<Action, RunError>)>> = Mutex::new(Vec::new());
    let running = Running::new(jobs.min(queue.len()));
    let job = || loop {
        if interrupted.load(Ordering::SeqCst) {
            break;
        }
        let first = !launched.swap(true, Ordering::SeqCst);
        let hours = match limit.map(|l| l.point_hours()) {
            None => None,
            Some(Some(h)) => Some(h),
            // Past the deadline the process's first point still runs (its first
            // block, as a run's would), so a chain of jobs always progresses.
            Some(None) if first => Some(f64::MIN_POSITIVE),
            Some(None) => {
                interrupted.store(true, Ordering::SeqCst);
                break;
            }
        };
        let k = next.fetch_add(1, Ordering::SeqCst);
        let Some(&(i, plan)) = queue.get(k) else {
            break;
        };
        let t0 = Instant::now();
        let label = || {
            sweep
                .keys
                .iter()
                .zip(sweep.values(i))
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        // Validated before: only a file changed since (an `[initial]`) fails here.
        let r = sweep.point(i).map_err(RunError::from).and_then(|p| {
            let output = dir.join(&p.file_name);
            let sc = &p.scene.scene;
            let cp = crate::format::checkpoint::path_for(&output, sc.output.checkpoint.as_deref());
            let _running = running.enter(i, label(), cp, sc.sampler.sweeps);
            run_point(&p, &output, plan, hours).map(|a| (p, a))
        });
        let r = match r {
            Ok((_, a)) => {
                let what = if a == Action::Resumed {
                    "resumed and complete"
                } else {
                    "complete"
                };
                let took = duration_text(t0.elapsed().as_secs_f64());
                reporter.point_done(i, &label(), &format!("{what} in {took}"));
                Ok(a)
            }
            Err(e @ RunError::Interrupted { .. }) => {
                interrupted.store(true, Ordering::SeqCst);
                Err(e)
            }
            Err(e @ RunError::TimeLimit { .. }) => {
                interrupted.store(true, Ordering::SeqCst);
                reporter.point_done(i, &label(), "stopped by --max-hours, checkpointed");
                Err(e)
            }
            Err(e) => {
                let msg = e.to_string().replace('\n', " ");
                reporter.point_done(i, &label(), &format!("FAILED: {msg}"));
                Err(e)
            }
        };
        results
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((i, r));
    };
    // The cores shared between the points that run at once: each job runs its points on
    // a pool of its own with threads / jobs threads (at least one), so a 2-point sweep
    // on 16 threads gives each point 8 (results do not depend on it).
    let jobs = jobs.min(queue.len());
    let per_job = (rayon::current_num_threads() / jobs.max(1)).max(1);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                match rayon::ThreadPoolBuilder::new().num_threads(per_job).build() {
                    Ok(pool) => pool.install(job),
                    // No pool (out of threads): the points share the global one.
                    Err(_) => job(),
                }
                running.job_done();
            });
        }
        // SIGUSR1: every running point checkpoints, and a line says where each is.
        s.spawn(|| running.watch(reporter));
    });
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|r| r.0);
    results
}

fn run_point(
    p: &Point,
    output: &Path,
    plan: Plan,
    max_hours: Option<f64>,
) -> Result<Action, RunError> {
    if plan == Plan::Resume {
        let opts = ResumeOptions {
            progress: Progress::Quiet,
            max_hours,
            extend: None,
            keep_final_checkpoint: false,
        };
        match crate::driver::resume_with(output, &opts) {
            Ok(_) => return Ok(Action::Resumed),
            // A checkpoint that cannot be continued: start the point again.
            Err(RunError::Input(_)) => {}
            Err(e) => return Err(e),
        }
    }
    remove_stale(output)?;
    let mut opts = RunOptions::new(output.to_path_buf(), false, Progress::Quiet);
    opts.max_hours = max_hours;
    crate::driver::run(&p.scene, &opts).map(|_| Action::Ran)
}
