//! What a run shows while it runs: an indicatif bar on a terminal, a log line every ~5%
//! otherwise, or nothing.

use std::io::IsTerminal;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::io::writer::Sample;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    Auto,
    Quiet,
}

pub struct Reporter {
    bar: Option<ProgressBar>,
    log: bool,
    every: u64,
    next_log: u64,
    sweeps: u64,
}

impl Reporter {
    pub fn new(mode: Progress, sweeps: u64) -> Reporter {
        let every = (sweeps / 20).max(1);
        let quiet = Reporter {
            bar: None,
            log: false,
            every: u64::MAX,
            next_log: 0,
            sweeps,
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
            Reporter {
                bar: Some(bar),
                every,
                ..quiet
            }
        } else {
            Reporter {
                log: true,
                every,
                next_log: every,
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
            let eta = el / done as f64 * (self.sweeps - done) as f64;
            eprintln!(
                "sweep {done}/{}  {msg}  elapsed {el:.1}s  ETA {eta:.1}s",
                self.sweeps
            );
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
