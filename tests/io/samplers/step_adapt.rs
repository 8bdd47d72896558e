//! `[sampler.step_adapt]`: the step is frozen within a stage and steered between stages
//! towards the target acceptance; without the table the paper's fixed step stays.

use super::*;

/// One type at a constant temperature, starting from a step far too large (acceptance
/// a few per cent): 30 stages of 20 sweeps.
fn scene(adapt: bool) -> Scene {
    let s = Scene::new()
        .seed(4)
        .mesh(4, 2)
        .material(2.0, 200.0)
        .set("sampler.kind", "anneal")
        .sweeps(600)
        .step(0.5)
        .set("sampler.schedule.kind", "constant")
        .set("sampler.schedule.t_start", 1e-4)
        .sample_every(10);
    if adapt {
        s.set("sampler.step_adapt.target", 0.3)
            .set("sampler.step_adapt.every", 20)
    } else {
        s
    }
}

fn read(f: &hdf5::File, name: &str) -> Vec<f64> {
    f.dataset(name).unwrap().read_raw::<f64>().unwrap()
}

#[test]
fn the_step_is_frozen_within_a_stage_and_steered_to_the_target() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let fixed = run_scene(dir.path(), "fixed.toml", &scene(false), "fixed.h5");
    let adapted = run_scene(dir.path(), "adapted.toml", &scene(true), "adapted.h5");

    let f = hdf5::File::open(&fixed).unwrap();
    assert!(
        !f.link_exists("samples/step_size"),
        "a fixed step is not recorded"
    );
    let acc = read(&f, "samples/acceptance/displacement");
    let late: f64 = acc[acc.len() - 10..].iter().sum::<f64>() / 10.0;
    assert!(
        late < 0.1,
        "the fixed step 0.5 is too large: acceptance {late}"
    );

    let f = hdf5::File::open(&adapted).unwrap();
    let steps = f
        .dataset("samples/step")
        .unwrap()
        .read_raw::<i64>()
        .unwrap();
    let zeta = read(&f, "samples/step_size");
    let acc = read(&f, "samples/acceptance/displacement");
    assert_eq!(zeta.len(), steps.len());
    assert_eq!(zeta[0], 0.5, "the first sample has the scene's step");
    for (k, (&sweep, &z)) in steps.iter().zip(&zeta).enumerate().skip(1) {
        // Samples every 10 sweeps, stages of 20: the sample in a stage's middle has the
        // step of the stage's start.
        if sweep % 20 != 0 {
            assert_eq!(
                z,
                zeta[k - 1],
                "step changed inside a stage at sweep {sweep}"
            );
        }
        // Each stage change is a factor in [1/2, 2].
        let r = z / zeta[k - 1];
        assert!((0.5..=2.0).contains(&r), "factor {r} at sweep {sweep}");
    }
    assert!(zeta[steps.len() / 2] < 0.25, "the step came down: {zeta:?}");
    let late: f64 = acc[acc.len() - 20..].iter().sum::<f64>() / 20.0;
    assert!(
        (0.24..=0.36).contains(&late),
        "acceptance over the last 10 stages {late}, target 0.3"
    );
    // The stored scene keeps the table (so resume and sweeps read it back).
    let stored = crate::common::attr_text(&f, "scene");
    assert!(stored.contains("step_adapt"), "{stored}");
}
