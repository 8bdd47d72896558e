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

/// Two types on (3,2) with a line tension (no sampler, no output yet).
fn two_types() -> Scene {
    Scene::new().mesh(3, 2).line_tension(0.004).types(
        &[Type::new("hard", 2.0, 0.3), Type::new("soft", 1.0, 0.01)],
        &[0.8, 0.2],
    )
}

/// One type on (3,2) with the critical-angle bending energy at 8 degrees.
fn one_type_critical() -> Scene {
    Scene::new()
        .mesh(3, 2)
        .material(2.0, 800.0)
        .set("energy.bend", "critical")
        .set("energy.theta_c_deg", 8.0)
}

/// The output of every scene here: samples and frames every 50, checkpoints every 100.
fn output(s: Scene) -> Scene {
    s.sample_every(50).frame_every(50).checkpoint_every(100)
}

/// Population annealing: 6 replicas, 100 temperature steps, resampling often, quench.
fn population_scene() -> Scene {
    output(
        two_types()
            .seed(3)
            .set("sampler.kind", "population")
            .sweeps(2000)
            .replicas(6)
            .quench()
            .schedule("linear", 2e-3, 0.0)
            .set("sampler.population.ess_fraction", 0.7)
            .set("sampler.population.every", 20),
    )
}

/// Three independent anneals, quenched.
fn anneal_scene(replicas: u32) -> Scene {
    output(
        two_types()
            .seed(9)
            .set("sampler.kind", "anneal")
            .sweeps(2000)
            .replicas(replicas)
            .quench()
            .schedule("linear", 1e-3, 0.0),
    )
}

/// A line-tension ladder at one temperature (slot 0: the scene's 0.004); dense, so
/// that pairs exchange (about 0.24, 0.8, 0.8 here).
fn line_tension_ladder_scene() -> Scene {
    output(
        two_types()
            .seed(13)
            .temper(2000, 4, 2e-4, 2e-4)
            .exchange_every(5)
            .quench()
            .set("sampler.parameter_ladder.key", "material.line_tension")
            .set(
                "sampler.parameter_ladder.values",
                vec![0.004, 0.00398, 0.00396, 0.00394],
            ),
    )
}

/// A critical-angle ladder crossed with a temperature ladder.
fn theta_c_ladder_scene() -> Scene {
    output(
        one_type_critical()
            .seed(17)
            .temper(2000, 3, 1e-4, 1.2e-4)
            .exchange_every(4)
            .set("sampler.parameter_ladder.key", "energy.theta_c_deg")
            .set("sampler.parameter_ladder.values", vec![8.0, 8.5, 9.0]),
    )
}

/// Population annealing with HMC moves (a clone carries its HMC state), adapted in a
/// burn-in.
fn population_hmc_scene() -> Scene {
    population_scene()
        .set("sampler.burnin", 600)
        .set("sampler.hmc.every", 4)
        .set("sampler.hmc.steps", 6)
        .set("sampler.hmc.dt", 0.01)
        .set("sampler.hmc.adapt", true)
}

/// An anneal with HMC whose step size adapts during a burn-in of 800 sweeps.
fn hmc_scene() -> Scene {
    output(
        one_type_critical()
            .seed(21)
            .set("sampler.kind", "anneal")
            .sweeps(2000)
            .replicas(2)
            .set("sampler.burnin", 800)
            .quench()
            .schedule("linear", 5e-4, 0.0)
            .set("sampler.hmc.every", 5)
            .set("sampler.hmc.steps", 8)
            .set("sampler.hmc.dt", 0.02)
            .set("sampler.hmc.target_acceptance", 0.7)
            .set("sampler.hmc.adapt", true),
    )
}

/// Two anneals whose displacement step adapts every 60 sweeps (stage ends off the sample
/// and checkpoint grids), in the colour order (parallel phases), quenched.
fn step_adapt_scene() -> Scene {
    anneal_scene(2)
        .set("sampler.order", "colour")
        .step(0.2)
        .set("sampler.step_adapt.every", 60)
}

fn run_with_threads(scene: &Path, out: &Path, threads: usize) {
    Run::new(scene).output(out).force().threads(threads).ok();
}

/// Starts a run, waits until its checkpoint records at least `min_done` sweeps, then
/// sends `sig` (KILL or INT) and waits for the process. Returns its exit code.
fn interrupt_after(scene: &Path, out: &Path, min_done: u64, sig: &str) -> Option<i32> {
    let mut child = Run::new(scene)
        .output(out)
        .threads(2)
        .command()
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
            if checkpoint::decode(&bytes).is_ok_and(|c| c.done >= min_done) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(&child, sig);
    child.wait().unwrap().code()
}
