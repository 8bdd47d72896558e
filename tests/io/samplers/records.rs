//! What the samplers record in a run: `/population` of population annealing and its
//! `/best`, anneal restarts as independent chains keeping the best, and HMC adapting
//! its step during the burn-in, then frozen.

use std::path::Path;

use super::recompute::*;
use super::*;

#[test]
fn population_records_and_best() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = population_scene().write(dir.path(), "population.toml");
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
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let three = anneal_scene(3).write(dir.path(), "three.toml");
    let one = anneal_scene(1).write(dir.path(), "one.toml");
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

/// The checkpoint of a run stopped after exactly `sweeps` sweeps: its first block ends
/// there (every output period set to it) and a time limit far below one block stops it
/// at that block's end (exit 3). Deterministic, unlike a signal racing a 0.3 s run.
fn stopped_after(scene: &Path, out: &Path, sweeps: u64) -> crate::common::checkpoint::Checkpoint {
    let mut cmd = crate::common::command(env!("CARGO_BIN_EXE_vesica"));
    cmd.args(["run", s(scene), "-o", s(out), "-q", "--max-hours", "1e-9"]);
    for key in ["sample_every", "frame_every", "checkpoint_every"] {
        cmd.arg("--set").arg(format!("output.{key}={sweeps}"));
    }
    let o = cmd.output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let cp =
        crate::common::checkpoint::decode(&std::fs::read(checkpoint_of(out)).unwrap()).unwrap();
    assert_eq!(
        cp.done, sweeps,
        "stopped elsewhere than after its first block"
    );
    cp
}

/// `[sampler.hmc]` is live in a run: the checkpoint mid-burn-in holds every chain's HMC
/// state, trajectories tried and accepted, dt moved by the adaptation and not yet
/// frozen; at the end of the run dt is frozen; and the run differs from the same scene
/// without HMC.
#[test]
fn hmc_runs_and_adapts_during_the_burn_in_then_freezes() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = hmc_scene().write(dir.path(), "hmc.toml");
    let out = dir.path().join("hmc.h5");
    let cp = stopped_after(&scene, &out, 600);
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
    // Frozen after the burn-in (a checkpoint of a fresh run stopped late).
    let late = dir.path().join("late.h5");
    let cp = stopped_after(&scene, &late, 1500);
    for c in &cp.chains {
        assert!(
            c.hmc.as_ref().unwrap().frozen,
            "not frozen after the burn-in"
        );
    }
    // The same scene without HMC, and without checkpoints.
    let plain = hmc_scene()
        .unset("sampler.hmc")
        .unset("output.checkpoint_every")
        .write(dir.path(), "plain.toml");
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
