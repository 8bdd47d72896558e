//! What can stop or steer a run from outside its scene: SIGINT/SIGTERM (checkpoint and
//! stop, exit 130), SIGUSR1 (checkpoint now and go on) and the wall-time limit of
//! `--max-hours` (checkpoint and stop, exit 3). The signal handlers only set flags; the
//! driver reads them at each block boundary and during the quench.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set by the signal handler (SIGINT, SIGTERM): the run checkpoints at its next stop
/// and ends with `RunError::Interrupted`.
static STOP: AtomicBool = AtomicBool::new(false);

/// Set by SIGUSR1: write a checkpoint at the next block boundary and go on.
static CHECKPOINT_NOW: AtomicBool = AtomicBool::new(false);

/// Set while a run writes its final records (the finish stage): a first interrupt then
/// lets the finish complete (a few seconds, and the run is whole) instead of stopping.
static FINISHING: AtomicBool = AtomicBool::new(false);

/// Marks the start of the finish stage (see [`finishing`]).
pub fn set_finishing(on: bool) {
    FINISHING.store(on, Ordering::SeqCst);
}

/// Whether the run is in its finish stage: what an interrupt's message says.
pub fn finishing() -> bool {
    FINISHING.load(Ordering::SeqCst)
}

/// Asks every run in the process to stop at its next block; true if it was asked before.
pub fn request_stop() -> bool {
    STOP.swap(true, Ordering::SeqCst)
}

pub(crate) fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Asks every run in the process for a checkpoint at its next block boundary. Only an
/// atomic store: safe to call from a signal handler.
pub fn request_checkpoint() {
    CHECKPOINT_NOW.store(true, Ordering::SeqCst);
}

/// True once per request of [`request_checkpoint`].
pub(crate) fn take_checkpoint_request() -> bool {
    CHECKPOINT_NOW.swap(false, Ordering::SeqCst)
}

/// GROMACS's `-maxh` convention: stop before 99% of the limit has passed, leaving the
/// rest for the checkpoint and the job script.
pub const LIMIT_FRACTION: f64 = 0.99;

/// Why a run stops before its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halt {
    /// SIGINT or SIGTERM.
    Interrupt,
    /// `--max-hours`.
    TimeLimit,
}

/// The wall-time limit of one process (`--max-hours H`), counted from its start.
#[derive(Debug, Clone, Copy)]
pub struct TimeLimit {
    pub hours: f64,
    /// LIMIT_FRACTION of H after the start; None if that is beyond any clock.
    deadline: Option<Instant>,
}

impl TimeLimit {
    /// `hours` must be finite and > 0 (checked by the command line).
    pub fn new(hours: f64, started: Instant) -> TimeLimit {
        let deadline = Duration::try_from_secs_f64(hours * 3600.0 * LIMIT_FRACTION)
            .ok()
            .and_then(|d| started.checked_add(d));
        TimeLimit { hours, deadline }
    }

    /// True if a stretch of work as long as `next` would end past the deadline.
    pub fn would_pass(&self, next: Duration) -> bool {
        self.deadline
            .is_some_and(|d| Instant::now().checked_add(next).is_none_or(|t| t >= d))
    }
}

/// A run's stop conditions, read at each block boundary and during the quench.
#[derive(Debug, Clone, Copy)]
pub struct Control {
    pub limit: Option<TimeLimit>,
}

impl Control {
    /// Whether to stop now, before work expected to take `next` (the longest block so
    /// far; zero in the quench).
    pub fn halt(&self, next: Duration) -> Option<Halt> {
        if stop_requested() {
            return Some(Halt::Interrupt);
        }
        self.limit
            .filter(|l| l.would_pass(next))
            .map(|_| Halt::TimeLimit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_limit_passes_at_its_fraction_and_never_overflows() {
        let now = Instant::now();
        let l = TimeLimit::new(1.0, now);
        assert!(!l.would_pass(Duration::from_secs(3000)));
        assert!(l.would_pass(Duration::from_secs(3600)));
        // 99% of an hour is 3564 s.
        assert!(l.would_pass(Duration::from_secs(3565)));
        let huge = TimeLimit::new(1e300, now);
        assert!(huge.deadline.is_none() && !huge.would_pass(Duration::from_secs(1 << 40)));
        let tiny = TimeLimit::new(1e-12, now);
        std::thread::sleep(Duration::from_millis(1));
        assert!(tiny.would_pass(Duration::ZERO));
    }
}
