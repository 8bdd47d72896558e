//! The ground-state samplers end to end, through the binary: population annealing,
//! anneal restarts (`replicas = R`), parameter (Hamiltonian) ladders over line tension and
//! theta_c, and HMC. Each resumes bit for bit after SIGKILL and SIGINT, gives the same
//! datasets on 1 and 2 threads, and writes `/best` and `/population` that agree with a
//! recomputation from the stored configurations. Here: the scenes and how they are run.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::common::*;

mod determinism;
mod parameter_ladders;
mod recompute;
mod records;
mod step_adapt;

/// One test at a time: children inherit the HDF5 files (and their locks) other tests
/// have open in this process.
static SERIAL: Serial = Serial::new();

const TWO_TYPES: &str = r#"
[mesh]
p = 3
q = 2
[material]
line_tension = 0.004
[[material.types]]
name = "hard"
eps = 2.0
kappa = 0.3
fraction = 0.8
[[material.types]]
name = "soft"
eps = 1.0
kappa = 0.01
fraction = 0.2
"#;

const ONE_TYPE_CRITICAL: &str = r#"
[mesh]
p = 3
q = 2
[material]
eps = 2.0
fvk = 800.0
[energy]
bend = "critical"
theta_c_deg = 8.0
"#;

const OUTPUT: &str = r#"
[output]
sample_every = 50
frame_every = 50
checkpoint_every = 100
"#;

/// Population annealing: 6 replicas, 100 temperature steps, resampling often, quench.
fn population_scene() -> String {
    format!(
        r#"seed = 3
{TWO_TYPES}
[sampler]
kind = "population"
sweeps = 2000
replicas = 6
quench = true
[sampler.schedule]
kind = "linear"
t_start = 2e-3
t_end = 0.0
[sampler.population]
ess_fraction = 0.7
every = 20
{OUTPUT}"#
    )
}

/// Three independent anneals, quenched.
fn anneal_scene(replicas: usize) -> String {
    format!(
        r#"seed = 9
{TWO_TYPES}
[sampler]
kind = "anneal"
sweeps = 2000
replicas = {replicas}
quench = true
[sampler.schedule]
kind = "linear"
t_start = 1e-3
t_end = 0.0
{OUTPUT}"#
    )
}

/// A line-tension ladder at one temperature (slot 0: the scene's 0.004); dense, so
/// that pairs exchange (about 0.24, 0.8, 0.8 here).
fn line_tension_ladder_scene() -> String {
    format!(
        r#"seed = 13
{TWO_TYPES}
[sampler]
kind = "tempering"
sweeps = 2000
replicas = 4
t_min = 2e-4
t_max = 2e-4
exchange_every = 5
quench = true
[sampler.parameter_ladder]
key = "material.line_tension"
values = [0.004, 0.00398, 0.00396, 0.00394]
{OUTPUT}"#
    )
}

/// A critical-angle ladder crossed with a temperature ladder.
fn theta_c_ladder_scene() -> String {
    format!(
        r#"seed = 17
{ONE_TYPE_CRITICAL}
[sampler]
kind = "tempering"
sweeps = 2000
replicas = 3
t_min = 1e-4
t_max = 1.2e-4
exchange_every = 4
[sampler.parameter_ladder]
key = "energy.theta_c_deg"
values = [8.0, 8.5, 9.0]
{OUTPUT}"#
    )
}

/// Population annealing with HMC moves (a clone carries its HMC state), adapted in a
/// burn-in.
fn population_hmc_scene() -> String {
    population_scene()
        .replace(
            "[sampler.population]",
            "[sampler.hmc]\nevery = 4\nsteps = 6\ndt = 0.01\nadapt = true\n\n[sampler.population]",
        )
        .replace("quench = true", "quench = true\nburnin = 600")
}

/// An anneal with HMC whose step size adapts during a burn-in of 800 sweeps.
fn hmc_scene() -> String {
    format!(
        r#"seed = 21
{ONE_TYPE_CRITICAL}
[sampler]
kind = "anneal"
sweeps = 2000
replicas = 2
burnin = 800
quench = true
[sampler.schedule]
kind = "linear"
t_start = 5e-4
t_end = 0.0
[sampler.hmc]
every = 5
steps = 8
dt = 0.02
target_acceptance = 0.7
adapt = true
{OUTPUT}"#
    )
}

/// Two anneals whose displacement step adapts every 60 sweeps (stage ends off the sample
/// and checkpoint grids), in the colour order (parallel phases), quenched.
fn step_adapt_scene() -> String {
    anneal_scene(2)
        .replace(
            "quench = true",
            "quench = true\norder = \"colour\"\nstep = 0.2",
        )
        .replace(
            "[sampler.schedule]",
            "[sampler.step_adapt]\nevery = 60\n[sampler.schedule]",
        )
}

fn run_with_threads(scene: &Path, out: &Path, threads: usize) {
    run_ok(&[
        "run",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
        "--force",
        "--threads",
        &threads.to_string(),
    ]);
}

/// Starts a run, waits until its checkpoint records at least `min_done` sweeps, then
/// sends `sig` (KILL or INT) and waits for the process. Returns its exit code.
fn interrupt_after(scene: &Path, out: &Path, min_done: u64, sig: &str) -> Option<i32> {
    let mut child = vesica()
        .args([
            "run",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
            "--threads",
            "2",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn vesica");
    let cp = checkpoint_of(out);
    let t = Instant::now();
    loop {
        assert!(
            t.elapsed().as_secs() < 60,
            "no checkpoint at {min_done} sweeps"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before a checkpoint at {min_done} sweeps");
        }
        if let Ok(bytes) = std::fs::read(&cp) {
            if vesica::format::checkpoint::decode(&bytes).is_ok_and(|c| c.done >= min_done) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(&child, sig);
    child.wait().unwrap().code()
}
