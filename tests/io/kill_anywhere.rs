//! Kill anywhere: for a tempering, a population (both resampling rules) and an
//! anneal-with-quench scene, SIGKILL at instants spread over the whole life of the
//! process (start-up, the file's creation, flushes, blocks, checkpoints half-written
//! and written, the end of sampling, every step of the finish: the deterministic
//! `VESICA_KILL_AT` hook; and a few timer kills), then what `vesica info` advises
//! (`vesica resume`, or `vesica run --force`): every file ends complete, with the same
//! files beside it, bitwise equal (datasets and .xdmf) to an uninterrupted run.
//! A second kill, in the resume, is recovered the same way.

use std::time::Duration;

use super::finish::{
    anneal_quench, assert_like_reference, killed, recover, reference, tempering, text, vesica_at,
    FINISH_POINTS,
};
use crate::common::{s, Run, Scene, Serial, HARD, SOFT};

static SERIAL: Serial = Serial::new();

/// Two types, line tension and HMC, resampling at every step (ess_fraction 1) by `rule`,
/// a checkpoint every 3 sweeps: the scene of issue 21's item 2, small.
fn population(rule: &str) -> Scene {
    Scene::new()
        .seed(4)
        .mesh(2, 1)
        .line_tension(0.05)
        .types(&[HARD, SOFT], &[0.7, 0.3])
        .set("sampler.kind", "population")
        .sweeps(60)
        .replicas(6)
        .set("sampler.population.ess_fraction", 1.0)
        .set("sampler.population.resampling", rule)
        .set("sampler.population.every", 2)
        .set("sampler.hmc.every", 3)
        .set("sampler.hmc.steps", 5)
        .set("sampler.hmc.dt", 0.02)
        .set("sampler.hmc.adapt", false)
        .schedule("exponential", 1e-2, 1e-5)
        .sample_every(6)
        .frame_every(30)
        .checkpoint_every(3)
}

/// The instants of the hook, in the order a run meets them.
fn instants() -> Vec<String> {
    let mut v: Vec<String> = [
        "run:locked",
        "create:opened",
        "create:header",
        "create:flushed",
        // The first flush is the creation's; the next two are the first frame's and
        // the first checkpoint's, before it is written.
        "flush#2",
        "flush#3",
        "checkpoint:writing#1",
        "checkpoint:written#1",
        "block#1",
        "block#2",
        "flush#6",
        "checkpoint:writing#2",
        "checkpoint:written#3",
        "block#3",
        "sampled",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    v.extend(FINISH_POINTS.iter().map(|x| x.to_string()));
    v
}

#[test]
fn a_kill_at_any_instant_ends_complete_and_bitwise_equal() {
    let _s = SERIAL.hold();
    let root = tempfile::tempdir().unwrap();
    let scenes = [
        ("tempering", tempering()),
        ("population-nearest", population("nearest")),
        ("population-systematic", population("systematic")),
        ("anneal-quench", anneal_quench()),
    ];
    let mut count = 0;
    for (name, scene) in &scenes {
        let scene = scene.write(root.path(), &format!("{name}.toml"));
        let ref_dir = root.path().join(format!("{name}-ref"));
        std::fs::create_dir(&ref_dir).unwrap();
        reference(&ref_dir, &scene);
        let mut case = 0;
        let mut next_dir = || {
            case += 1;
            let d = root.path().join(format!("{name}-{case}"));
            std::fs::create_dir(&d).unwrap();
            d
        };
        for at in instants() {
            let what = format!("{name}, killed at {at}");
            let dir = next_dir();
            let out = dir.join("out.h5");
            let o = vesica_at(&["run", s(&scene), "-o", s(&out), "-q"], Some(&at));
            assert!(killed(&o), "{what}: not killed: {}", text(&o));
            count += 1;
            recover(&out, &scene, &what);
            assert_like_reference(&dir, &ref_dir, &what);
        }
        // Killed again while resuming: in its first block, and in its finish.
        for (first, second) in [
            ("block#2", "block#1"),
            ("checkpoint:written#2", "finish:copied"),
        ] {
            let what = format!("{name}, killed at {first}, then in the resume at {second}");
            let dir = next_dir();
            let out = dir.join("out.h5");
            let o = vesica_at(&["run", s(&scene), "-o", s(&out), "-q"], Some(first));
            assert!(killed(&o), "{what}: not killed: {}", text(&o));
            let o = vesica_at(&["resume", s(&out), "-q"], Some(second));
            assert!(killed(&o), "{what}: the resume not killed: {}", text(&o));
            count += 2;
            recover(&out, &scene, &what);
            assert_like_reference(&dir, &ref_dir, &what);
        }
        // A few kills by the clock: wherever they land (a run of these scenes takes
        // tens of milliseconds), the same promise.
        for ms in [3u64, 10, 25, 60] {
            let what = format!("{name}, killed {ms} ms after start");
            let dir = next_dir();
            let out = dir.join("out.h5");
            let mut child = Run::new(&scene)
                .output(&out)
                .command()
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(ms));
            let _ = child.kill();
            let _ = child.wait();
            recover(&out, &scene, &what);
            assert_like_reference(&dir, &ref_dir, &what);
        }
    }
    eprintln!(
        "kill anywhere: {count} deterministic kills over {} scenes, all recovered bitwise",
        scenes.len()
    );
    assert!(count >= 4 * 20);
}

#[test]
fn every_population_checkpoint_resumes_with_either_resampling_rule() {
    let _s = SERIAL.hold();
    let root = tempfile::tempdir().unwrap();
    for rule in ["nearest", "systematic"] {
        let scene = population(rule).write(root.path(), &format!("{rule}.toml"));
        // Sweep 0 and every 3 sweeps to 57: 20 checkpoints, each taken just after a
        // resampling moved replicas between slots (ess_fraction = 1).
        for k in 1..=20 {
            let what = format!("{rule}: killed after checkpoint {k}");
            let out = root.path().join(format!("{rule}-{k}.h5"));
            let at = format!("checkpoint:written#{k}");
            let o = vesica_at(&["run", s(&scene), "-o", s(&out), "-q"], Some(&at));
            assert!(killed(&o), "{what}: not killed: {}", text(&o));
            let o = vesica_at(&["resume", s(&out), "-q"], None);
            assert!(o.status.success(), "{what}: {}", text(&o));
        }
    }
}

#[test]
fn a_swmr_run_killed_hard_is_resumed_without_hdf5_tools() {
    let _s = SERIAL.hold();
    let root = tempfile::tempdir().unwrap();
    let scene = tempering().swmr().write(root.path(), "swmr.toml");
    let ref_dir = root.path().join("ref");
    std::fs::create_dir(&ref_dir).unwrap();
    reference(&ref_dir, &scene);
    for at in ["block#2", "checkpoint:written#3", "finish:copied"] {
        let what = format!("SWMR, killed at {at}");
        let dir = root.path().join(at.replace([':', '#'], "-"));
        std::fs::create_dir(&dir).unwrap();
        let out = dir.join("out.h5");
        let o = vesica_at(&["run", s(&scene), "-o", s(&out), "-q"], Some(at));
        assert!(killed(&o), "{what}: not killed: {}", text(&o));
        if at != "finish:copied" {
            // HDF5 refuses a normal open: the mark is there.
            assert!(
                vesica::format::swmr::is_marked(&out),
                "{what}: no SWMR mark"
            );
        }
        let o = vesica_at(&["resume", s(&out), "-q"], None);
        assert!(o.status.success(), "{what}: {}", text(&o));
        assert_like_reference(&dir, &ref_dir, &what);
    }
}
