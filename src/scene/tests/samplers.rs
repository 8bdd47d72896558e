//! Unit tests of the ground-state sampler keys: replicas per kind, [sampler.population],
//! [sampler.hmc], [sampler.parameter_ladder].

use super::{err, ok, SMALL};
use crate::scene::*;

const TWO_TYPES: &str = "[mesh]\np = 3\nq = 1\n[material]\nline_tension = 0.5\n\
    [[material.types]]\nname = \"a\"\neps = 2.0\nkappa = 0.2\nfraction = 0.8\n\
    [[material.types]]\nname = \"b\"\neps = 2.0\nkappa = 0.02\nfraction = 0.2\n";

const CRITICAL: &str = "[mesh]\np = 3\nq = 1\n[material]\neps = 2.0\nfvk = 500.0\n\
    [energy]\nbend = \"critical\"\ntheta_c_deg = 4.0\n";

fn with(base: &str, sampler: &str) -> String {
    format!("{base}[sampler]\n{sampler}\n")
}

#[test]
fn replicas_default_per_kind_and_are_stored() {
    for (kind, r) in [("anneal", 1), ("tempering", 8), ("population", 32)] {
        let s = ok(&with(SMALL, &format!("kind = \"{kind}\"")));
        assert_eq!(s.sampler.replicas, r, "{kind}");
        assert!(s.to_toml().contains(&format!("replicas = {r}\n")), "{kind}");
        assert_eq!(ok(&s.to_toml()), s);
    }
    let s = ok(&with(SMALL, "kind = \"anneal\"\nreplicas = 6"));
    assert_eq!(s.sampler.replicas, 6);
    assert_eq!(SamplerSpec::default().replicas, 1);
}

#[test]
fn replicas_are_bounded() {
    for bad in ["0", "4097", "9223372036854775807"] {
        let e = err(&with(SMALL, &format!("replicas = {bad}")));
        assert!(e.contains("`sampler.replicas`"), "{e}");
        assert!(e.contains("between 1 and 4096"), "{e}");
    }
    ok(&with(SMALL, "kind = \"population\"\nreplicas = 4096"));
}

#[test]
fn population_defaults_are_filled_in_and_checked() {
    let s = ok(&with(SMALL, "kind = \"population\""));
    let p = s.sampler.population.clone().expect("filled in");
    assert_eq!(p, PopulationSpec::default());
    assert_eq!(
        (p.ess_fraction, p.resampling, p.every),
        (0.5, Resampling::Systematic, 10)
    );
    let text = s.to_toml();
    assert!(
        text.contains(
            "[sampler.population]\ness_fraction = 0.5\nresampling = \"systematic\"\nevery = 10\n"
        ),
        "{text}"
    );
    assert_eq!(s.sampler.schedule_or_default().t_start, 1e-3);
    assert_eq!(s.sampler.schedule_or_default().t_end, 0.0);
    let s = ok(&with(
        SMALL,
        "kind = \"population\"\n[sampler.population]\nresampling = \"nearest\"\ness_fraction = 1.0\nevery = 1",
    ));
    let p = s.sampler.population.unwrap();
    assert_eq!(
        (p.ess_fraction, p.resampling, p.every),
        (1.0, Resampling::Nearest, 1)
    );
    for (t, key) in [
        ("ess_fraction = 0.0", "sampler.population.ess_fraction"),
        ("ess_fraction = 1.5", "sampler.population.ess_fraction"),
        ("ess_fraction = nan", "sampler.population.ess_fraction"),
        ("every = 0", "sampler.population.every"),
        (
            "resampling = \"multinomial\"",
            "sampler.population.resampling",
        ),
        ("ess = 0.5", "sampler.population.ess"),
    ] {
        let e = err(&with(
            SMALL,
            &format!("kind = \"population\"\n[sampler.population]\n{t}"),
        ));
        assert!(e.contains(&format!("`{key}`")), "{t}: {e}");
    }
    for kind in ["anneal", "tempering"] {
        let e = err(&with(
            SMALL,
            &format!("kind = \"{kind}\"\n[sampler.population]\nevery = 3"),
        ));
        assert!(
            e.contains("`sampler.population`: only allowed with sampler.kind = \"population\""),
            "{e}"
        );
    }
}

#[test]
fn hmc_is_optional_with_every_kind_and_checked() {
    assert_eq!(ok(SMALL).sampler.hmc, None);
    for kind in ["anneal", "tempering", "population"] {
        let s = ok(&with(
            SMALL,
            &format!("kind = \"{kind}\"\nburnin = 100\n[sampler.hmc]\nevery = 5"),
        ));
        let h = s.sampler.hmc.clone().unwrap();
        assert_eq!(
            (h.every, h.steps, h.dt, h.target_acceptance, h.adapt),
            (5, 100, 0.05, 0.7, true)
        );
        assert_eq!(ok(&s.to_toml()), s);
    }
    let hmc = |t: &str| {
        with(
            SMALL,
            &format!("burnin = 100\n[sampler.hmc]\nevery = 5\n{t}"),
        )
    };
    ok(&hmc(
        "steps = 100000\ndt = 1e-3\ntarget_acceptance = 0.99\nadapt = false",
    ));
    for (t, key) in [
        ("steps = 0", "sampler.hmc.steps"),
        ("steps = 100001", "sampler.hmc.steps"),
        ("dt = 0.0", "sampler.hmc.dt"),
        ("dt = inf", "sampler.hmc.dt"),
        ("dt = -0.1", "sampler.hmc.dt"),
        ("target_acceptance = 1.0", "sampler.hmc.target_acceptance"),
        ("target_acceptance = 0.0", "sampler.hmc.target_acceptance"),
        ("adapt = 1", "sampler.hmc.adapt"),
        ("leapfrog = 3", "sampler.hmc.leapfrog"),
    ] {
        let e = err(&hmc(t));
        assert!(e.contains(&format!("`{key}`")), "{t}: {e}");
    }
    let e = err(&with(SMALL, "[sampler.hmc]\nsteps = 10"));
    assert!(e.contains("`sampler.hmc`: missing field `every`"), "{e}");
    let e = err(&with(SMALL, "[sampler.hmc]\nevery = 0\nadapt = false"));
    assert!(e.contains("`sampler.hmc.every`"), "{e}");
    // Adapting needs a burn-in with at least one trajectory; without adapting it does not.
    let e = err(&with(SMALL, "burnin = 4\n[sampler.hmc]\nevery = 5"));
    assert!(
        e.contains("`sampler.hmc.adapt`") && e.contains("burnin >= 5"),
        "{e}"
    );
    ok(&with(SMALL, "[sampler.hmc]\nevery = 5\nadapt = false"));
}

#[test]
fn a_line_tension_ladder() {
    let t = "kind = \"tempering\"\n[sampler.parameter_ladder]\nkey = \"material.line_tension\"";
    let s = ok(&with(
        TWO_TYPES,
        &format!("{t}\nvalues = [0.5, 0.3, 0.0, 1.0]"),
    ));
    let pl = s.sampler.parameter_ladder.clone().unwrap();
    assert_eq!(pl.key, LadderKey::LineTension);
    assert_eq!(pl.values, vec![0.5, 0.3, 0.0, 1.0]);
    assert_eq!(pl.key.scene_value(&s), 0.5);
    let mut slot2 = s.clone();
    pl.key.set(&mut slot2, pl.values[2]);
    assert_eq!(slot2.material.line_tension, 0.0);
    assert_eq!(LadderKey::LineTension.scene_value(&slot2), 0.0);
    // replicas defaults to the number of values, and is stored.
    assert_eq!(s.sampler.replicas, 4);
    assert!(s.to_toml().contains("replicas = 4\n"));
    assert!(s.to_toml().contains("key = \"material.line_tension\"\n"));
    assert_eq!(ok(&s.to_toml()), s);
    let e = err(&with(
        TWO_TYPES,
        &format!("replicas = 3\n{t}\nvalues = [0.5, 0.3, 0.0, 1.0]"),
    ));
    assert!(
        e.contains("`sampler.replicas`") && e.contains("the 4 values"),
        "{e}"
    );
    for (values, key, says) in [
        (
            "[0.3, 0.5]",
            "sampler.parameter_ladder.values[0]",
            "material.line_tension = 0.5",
        ),
        ("[0.5]", "sampler.parameter_ladder.values", "at least 2"),
        ("[0.5, -1.0]", "sampler.parameter_ladder.values[1]", ">= 0"),
        ("[0.5, inf]", "sampler.parameter_ladder.values[1]", "finite"),
        (
            "[0.5, 0.2, 0.5]",
            "sampler.parameter_ladder.values[2]",
            "values[0] is the same",
        ),
        ("[0.5, nan]", "sampler.parameter_ladder.values[1]", "finite"),
    ] {
        let e = err(&with(TWO_TYPES, &format!("{t}\nvalues = {values}")));
        assert!(
            e.contains(&format!("`{key}`")) && e.contains(says),
            "{values}: {e}"
        );
    }
    // One type: no unlike edges to put a tension on.
    let e = err(&with(SMALL, &format!("{t}\nvalues = [0.0, 0.5]")));
    assert!(
        e.contains("`sampler.parameter_ladder.key`") && e.contains("two or more"),
        "{e}"
    );
}

#[test]
fn a_critical_angle_ladder() {
    let t = "kind = \"tempering\"\n[sampler.parameter_ladder]\nkey = \"energy.theta_c_deg\"";
    let s = ok(&with(CRITICAL, &format!("{t}\nvalues = [4.0, 6.0, 10.0]")));
    assert_eq!(
        s.sampler.parameter_ladder.as_ref().unwrap().key,
        LadderKey::ThetaC
    );
    assert_eq!(s.sampler.replicas, 3);
    let mut slot1 = s.clone();
    LadderKey::ThetaC.set(&mut slot1, 6.0);
    assert_eq!((slot1.energy.theta_c_deg, s.energy.theta_c_deg), (6.0, 4.0));
    assert_eq!(LadderKey::ThetaC.name(), "energy.theta_c_deg");
    for (values, key) in [
        ("[4.0, 0.0]", "sampler.parameter_ladder.values[1]"),
        ("[4.0, 181.0]", "sampler.parameter_ladder.values[1]"),
        ("[14.0, 4.0]", "sampler.parameter_ladder.values[0]"),
    ] {
        let e = err(&with(CRITICAL, &format!("{t}\nvalues = {values}")));
        assert!(e.contains(&format!("`{key}`")), "{values}: {e}");
    }
    // Seung-Nelson bending has no critical angle to vary.
    let e = err(&with(SMALL, &format!("{t}\nvalues = [14.0, 10.0]")));
    assert!(
        e.contains("`sampler.parameter_ladder.key`") && e.contains("critical"),
        "{e}"
    );
    let e = err(&with(
        CRITICAL,
        "kind = \"tempering\"\nladder = \"adaptive\"\nburnin = 1000\nexchange_every = 1\n\
         replicas = 2\nsweeps = 2000\n[sampler.parameter_ladder]\nkey = \"energy.theta_c_deg\"\n\
         values = [4.0, 5.0]",
    ));
    assert!(e.contains("`sampler.ladder`"), "{e}");
    let e = err(&with(
        CRITICAL,
        "[sampler.parameter_ladder]\nkey = \"energy.pressure\"\nvalues = [0.0, 1.0]",
    ));
    assert!(e.contains("`sampler.parameter_ladder.key`"), "{e}");
    let e = err(&with(CRITICAL, "kind = \"anneal\"\n[sampler.parameter_ladder]\nkey = \"energy.theta_c_deg\"\nvalues = [4.0, 5.0]"));
    assert!(
        e.contains("`sampler.parameter_ladder`: only allowed with sampler.kind = \"tempering\""),
        "{e}"
    );
}
