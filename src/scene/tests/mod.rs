//! Unit tests of the scene: the stored text, the ladder's forms, defaults (here);
//! composition with `base = "PATH"` (compose.rs); the sampler keys (samplers.rs).

use std::path::Path;

use super::*;

mod compose;
mod samplers;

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
        include_str!("../golden/anneal_quickstart.toml"),
        include_str!("../golden/tempering_two_types.toml"),
    ] {
        let stored = parse_stored(Path::new("OUT.h5:/scene"), text)
            .unwrap()
            .scene;
        assert_eq!(stored.to_toml(), text);
        // Both were random-order runs, the default when they were written.
        assert_eq!(stored.sampler.order, crate::mc::SweepOrder::Random);
    }
}

/// New scenes sweep sequentially unless they say otherwise; the stored text names the
/// order whenever it is not random, and reads back as the same run.
#[test]
fn new_scenes_default_to_the_sequential_order_and_store_it() {
    use crate::mc::SweepOrder;
    let s = ok(SMALL);
    assert_eq!(s.sampler.order, SweepOrder::Sequential);
    let text = s.to_toml();
    assert!(text.contains("order = \"sequential\"\n"), "{text}");
    let back = parse_stored(Path::new("OUT.h5:/scene"), &text)
        .unwrap()
        .scene;
    assert_eq!(back, s);
    for (name, order) in [
        ("random", SweepOrder::Random),
        ("blocked", SweepOrder::Blocked),
    ] {
        let s = ok(&format!("{SMALL}[sampler]\norder = \"{name}\"\n"));
        assert_eq!(s.sampler.order, order);
        let back = parse_stored(Path::new("OUT.h5:/scene"), &s.to_toml())
            .unwrap()
            .scene;
        assert_eq!(back, s);
    }
    // Random is left out of the stored text, as in every file before the key existed.
    assert!(!ok(&format!("{SMALL}[sampler]\norder = \"random\"\n"))
        .to_toml()
        .contains("order"));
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

/// Seeds cover the whole u64 range, as integers below 2^63 and quoted strings above,
/// by --seed/--set and in the file alike; the stored text reads back.
#[test]
fn seeds_cover_the_whole_u64_range() {
    let p = Path::new("s.toml");
    for seed in [0u64, 7, i64::MAX as u64, 1 << 63, u64::MAX] {
        let s = parse(p, SMALL, &[format!("seed={seed}")]).unwrap().scene;
        assert_eq!(s.seed, seed);
        let text = s.to_toml();
        assert_eq!(ok(&text).seed, seed, "{text}");
        if seed <= i64::MAX as u64 {
            assert!(text.starts_with(&format!("seed = {seed}\n")), "{text}");
        } else {
            assert!(text.starts_with(&format!("seed = \"{seed}\"\n")), "{text}");
        }
    }
    assert_eq!(
        ok(&format!("seed = \"18446744073709551615\"\n{SMALL}")).seed,
        u64::MAX
    );
    for bad in [
        "-1",
        "\"18446744073709551616\"",
        "\"+5\"",
        "\" 5\"",
        "\"0x10\"",
        "1.5",
    ] {
        let e = err(&format!("seed = {bad}\n{SMALL}"));
        assert!(e.contains("`seed`"), "{bad}: {e}");
    }
}

/// A signed zero is read as zero (kappa = -0.0 once gave gamma = -inf).
#[test]
fn negative_zeros_are_read_as_zeros() {
    let s = ok(
        "[mesh]\np = 3\nq = 1\n[material]\neps = 2.0\nkappa = -0.0\n[energy]\npressure = -0.0\n",
    );
    assert_eq!(s.material.kappa.map(f64::to_bits), Some(0.0f64.to_bits()));
    assert_eq!(s.energy.pressure.to_bits(), 0.0f64.to_bits());
    assert!(!s.to_toml().contains("-0"));
    let s = parse(
        Path::new("s.toml"),
        SMALL,
        &["material.line_tension=-0.0".into()],
    );
    assert_eq!(s.unwrap().scene.material.line_tension.to_bits(), 0);
}

/// The geometric ladder: the formula of earlier versions bit for bit where t_max / t_min
/// is finite, and finite up to t_max where it overflows.
#[test]
fn the_geometric_ladder_is_finite_at_every_slot() {
    let t = format!("{SMALL}[sampler]\nkind = \"tempering\"\nreplicas = 8\n");
    let s = ok(&format!("{t}t_min = 7.7e-4\nt_max = 1e-3\n")).sampler;
    let old: Vec<f64> = (0..8)
        .map(|i| 7.7e-4 * (1e-3f64 / 7.7e-4).powf(i as f64 / 7.0))
        .collect();
    assert_eq!(s.base_ladder(), old);
    let s = ok(&format!("{t}t_min = 1e-3\nt_max = 1e308\n")).sampler;
    let l = s.base_ladder();
    assert_eq!(l[0], 1e-3);
    assert!(l.iter().all(|x| x.is_finite() && *x > 0.0), "{l:?}");
    assert!(l.windows(2).all(|w| w[0] < w[1]), "{l:?}");
    assert!((l[7] / 1e308 - 1.0).abs() < 1e-12, "{}", l[7]);
    let s = ok(&format!(
        "{t}t_min = 5e-324\nt_max = 1.7976931348623157e308\n"
    ))
    .sampler;
    assert!(s.base_ladder().iter().all(|x| x.is_finite() && *x > 0.0));
}

#[test]
fn numbers_in_messages_are_compact() {
    let e = err("[mesh]\np = 3\nq = 1\n[material]\neps = 2.0\nkappa = -1e300\n");
    assert!(
        e.contains("`material.kappa`: -1e300 is out of range"),
        "{e}"
    );
    let e = err(&format!(
        "{SMALL}[sampler]\nkind = \"tempering\"\nt_min = 1e300\nt_max = 1e200\n"
    ));
    assert!(
        e.contains("1e300 is out of range: must be <= t_max = 1e200"),
        "{e}"
    );
}

/// Every shipped scene reads, and its stored text reads back as the same scene and the
/// same text (what resume and sweep skip detection compare).
#[test]
fn shipped_scenes_read_and_their_stored_text_is_a_fixed_point() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("runs");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        // a sweep file, or a method meant as a base (no [mesh]: runs/ground_state.toml,
        // run under a shell by tests/cli/ground_states.rs)
        if path.extension().is_none_or(|x| x != "toml")
            || text.contains("[grid]")
            || !text.lines().any(|l| l.trim() == "[mesh]")
        {
            continue;
        }
        let s = load(&path, &[]).unwrap_or_else(|e| panic!("{e}")).scene;
        let stored = s.to_toml();
        let again = parse(Path::new("stored"), &stored, &[]).unwrap().scene;
        assert_eq!(again, s, "{}", path.display());
        assert_eq!(again.to_toml(), stored, "{}", path.display());
        n += 1;
    }
    assert!(n >= 5, "only {n} scenes in runs/");
}

/// New scenes quench by L-BFGS and store it with its energy tolerance; scenes stored
/// before the key existed read back as FIRE (the quench they ran), with no energy rule.
#[test]
fn new_scenes_quench_by_lbfgs_and_old_ones_by_fire() {
    use crate::minimize::QuenchMethod;
    let s = ok(SMALL);
    assert_eq!(s.sampler.quench_method, QuenchMethod::Lbfgs);
    assert_eq!(s.sampler.quench_energy_tolerance, Some(1e-12));
    let text = s.to_toml();
    assert!(text.contains("quench_method = \"lbfgs\"\n"), "{text}");
    let back = parse_stored(Path::new("OUT.h5:/scene"), &text)
        .unwrap()
        .scene;
    assert_eq!(back, s);
    // A stored scene without the key: FIRE, no tolerance, and the same text back.
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("quench_method") && !l.starts_with("quench_energy_tolerance"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(old.len() < text.len());
    let back = parse_stored(Path::new("OUT.h5:/scene"), &old)
        .unwrap()
        .scene;
    assert_eq!(back.sampler.quench_method, QuenchMethod::Fire);
    assert_eq!(back.sampler.quench_energy_tolerance, None);
    assert_eq!(back.to_toml(), old);
    let fire = ok(&format!("{SMALL}[sampler]\nquench_method = \"fire\"\n"));
    assert_eq!(fire.sampler.quench_energy_tolerance, None);
    assert!(!fire.to_toml().contains("quench_method") && !fire.to_toml().contains("quench_energy"));
}
