//! Parameter sweeps: one base scene run over a grid of scene keys (e.g. the paper's
//! Fig. 6, FvK number x critical angle), one output file per point, and a summary
//! table (`summary.csv`, `summary.h5`) of the final energies and shape analyses.
//!
//! The sweep file (TOML, unknown keys are errors):
//!
//! ```toml
//! base = "critical_angle.toml"           # the base scene, relative to the sweep file
//! [grid]                                  # cartesian product, keys in the order written:
//! "material.fvk" = [50.0, 200.0, 1000.0]  #   the first key varies slowest,
//! "energy.theta_c_deg" = [2.0, 5.0, 14.0] #   the last one fastest
//! # ... or instead of [grid], an explicit list of points (every point gives the same keys):
//! # [[points]]
//! # "material.fvk" = 50.0
//! # "energy.theta_c_deg" = 2.0
//! [set]                                   # optional: fixed overrides for every point
//! "sampler.sweeps" = 20000
//! ```
//!
//! A key is any scene key path, as for `vesica run --set` (`material.types.1.fraction`);
//! a quoted dotted key, a bare dotted key and a sub-table (`[grid.material] fvk = [...]`)
//! mean the same. A table value in `[set]` or a point is merged key by key.
//!
//! Point `i` (row-major over the grid) runs the base scene with the overrides `[set]`,
//! then its grid values, then `seed = S + i` where S is the seed of the base scene after
//! `[set]`, unless the grid or the points give `seed` themselves. Its output is
//! `DIR/point_<i>.h5`, `i` zero-padded to at least three digits. A sweep has at most
//! [`MAX_POINTS`] points; the grid is never expanded: its size is the product of the
//! axis lengths and point `i`'s values are computed from `i`.
//!
//! Key order is the file's order: toml's `preserve_order` feature makes `toml::Table`
//! keep the document order. `tests/io/sweep/` pins this. One consequence of TOML itself:
//! bare dotted keys sharing a first segment belong to one table, so `material.fvk`,
//! `energy.x`, `material.eps` order as material.fvk, material.eps, energy.x; quoted keys
//! (`"material.fvk"`) always keep their place.
//!
//! Rooms: `file` reads the sweep file, `plan` sizes the sweep and makes point `i` (its
//! values, seed and validated scene), `disk` decides what to do with what is on disk
//! (skip, resume, run afresh, refuse), `runner` runs the points, `progress` reports
//! them, `summary` writes the table.
//!
//! While it runs, `run_sweep` prints a timestamped line per finished point to stderr
//! with the overall progress (points done / total, elapsed, ETA), above a progress bar
//! on a terminal; the points themselves run quiet (`SweepOptions::progress` = `Quiet`:
//! nothing at all).
//!
//! Existing outputs (see [`run_sweep_with`]): a complete point made by the same scene is
//! skipped; a complete point made by another scene is an input error (the sweep file
//! changed: use `--force` to re-run such points, or another directory); an incomplete
//! point whose checkpoint is there and whose stored scene is the point's is resumed
//! (`crate::driver::resume`: the result is bitwise that of an uninterrupted run); any other
//! incomplete or unreadable output is removed with its checkpoint and run afresh.

mod disk;
mod file;
mod plan;
mod progress;
mod runner;
mod summary;
mod usr1;

use std::fmt;
use std::path::PathBuf;

use crate::scene::LoadedScene;

pub use plan::{load, open, point_count, point_file_name, Sweep, MAX_POINTS};
pub use progress::{eta_seconds, progress_text, utc_timestamp};
pub use runner::{run_sweep, run_sweep_with, SweepOptions};
pub use summary::{summary_columns, SUMMARY_COLUMNS, SUMMARY_FORMAT};
pub use usr1::catch_usr1;

/// One point of a sweep.
#[derive(Debug, Clone)]
pub struct Point {
    pub index: usize,
    /// The point's value of each of `Sweep::keys`.
    pub values: Vec<toml::Value>,
    /// What is passed to `crate::scene::parse` for the base scene: `[set]`, the point's
    /// values, then `seed=...` (unless a key of the grid is `seed`).
    pub overrides: Vec<String>,
    pub seed: u64,
    /// The point's fully resolved, validated scene.
    pub scene: LoadedScene,
    /// The output file's name inside the sweep directory (`point_007.h5`).
    pub file_name: String,
}

impl Point {
    /// `material.fvk=50.0, energy.theta_c_deg=2.0`: the point's own values.
    pub fn label(&self, keys: &[String]) -> String {
        keys.iter()
            .zip(&self.values)
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What `run_sweep` did with a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Run from the start (no output, a stale incomplete one removed, or, with --force,
    /// a complete one of another scene replaced).
    Ran,
    /// Continued from its checkpoint.
    Resumed,
    /// Already complete, made by the same scene: left alone.
    Skipped,
    /// Not this invocation's point (`task_index` names another).
    NotMine,
    /// Its run failed (the error is in `PointReport::error`).
    Failed,
}

/// One row of the summary: what the point's output file says.
#[derive(Debug, Clone)]
pub struct PointReport {
    pub index: usize,
    /// The grid values, as in `Point::values`.
    pub values: Vec<toml::Value>,
    pub seed: u64,
    pub output: PathBuf,
    pub action: Action,
    /// The file's `status` attribute (`complete`, `running`, `interrupted`), or
    /// `missing`, `unreadable`, `busy` (being written by another process), `other-scene`
    /// (complete, but made by another scene), `invalid` (the point's scene no longer
    /// validates: a point of another task).
    pub status: String,
    /// Final total energy per vertex of slot 0 (NaN unless complete).
    pub energy_per_vertex: f64,
    /// Final energy of each term per vertex, slot 0, in `crate::model::TERM_NAMES`
    /// order (0 for a term the scene leaves out; NaN unless complete).
    pub terms_per_vertex: [f64; 4],
    /// The run's `wall_seconds` attribute (NaN unless complete).
    pub wall_seconds: f64,
    /// From the shape analysis of slot 0 (`crate::analysis`, stored in the point's
    /// `/analysis/slot0`): asphericity, reduced volume, facet counts (NaN / None
    /// unless complete and analysed).
    pub asphericity: f64,
    pub reduced_volume: f64,
    pub facet_count: Option<u64>,
    pub large_facet_count: Option<u64>,
    /// The shape class (empty unless complete and analysed).
    pub shape_class: String,
    /// Why the point's run failed, if it did.
    pub error: Option<String>,
}

impl PointReport {
    pub fn complete(&self) -> bool {
        self.status == "complete"
    }
}

/// What `run_sweep` reports.
#[derive(Debug, Clone)]
pub struct SweepReport {
    pub file: PathBuf,
    pub dir: PathBuf,
    pub keys: Vec<String>,
    /// Every point of the sweep, in index order (also those of other tasks).
    pub points: Vec<PointReport>,
    /// `DIR/summary.csv` and `DIR/summary.h5`, if written by this call.
    pub summary: Option<(PathBuf, PathBuf)>,
    /// Wall-clock seconds of this call.
    pub wall_seconds: f64,
}

impl SweepReport {
    pub fn count(&self, a: Action) -> usize {
        self.points.iter().filter(|p| p.action == a).count()
    }
}

impl fmt::Display for SweepReport {
    /// One line per point run or resumed by this call, then a totals line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for p in &self.points {
            if matches!(p.action, Action::Ran | Action::Resumed | Action::Failed) {
                let label = self
                    .keys
                    .iter()
                    .zip(&p.values)
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                match &p.error {
                    Some(e) => writeln!(f, "  point {} ({label}): FAILED: {e}", p.index)?,
                    None => writeln!(
                        f,
                        "  point {} ({label}): {}{}, E/N = {:.8}{}, {:.1} s",
                        p.index,
                        p.status,
                        if p.action == Action::Resumed {
                            " (resumed)"
                        } else {
                            ""
                        },
                        p.energy_per_vertex,
                        if p.shape_class.is_empty() {
                            String::new()
                        } else {
                            format!(", {} (asphericity {:.2e})", p.shape_class, p.asphericity)
                        },
                        p.wall_seconds
                    )?,
                }
            }
        }
        let complete = self.points.iter().filter(|p| p.complete()).count();
        write!(
            f,
            "{}: {} points: {} run, {} resumed, {} skipped, {} failed; {complete} complete; {:.1} s",
            self.file.display(),
            self.points.len(),
            self.count(Action::Ran),
            self.count(Action::Resumed),
            self.count(Action::Skipped),
            self.count(Action::Failed),
            self.wall_seconds
        )?;
        match &self.summary {
            Some((csv, h5)) => write!(f, "\nsummary: {} and {}", csv.display(), h5.display()),
            None => write!(
                f,
                "\nno summary yet: {} of {} points complete",
                complete,
                self.points.len()
            ),
        }
    }
}
