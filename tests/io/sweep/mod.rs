//! Parameter sweeps (`vesica::sweep`): a tiny 2 x 2 grid on a (2,1) shell run through
//! `run_sweep` in a temporary directory: outputs, seeds, the summary, skipping complete
//! points, SLURM-style task indices, input errors before anything is created, a changed
//! sweep, and incomplete points (resumed from a checkpoint, or re-run). Here: the base
//! scene and grid, and reading what a sweep wrote.

use std::path::{Path, PathBuf};

use vesica::error::RunError;
use vesica::os::h5::read_attr_str;
use vesica::sweep;

mod across_processes;
mod refusals;
mod runs;

/// The base of the sweeps here: a small critical-angle anneal with checkpoints.
fn base() -> crate::common::Scene {
    crate::common::Scene::new()
        .seed(3)
        .mesh(2, 1)
        .material(2.0, 100.0)
        .set("energy.bend", "critical")
        .set("energy.theta_c_deg", 10.0)
        .sweeps(5000)
        .sample_every(20)
        .frame_every(50)
        .checkpoint_every(50)
}

/// Keys deliberately not in alphabetical order: the file's order must be kept.
const GRID: &str = r#"
# a 2 x 2 grid
base = "base.toml"
[grid]
"material.fvk" = [50.0, 800.0]
"energy.theta_c_deg" = [3.0, 20.0]
[set]
"sampler.sweeps" = 100
"#;

/// The test that spawns a `vesica run` child takes this exclusively: a child inherits
/// the test process's open HDF5 files, with their locks, for as long as it lives, which
/// would make a concurrent test's output "busy".
static CHILD: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    CHILD.read().unwrap_or_else(|e| e.into_inner())
}

fn setup(sweep_text: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    base().write(dir.path(), "base.toml");
    let file = dir.path().join("sweep.toml");
    std::fs::write(&file, sweep_text).unwrap();
    let out = dir.path().join("out");
    (dir, file, out)
}

fn attr_f64(p: &Path, name: &str) -> f64 {
    hdf5::File::open(p)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar()
        .unwrap()
}

fn stored_scene(p: &Path) -> toml::Table {
    toml::from_str(&read_attr_str(&hdf5::File::open(p).unwrap(), "scene").unwrap()).unwrap()
}

fn csv_rows(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn input_error(r: Result<sweep::SweepReport, RunError>) -> String {
    match r {
        Err(RunError::Input(e)) => e.to_string(),
        Err(e) => panic!("expected an input error, got {e}"),
        Ok(_) => panic!("expected an input error, the sweep ran"),
    }
}
