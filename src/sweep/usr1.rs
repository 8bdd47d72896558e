//! SIGUSR1 in a sweep: every running point writes a checkpoint and goes on, and one
//! line says where each of them is.
//!
//! The driver takes a checkpoint request once (one flag for the whole process, taken at
//! the first block boundary of whichever run reaches one first), so with several points
//! running at once a single request would checkpoint only one of them. The sweep
//! therefore installs its own handler (which also makes the driver's request) and a
//! watcher that, after a signal, asks again until every point that was running has
//! written a checkpoint since (or finished), then prints one line: each point's sweep,
//! read back from its checkpoint. A point may checkpoint twice for one signal; a
//! checkpoint changes nothing in a run's output.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, SystemTime};

use super::progress::SweepProgress;

/// Set by the sweep's SIGUSR1 handler, taken by the watcher.
static SIGNALLED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_usr1(_: libc::c_int) {
    // Only atomic stores: async-signal-safe.
    SIGNALLED.store(true, Ordering::SeqCst);
    crate::driver::request_checkpoint();
}

/// Replaces the run's SIGUSR1 handler (`commands::catch_signals`) by the sweep's.
pub fn catch_usr1() {
    // SAFETY: a zeroed sigaction with a handler that only stores to atomics; SA_RESTART
    // so that no system call of a point (HDF5's writes) fails with EINTR.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_usr1 as extern "C" fn(libc::c_int) as libc::sighandler_t;
        sa.sa_flags = libc::SA_RESTART;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGUSR1, &sa, std::ptr::null_mut());
    }
}

/// A point being run: what the line says of it.
struct Entry {
    index: usize,
    label: String,
    checkpoint: PathBuf,
    sweeps: u64,
}

/// The points running now, and how many jobs are still at work.
pub(super) struct Running {
    points: Mutex<Vec<Entry>>,
    jobs: AtomicUsize,
}

/// Removes its point from [`Running`] when the point's run returns.
pub(super) struct Guard<'a> {
    running: &'a Running,
    index: usize,
}

impl Drop for Guard<'_> {
    fn drop(&mut self) {
        let mut p = self
            .running
            .points
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        p.retain(|e| e.index != self.index);
    }
}

fn modified(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

impl Running {
    pub fn new(jobs: usize) -> Running {
        Running {
            points: Mutex::new(Vec::new()),
            jobs: AtomicUsize::new(jobs),
        }
    }

    /// Point `index` starts: `checkpoint` is where it writes its checkpoint.
    pub fn enter(
        &self,
        index: usize,
        label: String,
        checkpoint: PathBuf,
        sweeps: u64,
    ) -> Guard<'_> {
        let mut p = self.points.lock().unwrap_or_else(|e| e.into_inner());
        p.push(Entry {
            index,
            label,
            checkpoint,
            sweeps,
        });
        Guard {
            running: self,
            index,
        }
    }

    /// A job has no more points to run.
    pub fn job_done(&self) {
        self.jobs.fetch_sub(1, Ordering::SeqCst);
    }

    fn snapshot(&self) -> Vec<(usize, String, PathBuf, u64, Option<SystemTime>)> {
        let p = self.points.lock().unwrap_or_else(|e| e.into_inner());
        p.iter()
            .map(|e| {
                (
                    e.index,
                    e.label.clone(),
                    e.checkpoint.clone(),
                    e.sweeps,
                    modified(&e.checkpoint),
                )
            })
            .collect()
    }

    fn is_running(&self, index: usize) -> bool {
        let p = self.points.lock().unwrap_or_else(|e| e.into_inner());
        p.iter().any(|e| e.index == index)
    }

    /// The watcher: runs until every job is done; after each SIGUSR1, asks the driver
    /// again for checkpoints until each point that was running has written one since
    /// (or has finished), then writes the line.
    pub fn watch(&self, reporter: &SweepProgress) {
        while self.jobs.load(Ordering::SeqCst) > 0 {
            if !SIGNALLED.swap(false, Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
            let mut pending = self.snapshot();
            let mut told: Vec<(usize, String)> = Vec::new();
            while !pending.is_empty() {
                pending.retain(|(index, label, cp, sweeps, before)| {
                    let now = modified(cp);
                    if now.is_some() && now != *before {
                        let at = crate::format::checkpoint::read(cp)
                            .map(|c| format!("at sweep {} of {sweeps}", c.done))
                            .unwrap_or_else(|_| "checkpointed".into());
                        told.push((*index, format!("point {index} ({label}) {at}")));
                        false
                    } else if !self.is_running(*index) {
                        told.push((*index, format!("point {index} ({label}) finished")));
                        false
                    } else {
                        true
                    }
                });
                if pending.is_empty() || self.jobs.load(Ordering::SeqCst) == 0 {
                    break;
                }
                // Taken by another point's run: ask again.
                crate::driver::request_checkpoint();
                std::thread::sleep(Duration::from_millis(20));
            }
            told.sort();
            let what: Vec<String> = told.into_iter().map(|t| t.1).collect();
            reporter.line(&if what.is_empty() {
                "SIGUSR1: no point is running".to_string()
            } else {
                format!("SIGUSR1: checkpoint written, going on: {}", what.join("; "))
            });
        }
    }
}
