//! What a run shows while it runs: an indicatif bar on a terminal, a log line every ~5%
//! otherwise (each starting with a UTC timestamp), or nothing.

use std::io::IsTerminal;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use indicatif::{ProgressBar, ProgressStyle};

use crate::format::writer::Sample;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    Auto,
    Quiet,
}

/// `2026-12-15T03:10:07Z` (UTC, ISO 8601, to the second).
pub fn timestamp() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    crate::os::lock::utc_string(secs as i64)
}

/// One line on stderr, after a UTC timestamp: every log line of a run.
pub fn log_line(text: &str) {
    eprintln!("{} {text}", timestamp());
}

pub struct Reporter {
    bar: Option<ProgressBar>,
    log: bool,
    every: u64,
    next_log: u64,
    sweeps: u64,
    /// Sweeps done when this process took over (the rate and ETA count from here).
    first: u64,
}

impl Reporter {
    /// Progress of sweeps `first..sweeps`.
    pub fn new(mode: Progress, first: u64, sweeps: u64) -> Reporter {
        let every = (sweeps / 20).max(1);
        let quiet = Reporter {
            bar: None,
            log: false,
            every: u64::MAX,
            next_log: 0,
            sweeps,
            first,
        };
        if mode == Progress::Quiet {
            return quiet;
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(sweeps);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} sweeps  {msg}  ETA {eta}")
                    .expect("template"),
            );
            bar.set_position(first);
            Reporter {
                bar: Some(bar),
                every,
                ..quiet
            }
        } else {
            Reporter {
                log: true,
                every,
                next_log: (first / every + 1) * every,
                ..quiet
            }
        }
    }

    pub fn update(&mut self, done: u64, s: &Sample, n_vertices: usize, started: Instant) {
        let msg = format!(
            "T {:.3e}  E/N {:.6}  acc {:.3}",
            s.temperature[0],
            s.energies[0].total() / n_vertices as f64,
            s.acceptance_displacement[0]
        );
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(msg);
        } else if self.log && (done >= self.next_log || done == self.sweeps) {
            self.next_log = (done / self.every + 1) * self.every;
            let el = started.elapsed().as_secs_f64();
            let here = done.saturating_sub(self.first).max(1);
            let eta = el / here as f64 * (self.sweeps - done) as f64;
            log_line(&format!(
                "sweep {done}/{}  {msg}  elapsed {el:.1}s  ETA {eta:.1}s",
                self.sweeps
            ));
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
