//! `[sampler]` and `[sampler.schedule]`: the method, its length and step, the number of
//! replicas, burn-in, the quench and the cooling schedule. The tempering ladders are in
//! `ladders.rs`, the population and HMC tables in `methods.rs`.

use super::{ladders, methods, Check, Checked};
use crate::sampler::schedule::ScheduleKind;
use crate::scene::message::Num;
use crate::scene::{Ladder, SamplerKind, Scene, ScheduleSpec, MAX_REPLICAS};

pub(super) fn check(c: &Check, scene: &Scene) -> Checked {
    let s = &scene.sampler;
    c.at_least_one("sampler.sweeps", s.sweeps)?;
    c.positive("sampler.step", s.step)?;
    if s.step > 1.0 {
        return c.out_of_range(
            "sampler.step",
            Num(s.step),
            "must be <= 1 (the rest length)",
        );
    }
    // A parameter ladder sets the replicas from its values: an empty one is its own
    // mistake, not a replica count of 0.
    if let Some(pl) = s.parameter_ladder.as_ref().filter(|p| p.values.len() < 2) {
        return Err(c.fail(
            "sampler.parameter_ladder.values",
            format!(
                "has {} value(s): a ladder needs at least 2",
                pl.values.len()
            ),
        ));
    }
    if !(1..=MAX_REPLICAS).contains(&s.replicas) {
        return c.out_of_range(
            "sampler.replicas",
            s.replicas,
            &format!("must be between 1 and {MAX_REPLICAS}"),
        );
    }
    // Keys the current method does not use are still numbers the file states.
    c.finite("sampler.t_min", s.t_min)?;
    c.finite("sampler.t_max", s.t_max)?;
    if let Ladder::List(l) = &s.ladder {
        for (i, &t) in l.iter().enumerate() {
            c.finite(&format!("sampler.ladder[{i}]"), t)?;
        }
    }
    if let Some(sc) = &s.schedule {
        schedule(c, sc)?;
    }
    if s.burnin > s.sweeps {
        return c.out_of_range(
            "sampler.burnin",
            s.burnin,
            &format!("must be <= sweeps = {}", s.sweeps),
        );
    }
    for (table, given) in [
        (
            "sampler.population",
            s.population.is_some() && s.kind != SamplerKind::Population,
        ),
        (
            "sampler.parameter_ladder",
            s.parameter_ladder.is_some() && s.kind != SamplerKind::Tempering,
        ),
        (
            "sampler.step_adapt",
            s.step_adapt.is_some() && s.kind != SamplerKind::Anneal,
        ),
    ] {
        if given {
            let needs = match table {
                "sampler.population" => "population",
                "sampler.step_adapt" => "anneal",
                _ => "tempering",
            };
            return Err(c.fail(
                table,
                format!(
                    "only allowed with sampler.kind = \"{needs}\" (here {:?})",
                    kind_name(s.kind)
                ),
            ));
        }
    }
    match s.kind {
        SamplerKind::Anneal => {}
        SamplerKind::Tempering => ladders::tempering(c, scene)?,
        SamplerKind::Population => {
            if let Some(p) = &s.population {
                methods::population(c, p)?;
            }
        }
    }
    if let Some(h) = &s.hmc {
        methods::hmc(c, h, s.burnin)?;
    }
    if let Some(a) = &s.step_adapt {
        methods::step_adapt(c, a)?;
    }
    c.positive("sampler.quench_tolerance", s.quench_tolerance)?;
    c.at_least_one("sampler.quench_max_iterations", s.quench_max_iterations)?;
    if let Some(w) = &s.quench_smoothing {
        let key = "sampler.quench_smoothing";
        if w.is_empty() || w.len() > 20 {
            return c.out_of_range(key, format!("a list of {}", w.len()), "1 to 20 widths");
        }
        for (k, &x) in w.iter().enumerate() {
            if !(x > 0.0 && x <= 1.0) {
                return c.out_of_range(&format!("{key}[{k}]"), Num(x), "widths in (0, 1]");
            }
            if k > 0 && x >= w[k - 1] {
                return c.out_of_range(
                    &format!("{key}[{k}]"),
                    Num(x),
                    "each width below the one before",
                );
            }
        }
    }
    if let Some(n) = s.quench_stage_evaluations {
        c.at_least_one("sampler.quench_stage_evaluations", n)?;
    }
    let smoothing_keys = [
        ("sampler.quench_smoothing", s.quench_smoothing.is_some()),
        (
            "sampler.quench_stage_evaluations",
            s.quench_stage_evaluations.is_some(),
        ),
    ];
    for (key, given) in smoothing_keys {
        if given && s.quench_method == crate::minimize::QuenchMethod::Fire {
            return Err(c.fail(
                key,
                "is read by the L-BFGS quench only (sampler.quench_method = \"lbfgs\")",
            ));
        }
        if given && scene.energy.bend != crate::scene::BendKind::Critical {
            return Err(c.fail(key, "is read only for critical-angle bending (energy.bend = \"critical\"): a smooth energy is quenched in one stage"));
        }
    }
    if let Some(t) = s.quench_energy_tolerance {
        let key = "sampler.quench_energy_tolerance";
        c.non_negative(key, t)?;
        if t >= 1.0 {
            return c.out_of_range(key, t, "at least 0 and below 1");
        }
    }
    Ok(())
}

fn kind_name(k: SamplerKind) -> &'static str {
    match k {
        SamplerKind::Anneal => "anneal",
        SamplerKind::Tempering => "tempering",
        SamplerKind::Population => "population",
    }
}

fn schedule(c: &Check, sc: &ScheduleSpec) -> Checked {
    c.non_negative("sampler.schedule.t_start", sc.t_start)?;
    c.non_negative("sampler.schedule.t_end", sc.t_end)?;
    if sc.kind == ScheduleKind::Exponential {
        for (key, v) in [
            ("sampler.schedule.t_start", sc.t_start),
            ("sampler.schedule.t_end", sc.t_end),
        ] {
            #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN fails too
            if !(v > 0.0) {
                return c.out_of_range(
                    key,
                    Num(v),
                    "an exponential schedule needs t_start > 0 and t_end > 0",
                );
            }
        }
        // T(n) = t_start (t_end / t_start)^x: the ratio itself must be a normal number.
        let ratio = sc.t_end / sc.t_start;
        if !(ratio.is_normal()) {
            return c.out_of_range(
                "sampler.schedule.t_end",
                Num(sc.t_end),
                &format!(
                    "an exponential schedule needs t_end / t_start (here {}) finite and normal",
                    Num(ratio)
                ),
            );
        }
    }
    c.positive("sampler.schedule.exponent", sc.exponent)
}
