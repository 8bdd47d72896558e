//! The two kinds of failure every layer can report, kept here so that no layer depends
//! on the scene or the driver just to name an error.

use std::fmt;
use std::path::{Path, PathBuf};

/// A user's mistake: printed as one line, exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

impl InputError {
    pub fn at(file: &Path, key: &str, msg: impl std::fmt::Display) -> InputError {
        InputError(format!("{}: `{}`: {}", file.display(), key, msg))
    }
}

/// Why a command did not finish: bad input (exit 2), a failure while running (exit 1),
/// an interrupt that left a checkpoint (exit 130), or the wall-time limit of
/// `--max-hours`, which left one too (exit [`EXIT_TIME_LIMIT`]).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("{0}")]
    Failed(String),
    #[error("interrupted after {done} sweeps; checkpoint {checkpoint:?}; continue with `vesica resume {output:?}`")]
    Interrupted {
        output: PathBuf,
        checkpoint: PathBuf,
        done: u64,
    },
    #[error("time limit of --max-hours {} reached after {done} sweeps; checkpoint {checkpoint:?}; continue with `vesica resume {output:?}`", Num(*.hours))]
    TimeLimit {
        output: PathBuf,
        checkpoint: PathBuf,
        done: u64,
        hours: f64,
    },
    /// `vesica sweep --max-hours`: the running points checkpointed, no new one started
    /// (exit [`EXIT_TIME_LIMIT`]); the same command continues the sweep.
    #[error("{}: stopped by --max-hours {}: {complete} of {points} points complete, {stopped} stopped with a checkpoint, {waiting} not started, {failed} failed; run the same `vesica sweep` again to continue", .dir.display(), Num(*.hours))]
    SweepTimeLimit {
        dir: PathBuf,
        hours: f64,
        points: usize,
        complete: usize,
        stopped: usize,
        waiting: usize,
        failed: usize,
    },
}

/// The exit code of a run stopped by `--max-hours` (checkpointed: `vesica resume` goes on).
pub const EXIT_TIME_LIMIT: u8 = 3;

/// A float as a message prints it: as written for ordinary magnitudes, in exponent form
/// otherwise (`1e300`, not 301 digits; `1e-300`, not 300 zeros).
#[derive(Clone, Copy, Debug)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        if !v.is_finite() || a == 0.0 || (1e-4..1e15).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}
