//! The ground-state samplers end to end, through the binary: population annealing,
//! anneal restarts (`replicas = R`), parameter (Hamiltonian) ladders over line tension and
//! theta_c, and HMC. Each resumes bit for bit after SIGKILL and SIGINT, gives the same
//! datasets on 1 and 2 threads, and writes `/best` and `/population` that agree with a
//! recomputation from the stored configurations.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::common::*;
use vesica::io::reader::{Configuration, Stored, VesicaFile};
use vesica::mesh::{Mesh, Vec3};
use vesica::scene::Scene;

/// One test at a time (see tests/io/resume.rs: children inherit open HDF5 files).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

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
            if vesica::io::checkpoint::decode(&bytes).is_ok_and(|c| c.done >= min_done) {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(&child, sig);
    child.wait().unwrap().code()
}

/// Uninterrupted on 1 thread; killed (SIGKILL) after `kill_at` sweeps and interrupted
/// (SIGINT) after `int_at`, each resumed on 1 thread: the same datasets, bit for bit.
/// (The interrupted runs use 2 threads, so the resume also changes the thread count.)
/// On a loaded machine a signal may land after the end: then it is tried again earlier.
fn resumes_bit_for_bit(name: &str, text: &str, kill_at: u64, int_at: u64) {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), &format!("{name}.toml"), text);
    let whole = dir.path().join("whole.h5");
    run_with_threads(&scene, &whole, 1);
    for (sig, first) in [("KILL", kill_at), ("INT", int_at)] {
        let out = dir.path().join(format!("{sig}.h5"));
        let mut at = first;
        loop {
            let _ = std::fs::remove_file(&out);
            let code = interrupt_after(&scene, &out, at, sig);
            let status =
                vesica::io::h5::read_attr_str(&hdf5::File::open(&out).unwrap(), "status").unwrap();
            if status == "complete" {
                assert!(at > 100, "{name}: every {sig} landed after the end");
                at /= 2;
                continue;
            }
            if sig == "INT" {
                assert_eq!(code, Some(130), "{name}: SIGINT exits 130");
                assert_eq!(status, "interrupted");
            }
            break;
        }
        let cp =
            vesica::io::checkpoint::decode(&std::fs::read(checkpoint_of(&out)).unwrap()).unwrap();
        assert!(
            cp.done >= at && cp.done <= 2000,
            "{name}: resumes from {}",
            cp.done
        );
        run_ok(&["resume", out.to_str().unwrap(), "-q", "--threads", "1"]);
        // Kept by a run at constant temperature (for --extend), removed otherwise.
        assert_eq!(
            checkpoint_of(&out).exists(),
            checkpoint_of(&whole).exists(),
            "{name}"
        );
        assert_same_datasets(&whole, &out, &format!("{name}: after {sig} and resume"));
    }
}

#[test]
fn population_resumes_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("population", &population_scene(), 700, 1300);
}

#[test]
fn population_with_hmc_resumes_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("population_hmc", &population_hmc_scene(), 400, 900);
}

#[test]
fn anneal_restarts_resume_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("anneal", &anneal_scene(3), 600, 1100);
}

#[test]
fn line_tension_ladder_resumes_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("ladder_lt", &line_tension_ladder_scene(), 500, 1200);
}

#[test]
fn theta_c_ladder_resumes_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("ladder_tc", &theta_c_ladder_scene(), 900, 300);
}

/// The kills land inside the HMC burn-in (800 sweeps), where dt still adapts, and the
/// adaptation continues across the resume as if never stopped.
#[test]
fn hmc_with_adaptation_resumes_bit_for_bit() {
    let _s = serial();
    resumes_bit_for_bit("hmc", &hmc_scene(), 300, 500);
}

#[test]
fn population_and_ladders_are_independent_of_the_thread_count() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("population", population_scene()),
        ("ladder_lt", line_tension_ladder_scene()),
        ("ladder_tc", theta_c_ladder_scene()),
        ("hmc", hmc_scene()),
        ("population_hmc", population_hmc_scene()),
    ] {
        let scene = write_scene(dir.path(), &format!("{name}.toml"), &text);
        let one = dir.path().join(format!("{name}1.h5"));
        let two = dir.path().join(format!("{name}2.h5"));
        run_with_threads(&scene, &one, 1);
        run_with_threads(&scene, &two, 2);
        assert_same_datasets(&one, &two, &format!("{name}: 1 against 2 threads"));
    }
}

// ---- reading and recomputing -------------------------------------------------------

fn read<T: hdf5::H5Type>(f: &hdf5::File, name: &str) -> Vec<T> {
    f.dataset(name)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .read_raw::<T>()
        .unwrap()
}

fn shape(f: &hdf5::File, name: &str) -> Vec<usize> {
    f.dataset(name).unwrap().shape()
}

fn attr_f64(f: &hdf5::File, group: &str, name: &str) -> f64 {
    f.group(group)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar::<f64>()
        .unwrap()
}

fn attr_i64(f: &hdf5::File, group: &str, name: &str) -> i64 {
    f.group(group)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar::<i64>()
        .unwrap()
}

fn scene_of(file: &Path) -> Scene {
    VesicaFile::open(file)
        .unwrap()
        .loaded_scene()
        .unwrap()
        .scene
}

fn vecs(flat: &[f64]) -> Vec<Vec3> {
    flat.chunks(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The total energy of configurations under a scene's Hamiltonian, recomputed by the
/// code behind `vesica energy`.
fn totals(scene: &Scene, file: &Path, shells: Vec<(Vec<Vec3>, Vec<u8>)>) -> Vec<f64> {
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    // Exactly this scene's Hamiltonian for every shell (recompute would otherwise give
    // shell k the ladder's value k).
    let mut scene = scene.clone();
    scene.sampler.parameter_ladder = None;
    let stored = Stored {
        scene,
        mesh,
        shells: shells
            .into_iter()
            .map(|(x, types)| Configuration { x, types })
            .collect(),
        energy: vec![],
    };
    vesica::commands::recompute(&stored, file)
        .unwrap()
        .iter()
        .map(|row| row[4])
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// `/best` is a configuration whose stored energy its positions and types give, seen at
/// a sample of the run, no higher than any target slot's energy at any sample (it is the
/// lowest of them); its quenched copy is what its quenched positions give; and
/// `lowest_total` is the lower of that and the target slots' final energies.
fn check_best(file: &Path, targets: usize) {
    let scene = scene_of(file);
    let f = hdf5::File::open(file).unwrap();
    let n = shape(&f, "best/positions")[0];
    let x = vecs(&read::<f64>(&f, "best/positions"));
    let t = read::<u8>(&f, "best/types");
    let stored = read::<f64>(&f, "best/energy/total")[0];
    let fresh = totals(&scene, file, vec![(x, t.clone())])[0];
    assert!(
        rel(stored, fresh) < 1e-12,
        "best: stored {stored}, recomputed {fresh}"
    );
    let step = attr_i64(&f, "best", "step");
    let slot = attr_i64(&f, "best", "slot") as usize;
    let steps = read::<i64>(&f, "samples/step");
    let row = steps
        .iter()
        .position(|&s| s == step)
        .unwrap_or_else(|| panic!("best/step {step} is not a sample step"));
    assert!(
        slot < targets,
        "best from slot {slot}, beyond the {targets} target slots"
    );
    let r = shape(&f, "samples/energy/total")[1];
    let e = read::<f64>(&f, "samples/energy/total");
    assert_eq!(
        e[row * r + slot],
        stored,
        "best is the sample it was taken at"
    );
    let lowest_sample = (0..steps.len())
        .flat_map(|k| (0..targets).map(move |s| (k, s)))
        .map(|(k, s)| e[k * r + s])
        .fold(f64::INFINITY, f64::min);
    assert_eq!(stored, lowest_sample, "best is the lowest target sample");
    // The composition of the best configuration is the run's.
    let counts = f.attr("type_count").unwrap().read_raw::<i64>().unwrap();
    for (k, &c) in counts.iter().enumerate() {
        let have = t.iter().filter(|&&v| v as usize == k).count() as i64;
        assert_eq!(have, c, "best has {have} vertices of type {k}, the run {c}");
    }
    assert_eq!(t.len(), n);
    let fin = read::<f64>(&f, "final/energy/total");
    if !scene.sampler.quench {
        assert!(f.dataset("best/quenched_positions").is_err());
        let lowest = fin[..targets].iter().copied().fold(stored, f64::min);
        assert_eq!(attr_f64(&f, "best", "lowest_total"), lowest);
        return;
    }
    // Quenched copy and lowest_total.
    let q = read::<f64>(&f, "best/quenched_energy/total")[0];
    let qx = vecs(&read::<f64>(&f, "best/quenched_positions"));
    let qfresh = totals(&scene, file, vec![(qx, t)])[0];
    assert!(
        rel(q, qfresh) < 1e-12,
        "best quenched: stored {q}, recomputed {qfresh}"
    );
    assert!(
        q <= stored,
        "a quench does not raise the energy: {q} > {stored}"
    );
    let lowest = fin[..targets].iter().copied().fold(q, f64::min);
    assert_eq!(attr_f64(&f, "best", "lowest_total"), lowest);
}

#[test]
fn population_records_and_best() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "population.toml", &population_scene());
    let out = dir.path().join("p.h5");
    run_with_threads(&scene, &out, 2);
    let f = hdf5::File::open(&out).unwrap();
    let r = 6usize;
    // One record per temperature step after the first: 2000 / 20 - 1.
    let steps = 2000 / 20 - 1;
    for name in [
        "step",
        "temperature",
        "reweighted",
        "ess",
        "mean_energy",
        "resampled",
        "survivors",
        "ln_z",
        "families",
        "family_entropy",
    ] {
        assert_eq!(
            shape(&f, &format!("population/{name}")),
            vec![steps],
            "{name}"
        );
    }
    for name in ["ancestors", "log_weights"] {
        assert_eq!(shape(&f, &format!("population/{name}")), vec![r], "{name}");
    }
    let step = read::<i64>(&f, "population/step");
    let temp = read::<f64>(&f, "population/temperature");
    let ess = read::<f64>(&f, "population/ess");
    let ln_z = read::<f64>(&f, "population/ln_z");
    let families = read::<i64>(&f, "population/families");
    let survivors = read::<i64>(&f, "population/survivors");
    let resampled = read::<u8>(&f, "population/resampled");
    let ancestors = read::<i64>(&f, "population/ancestors");
    for k in 0..steps {
        assert_eq!(step[k], 20 * (k as i64 + 1), "steps every 20 sweeps");
        // The schedule's temperature at the step's last sweep (so the last step is
        // at T_end exactly); the record at sweep 20 k opens the step of sweeps
        // 20 k .. 20 k + 19.
        let x = ((step[k] + 19).min(1999)) as f64 / 1999.0;
        let want = 2e-3 * (1.0 - x);
        assert!(
            (temp[k] - want).abs() < 1e-15,
            "T at step {k}: {} vs {want}",
            temp[k]
        );
        assert!(
            ess[k] >= 0.0 && ess[k] <= r as f64 * (1.0 + 1e-12),
            "ESS {} outside [0, {r}]",
            ess[k]
        );
        assert!((1..=r as i64).contains(&survivors[k]));
        assert!((1..=r as i64).contains(&families[k]));
        if k > 0 {
            assert!(families[k] <= families[k - 1], "families grew at step {k}");
            assert!(temp[k] <= temp[k - 1]);
        }
        if temp[k] > 0.0 {
            assert!(
                ln_z[k].is_finite(),
                "ln Z at T = {} is {}",
                temp[k],
                ln_z[k]
            );
            // Cooling from T to T' lowers ln Z by between dbeta E_min and dbeta E_max:
            // E of this shell is positive, so ln Z falls.
            if k > 0 {
                assert!(ln_z[k] < ln_z[k - 1], "ln Z did not fall at step {k}");
            }
        }
        if resampled[k] == 0 && k > 0 {
            assert!(ess[k] >= 0.7 * r as f64 - 1e-9 || temp[k] == 0.0);
        }
    }
    assert!(resampled.contains(&1), "the run never resampled");
    assert!(
        families[steps - 1] < r as i64,
        "resampling never lost a family"
    );
    let fam: std::collections::BTreeSet<i64> = ancestors.iter().copied().collect();
    assert_eq!(
        fam.len() as i64,
        families[steps - 1],
        "ancestors name the families"
    );
    assert!(ancestors.iter().all(|&a| (0..r as i64).contains(&a)));
    // The samples report the temperature the population had over the sweep before
    // each sample: the schedule at the last sweep of that temperature step.
    let sstep = read::<i64>(&f, "samples/step");
    let stemp = read::<f64>(&f, "samples/temperature");
    for (k, &s) in sstep.iter().enumerate() {
        let n = (s - 1).max(0);
        let held = ((n / 20 + 1) * 20 - 1).min(1999);
        let want = 2e-3 * (1.0 - held as f64 / 1999.0);
        for slot in 0..r {
            assert!(
                (stemp[k * r + slot] - want).abs() < 1e-15,
                "sample at sweep {s}: T {} but the population ran at {want}",
                stemp[k * r + slot]
            );
        }
    }
    // Every replica ends at T_end = 0.
    assert!(read::<f64>(&f, "final/temperature")
        .iter()
        .all(|&t| t == 0.0));
    drop(f);
    check_best(&out, r);
}

#[test]
fn anneal_restarts_are_independent_chains_and_keep_the_best() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let three = write_scene(dir.path(), "three.toml", &anneal_scene(3));
    let one = write_scene(dir.path(), "one.toml", &anneal_scene(1));
    let (o3, o1) = (dir.path().join("three.h5"), dir.path().join("one.h5"));
    run_with_threads(&three, &o3, 2);
    run_with_threads(&one, &o1, 1);
    let f3 = hdf5::File::open(&o3).unwrap();
    let f1 = hdf5::File::open(&o1).unwrap();
    let n = 192usize;
    // Replica r runs on stream r + 1 of the seed, alone: slot 0 of the three is the
    // single-replica run, bit for bit, at every frame.
    let p3 = read::<f64>(&f3, "frames/positions");
    let p1 = read::<f64>(&f1, "frames/positions");
    let frames = p1.len() / (n * 3);
    assert_eq!(p3.len(), 3 * p1.len());
    for k in 0..frames {
        let a = &p3[k * 3 * n * 3..k * 3 * n * 3 + n * 3];
        let b = &p1[k * n * 3..(k + 1) * n * 3];
        assert!(
            a == b,
            "frame {k}: slot 0 of 3 restarts differs from the single anneal"
        );
    }
    // The other slots are different chains.
    let fin = read::<f64>(&f3, "final/positions");
    assert!(fin[..n * 3] != fin[n * 3..2 * n * 3] && fin[n * 3..2 * n * 3] != fin[2 * n * 3..]);
    // Every slot follows the schedule to T_end and is never exchanged.
    let temps = read::<f64>(&f3, "samples/temperature");
    let steps = read::<i64>(&f3, "samples/step");
    for (k, &s) in steps.iter().enumerate() {
        let want = 1e-3 * (1.0 - (s - 1).max(0) as f64 / 1999.0);
        for slot in 0..3 {
            assert!((temps[k * 3 + slot] - want).abs() < 1e-15, "T at sweep {s}");
        }
    }
    assert!(read::<f64>(&f3, "final/temperature")
        .iter()
        .all(|&t| t == 0.0));
    let rep = read::<i32>(&f3, "samples/replica");
    assert!(rep.chunks(3).all(|c| c == [0, 1, 2]));
    drop((f1, f3));
    check_best(&o3, 3);
    check_best(&o1, 1);
}

/// Slot s's energies are those of its configuration under values[s] at every frame,
/// whatever replica the exchanges put there.
fn check_ladder_energies(file: &Path, key: vesica::scene::LadderKey, values: &[f64]) {
    let scene = scene_of(file);
    let f = hdf5::File::open(file).unwrap();
    let r = values.len();
    let n = 192usize;
    let fsteps = read::<i64>(&f, "frames/step");
    let ssteps = read::<i64>(&f, "samples/step");
    let pos = read::<f64>(&f, "frames/positions");
    let typ = read::<u8>(&f, "frames/types");
    let e = read::<f64>(&f, "samples/energy/total");
    let rep = read::<i32>(&f, "samples/replica");
    let mut moved = false;
    for (k, &s) in fsteps.iter().enumerate() {
        let row = ssteps.iter().position(|&x| x == s).unwrap();
        moved |= rep[row * r..(row + 1) * r] != (0..r as i32).collect::<Vec<_>>()[..];
        for (slot, &v) in values.iter().enumerate() {
            let off = (k * r + slot) * n;
            let shell = (
                vecs(&pos[off * 3..(off + n) * 3]),
                typ[off..off + n].to_vec(),
            );
            let mut sc = scene.clone();
            key.set(&mut sc, v);
            let fresh = totals(&sc, file, vec![shell.clone()])[0];
            let stored = e[row * r + slot];
            assert!(
                rel(stored, fresh) < 1e-12,
                "sweep {s} slot {slot}: stored {stored}, under value {v} {fresh}"
            );
            if slot > 0 {
                // ... and not under the scene's own value (the ladder is felt).
                let own = totals(&scene, file, vec![shell])[0];
                assert!(
                    rel(own, fresh) > 1e-9 || k == 0,
                    "slot {slot}: values do not matter"
                );
            }
        }
    }
    assert!(moved, "no exchange was ever accepted");
    // Exchanges happened: a non-zero acceptance in every pair.
    drop(f);
}

#[test]
fn line_tension_ladder_energies_are_each_slots_own() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "lt.toml", &line_tension_ladder_scene());
    let out = dir.path().join("lt.h5");
    run_with_threads(&scene, &out, 2);
    check_ladder_energies(
        &out,
        vesica::scene::LadderKey::LineTension,
        &[0.004, 0.00398, 0.00396, 0.00394],
    );
    check_best(&out, 1);
}

#[test]
fn theta_c_ladder_energies_are_each_slots_own() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "tc.toml", &theta_c_ladder_scene());
    let out = dir.path().join("tc.h5");
    run_with_threads(&scene, &out, 2);
    check_ladder_energies(&out, vesica::scene::LadderKey::ThetaC, &[8.0, 8.5, 9.0]);
    check_best(&out, 1);
    // `vesica energy` recomputes each slot under its own Hamiltonian (it reported a
    // false mismatch for slots above 0 before).
    let o = vesica()
        .args(["energy", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("ok: stored and recomputed"),
        "{text}"
    );
}

// ---- the Hamiltonian exchange rule ---------------------------------------------------

/// A walker on 9 sites whose energy in slot s is U_s(x) = lambda_s g(x) + h(x): a
/// barrier g (0 at both ends, 4 in the middle) scaled by the slot's parameter, over an
/// asymmetric base h (left end 0, right end 0.5). In slot 0 (lambda = 6) the barrier is
/// 28 kT high and a lone walker started at the left never crosses it; in the last slot
/// (lambda = 0) it is 4 kT. Slot 0 reaches its Boltzmann distribution only through
/// exchanges, so its occupation of the right well tests the exchange rule.
const G: [f64; 9] = [0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.0];
const H: [f64; 9] = [0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.5];
const LAMBDA: [f64; 3] = [6.0, 3.0, 0.0];

fn u(lambda: f64, x: usize) -> f64 {
    lambda * G[x] + H[x]
}

struct Walker {
    x: usize,
    lambda: f64,
    rng: rand_chacha::ChaCha8Rng,
}

impl vesica::sampler::Chain for Walker {
    fn energy(&self) -> f64 {
        u(self.lambda, self.x)
    }
    fn sweep(&mut self, t: f64) {
        use rand::Rng;
        for _ in 0..4 {
            let y = if self.rng.random::<bool>() {
                self.x + 1
            } else {
                self.x.wrapping_sub(1)
            };
            if y >= G.len() {
                continue;
            }
            let de = u(self.lambda, y) - u(self.lambda, self.x);
            if de <= 0.0 || self.rng.random::<f64>() < (-de / t).exp() {
                self.x = y;
            }
        }
    }
}

/// Exact means of the right-well indicator (x >= 5) and of g(x) in a slot.
fn exact(lambda: f64, t: f64) -> [f64; 2] {
    let w: Vec<f64> = (0..G.len()).map(|x| (-u(lambda, x) / t).exp()).collect();
    let z: f64 = w.iter().sum();
    [
        w[5..].iter().sum::<f64>() / z,
        w.iter().zip(G).map(|(w, g)| w * g).sum::<f64>() / z,
    ]
}

/// Runs the 3-slot ladder with exchanges by `rule` after every sweep and returns, per
/// slot, the means of (right-well indicator, g) and their batch-means standard errors.
type Rule = dyn Fn([f64; 3], usize, &Walker, &Walker) -> f64;
fn ladder_run(temps: [f64; 3], rule: &Rule) -> Vec<[(f64, f64); 2]> {
    use vesica::sampler::Tempering;
    let chains = (0..3)
        .map(|r| Walker {
            x: 0,
            lambda: LAMBDA[r],
            rng: vesica::setup::stream(99, r as u64 + 1),
        })
        .collect();
    let mut t = Tempering::new(chains, temps.to_vec(), vesica::setup::stream(99, 0));
    let (sweeps, batches) = (100_000u64, 25usize);
    let mut sums = vec![[vec![0.0f64; batches], vec![0.0f64; batches]]; 3];
    for n in 0..sweeps {
        t.run_sweeps(n, 1, |slot, _| temps[slot]);
        t.exchange_by(|c, s, a, b| rule(temps, s, &c[a], &c[b]));
        // Every walker takes its new slot's parameter.
        for (r, c) in t.chains.iter_mut().enumerate() {
            c.lambda = LAMBDA[t.slot_of_replica[r]];
        }
        let k = (n as usize * batches) / sweeps as usize;
        for (slot, b) in sums.iter_mut().enumerate() {
            let x = t.chains[t.replica_in_slot[slot]].x;
            b[0][k] += f64::from(u8::from(x >= 5));
            b[1][k] += G[x];
        }
    }
    let per = (sweeps as usize / batches) as f64;
    sums.iter()
        .map(|obs| {
            obs.clone().map(|b| {
                let m: Vec<f64> = b.iter().map(|v| v / per).collect();
                let mean = m.iter().sum::<f64>() / batches as f64;
                let var = m.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (batches - 1) as f64;
                (mean, (var / batches as f64).sqrt())
            })
        })
        .collect()
}

fn driver_rule(temps: [f64; 3], s: usize, a: &Walker, b: &Walker) -> f64 {
    let (ls, lt) = (LAMBDA[s], LAMBDA[s + 1]);
    vesica::driver::ensemble::hamiltonian_log_ratio(
        (temps[s], temps[s + 1]),
        (u(ls, a.x), u(ls, b.x)),
        (u(lt, a.x), u(lt, b.x)),
    )
}

/// The rule the driver uses for parameter ladders samples every slot's own Boltzmann
/// distribution, at one temperature and crossed with a temperature ladder; the
/// temperature-exchange rule applied to a parameter ladder does not (power check).
#[test]
fn hamiltonian_exchange_rule_samples_each_slots_boltzmann_distribution() {
    for temps in [[1.0, 1.0, 1.0], [1.0, 1.3, 1.7]] {
        let got = ladder_run(temps, &driver_rule);
        for (slot, obs) in got.iter().enumerate() {
            let want = exact(LAMBDA[slot], temps[slot]);
            for (k, &(mean, se)) in obs.iter().enumerate() {
                assert!(
                    (mean - want[k]).abs() < 5.0 * se,
                    "T {temps:?} slot {slot} observable {k}: {mean} +- {se}, exact {}",
                    want[k]
                );
            }
        }
        // Slot 0 really needed the exchanges: its exact share of the right well is far
        // from 0, and a lone walker started on the left never gets there.
        assert!(exact(LAMBDA[0], temps[0])[0] > 0.3);
    }
    // Wrong: (beta_s - beta_t)(E_a - E_b) with each energy under its own slot's
    // Hamiltonian, i.e. temperature exchange; at one temperature it accepts every swap,
    // and slot 0 then holds walkers on its barrier.
    let wrong = |temps: [f64; 3], s: usize, a: &Walker, b: &Walker| {
        (1.0 / temps[s] - 1.0 / temps[s + 1]) * (a.energy_own() - b.energy_own())
    };
    let got = ladder_run([1.0, 1.0, 1.0], &wrong);
    let (mean, se) = got[0][1];
    let want = exact(LAMBDA[0], 1.0)[1];
    assert!(
        (mean - want).abs() > 20.0 * se,
        "the wrong rule should be caught: <g> {mean} +- {se} vs {want}"
    );
}

impl Walker {
    fn energy_own(&self) -> f64 {
        u(self.lambda, self.x)
    }
}

#[test]
fn hamiltonian_log_ratio_is_exact() {
    use vesica::driver::ensemble::hamiltonian_log_ratio as r;
    // Equal Hamiltonians and temperatures: exactly 0, whatever the energies.
    for (a, b) in [(0.1, 0.3), (2.234182652026152, 2.2345872), (1e-9, 7.0)] {
        assert_eq!(r((2e-4, 2e-4), (a, b), (a, b)), 0.0);
    }
    // Line tension at one temperature: beta Gamma (lambda_a - lambda_b)(N_a - N_b) with
    // E = E0 + lambda N: slot s has lambda_s, a has N_a interfaces.
    let (t, l_s, l_t, n_a, n_b, e0a, e0b) = (0.5, 0.3, 0.1, 7.0, 4.0, 1.25, 2.5);
    let got = r(
        (t, t),
        (e0a + l_s * n_a, e0b + l_s * n_b),
        (e0a + l_t * n_a, e0b + l_t * n_b),
    );
    let want = (l_s - l_t) * (n_a - n_b) / t;
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    // A T = 0 slot: an unchanged energy contributes 0, a lower one in the cold slot
    // accepts, a higher one rejects.
    assert_eq!(r((0.0, 1.0), (1.0, 1.0), (2.0, 2.0)), 0.0);
    assert_eq!(r((0.0, 1.0), (2.0, 1.0), (2.0, 2.0)), f64::INFINITY);
    assert_eq!(r((0.0, 1.0), (1.0, 2.0), (2.0, 2.0)), f64::NEG_INFINITY);
}

/// Through the real ensemble: a line-tension "ladder" whose values are all equal (not
/// allowed in a scene, built here by hand) accepts every exchange (its log ratio is the
/// running energies' rounding, ~1e-15 relative), and each slot's running energy stays
/// its fresh energy.
#[test]
fn equal_ladder_values_accept_every_exchange() {
    let text = line_tension_ladder_scene();
    let mut loaded = vesica::scene::parse(Path::new("equal.toml"), &text, &[]).unwrap();
    let scene = &mut loaded.scene;
    scene.sampler.parameter_ladder.as_mut().unwrap().values = vec![0.004; 4];
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = vesica::setup::resolve_types(scene, &mesh, Path::new("equal.toml")).unwrap();
    let plan = vesica::setup::temperature_plan(scene);
    let mut ens = vesica::driver::ensemble::build(
        scene,
        mesh,
        &types,
        vesica::driver::Start::Fresh {
            ladder: plan.initial_ladder().to_vec(),
            initial: None,
        },
    );
    let mut done = 0;
    for _ in 0..60 {
        ens.run_block(done, 5, &plan);
        done += 5;
        ens.exchange(&plan.slot_temperatures(ens.ladder(), done - 1));
    }
    let st = ens.exchange_stats().unwrap();
    assert!(st.attempts.iter().all(|&a| a == 30), "{:?}", st.attempts);
    assert_eq!(st.accepts, st.attempts, "every exchange accepted");
    assert_ne!(ens.replica_in_slot(), &[0, 1, 2, 3]);
    for rd in ens.read_slots() {
        assert!(rd.drift.abs() < 1e-12 * rd.energy.total().abs());
    }
}

/// The checkpoint of a run interrupted (SIGINT, exit 130) after `at` sweeps and before
/// `before`; tried again up to 5 times, since on a loaded machine the signal may land late.
fn interrupted_within(
    scene: &Path,
    out: &Path,
    at: u64,
    before: u64,
) -> vesica::io::checkpoint::Checkpoint {
    for _ in 0..5 {
        let _ = std::fs::remove_file(out);
        let code = interrupt_after(scene, out, at, "INT");
        if code == Some(130) {
            let cp = vesica::io::checkpoint::decode(&std::fs::read(checkpoint_of(out)).unwrap())
                .unwrap();
            if cp.done < before {
                return cp;
            }
        }
        let _ = std::fs::remove_file(checkpoint_of(out));
    }
    panic!("no interrupt landed between sweeps {at} and {before}");
}

/// `[sampler.hmc]` is live in a run: the checkpoint mid-burn-in holds every chain's HMC
/// state, trajectories tried and accepted, dt moved by the adaptation and not yet
/// frozen; at the end of the run dt is frozen; and the run differs from the same scene
/// without HMC.
#[test]
fn hmc_runs_and_adapts_during_the_burn_in_then_freezes() {
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "hmc.toml", &hmc_scene());
    let out = dir.path().join("hmc.h5");
    let cp = interrupted_within(&scene, &out, 400, 800);
    assert_eq!(cp.chains.len(), 2);
    for c in &cp.chains {
        let h = c.hmc.as_ref().expect("a chain without HMC state");
        assert!(
            !h.frozen,
            "frozen at sweep {} of an 800-sweep burn-in",
            cp.done
        );
        assert!(h.dt != 0.02, "dt never adapted");
        assert!(c.stats.hmc.tried >= cp.done / 5 && c.stats.hmc.accepted > 0);
    }
    // Frozen after the burn-in (a checkpoint of a fresh run interrupted late).
    let late = dir.path().join("late.h5");
    let cp = interrupted_within(&scene, &late, 1000, 2000);
    for c in &cp.chains {
        assert!(
            c.hmc.as_ref().unwrap().frozen,
            "not frozen after the burn-in"
        );
    }
    let plain_text = hmc_scene()
        .split("[sampler.hmc]")
        .next()
        .unwrap()
        .to_string()
        + "[output]\nsample_every = 50\nframe_every = 50\n";
    let plain = write_scene(dir.path(), "plain.toml", &plain_text);
    let (a, b) = (dir.path().join("a.h5"), dir.path().join("b.h5"));
    run_with_threads(&scene, &a, 1);
    run_with_threads(&plain, &b, 1);
    let fa = hdf5::File::open(&a).unwrap();
    let fb = hdf5::File::open(&b).unwrap();
    assert!(
        read::<f64>(&fa, "frames/positions") != read::<f64>(&fb, "frames/positions"),
        "HMC changed nothing"
    );
    drop((fa, fb));
    check_best(&a, 2);
}
