//! What can stop or steer a run from outside its scene: SIGINT/SIGTERM (checkpoint and
//! stop, exit 130), SIGUSR1 (checkpoint now and go on) and the wall-time limit of
//! `--max-hours` (checkpoint and stop, exit 3). The signal handlers only set flags; the
//! driver reads them at each block boundary and during the quench, and an interrupt
//! also between the [`Chunks`] of a block (whole sweeps, about a quarter of a second
//! each), so that it is honoured within about one sweep of every replica whatever the
//! block's length.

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

/// The wall time a chunk of a block aims at: an interrupt waits for the chunk under way.
pub const CHUNK_SECONDS: f64 = 0.25;

/// How a block of sweeps is cut into chunks: the first of a process is one sweep, each
/// later one as many sweeps as the last chunk's pace fits in [`CHUNK_SECONDS`] (at
/// least one). Every replica's sweeps depend only on its own state and the sweep's
/// index, so how a block is cut changes nothing in the result.
#[derive(Debug, Clone, Copy, Default)]
pub struct Chunks {
    /// Seconds per sweep of the last chunk (None before the first).
    pace: Option<f64>,
}

impl Chunks {
    /// The sweeps of the next chunk, `left` being what remains of the block (>= 1).
    pub fn next(&self, left: u64) -> u64 {
        let want = match self.pace {
            None => 1,
            Some(p) if p > 0.0 => (CHUNK_SECONDS / p).floor().clamp(1.0, u64::MAX as f64) as u64,
            Some(_) => u64::MAX,
        };
        want.clamp(1, left.max(1))
    }

    /// A chunk of `sweeps` sweeps took `took`.
    pub fn record(&mut self, sweeps: u64, took: Duration) {
        if sweeps > 0 {
            self.pace = Some(took.as_secs_f64() / sweeps as f64);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_start_at_one_sweep_and_follow_the_pace() {
        let mut c = Chunks::default();
        assert_eq!(c.next(1000), 1);
        c.record(1, Duration::from_millis(1));
        assert_eq!(c.next(1000), 250);
        assert_eq!(c.next(40), 40, "never past the block");
        c.record(250, Duration::from_secs(5));
        assert_eq!(c.next(1000), 12);
        c.record(12, Duration::from_secs(30));
        assert_eq!(c.next(1000), 1, "at least one sweep");
        c.record(1, Duration::ZERO);
        assert_eq!(c.next(77), 77);
    }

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
