//! Unit tests of the scene as a whole: the stored text, the ladder's forms, defaults.

use std::path::Path;

use super::*;

/// A small valid one-type scene.
pub(super) const SMALL: &str = "[mesh]\np = 3\nq = 1\n[material]\neps = 2.0\nfvk = 2000.0\n";

pub(super) fn ok(text: &str) -> Scene {
    match parse(Path::new("s.toml"), text, &[]) {
        Ok(l) => l.scene,
        Err(e) => panic!("{text}\nshould be valid: {e}"),
    }
}

pub(super) fn err(text: &str) -> String {
    match parse(Path::new("s.toml"), text, &[]) {
        Ok(_) => panic!("{text}\nshould be refused"),
        Err(e) => e.to_string(),
    }
}

/// Resumed runs compare the stored scene text bitwise: text written by earlier versions
/// (taken from their output files) must come back unchanged.
#[test]
fn stored_scenes_of_earlier_versions_round_trip_exactly() {
    for text in [
        include_str!("golden/anneal_quickstart.toml"),
        include_str!("golden/tempering_two_types.toml"),
    ] {
        assert_eq!(ok(text).to_toml(), text);
    }
}

#[test]
fn the_ladder_reads_and_writes_its_three_forms() {
    let t = format!("{SMALL}[sampler]\nkind = \"tempering\"\nreplicas = 3\n");
    let s = ok(&t);
    assert_eq!(s.sampler.ladder, Ladder::Geometric);
    assert!(s.to_toml().contains("ladder = \"geometric\"\n"));
    let s = ok(&format!(
        "{t}ladder = \"adaptive\"\nburnin = 1000\nexchange_every = 10\nsweeps = 2000\n"
    ));
    assert_eq!(s.sampler.ladder, Ladder::Adaptive);
    assert!(s.to_toml().contains("ladder = \"adaptive\"\n"));
    let s = ok(&format!("{t}ladder = [1e-4, 2e-4, 5e-4]\n"));
    assert_eq!(s.sampler.ladder, Ladder::List(vec![1e-4, 2e-4, 5e-4]));
    assert_eq!(ok(&s.to_toml()), s);
    // Integers are temperatures too.
    let s = ok(&format!("{t}ladder = [1, 2, 3]\n"));
    assert_eq!(s.sampler.ladder, Ladder::List(vec![1.0, 2.0, 3.0]));
}

#[test]
fn an_unknown_ladder_names_the_key_and_the_choices() {
    for bad in ["\"linear\"", "3", "true"] {
        let e = err(&format!("{SMALL}[sampler]\nladder = {bad}\n"));
        assert!(e.contains("`sampler.ladder`"), "{e}");
        assert!(
            e.contains("\"geometric\", \"adaptive\" or a list of temperatures"),
            "{e}"
        );
    }
    let e = err(&format!("{SMALL}[sampler]\nladder = [1e-3, \"x\"]\n"));
    assert!(e.contains("`sampler.ladder[1]`"), "{e}");
}

/// Each default is its own: frame and checkpoint periods do not share one.
#[test]
fn defaults_are_filled_in_and_independent() {
    let s = ok(SMALL);
    assert_eq!(s.seed, 1);
    assert_eq!(s.output.sample_every, 100);
    assert_eq!(s.output.frame_every, 1000);
    assert_eq!(s.output.checkpoint_every, 1000);
    assert_eq!(s.sampler.sweeps, 20000);
    assert_eq!(s.sampler.step, 0.05);
    assert_eq!(s.energy.theta_c_deg, 14.0);
    assert_eq!(s.energy, EnergySpec::default());
    assert_eq!(s.sampler, SamplerSpec::default());
    assert_eq!(s.output, OutputSpec::default());
    let s = ok(&format!("{SMALL}[output]\nframe_every = 7\n"));
    assert_eq!((s.output.frame_every, s.output.checkpoint_every), (7, 1000));
}

#[test]
fn overrides_apply_before_validation() {
    let p = Path::new("s.toml");
    let s = parse(p, SMALL, &["mesh.p=5".into(), "sampler.quench=true".into()]).unwrap();
    assert_eq!((s.scene.mesh.p, s.scene.sampler.quench), (5, true));
    let e = parse(p, SMALL, &["mesh.p=300".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`mesh.p + mesh.q`: 301 is out of range"), "{e}");
    let long = format!("mesh.p.{}=1", "k".repeat(1000));
    let e = parse(p, SMALL, &[long]).unwrap_err().to_string();
    assert!(e.len() < 400, "{e}");
}
