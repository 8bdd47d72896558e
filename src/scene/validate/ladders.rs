//! Tempering: the temperature ladder (named or listed, finite at every slot, also once
//! a schedule scales it) and the parameter ladder.

use super::{Check, Checked};
use crate::scene::message::Num;
use crate::scene::{BendKind, Ladder, LadderKey, ParameterLadderSpec, SamplerSpec, Scene};

pub(super) fn tempering(c: &Check, scene: &Scene) -> Checked {
    let s = &scene.sampler;
    c.at_least_one("sampler.exchange_every", s.exchange_every)?;
    match &s.ladder {
        Ladder::Geometric | Ladder::Adaptive => named(c, s)?,
        Ladder::List(l) => listed(c, s, l)?,
    }
    scaled(c, s)?;
    if let Some(pl) = &s.parameter_ladder {
        parameter(c, scene, pl)?;
    }
    Ok(())
}

fn named(c: &Check, s: &SamplerSpec) -> Checked {
    c.positive("sampler.t_min", s.t_min)?;
    c.positive("sampler.t_max", s.t_max)?;
    if s.t_min > s.t_max {
        return c.out_of_range(
            "sampler.t_min",
            Num(s.t_min),
            &format!("must be <= t_max = {}", Num(s.t_max)),
        );
    }
    if s.ladder == Ladder::Adaptive {
        // The combination first: no burn-in makes it valid.
        if s.parameter_ladder.is_some() {
            return Err(c.fail(
                "sampler.ladder",
                "\"adaptive\" moves the temperatures to even out exchanges: not with a \
                 parameter ladder (use \"geometric\" or a list)",
            ));
        }
        let rounds = s.exchange_every.saturating_mul(100);
        if s.burnin < rounds {
            return c.out_of_range(
                "sampler.burnin",
                s.burnin,
                &format!(
                    "an adaptive ladder needs a burn-in of at least 100 exchange rounds ({rounds} sweeps)"
                ),
            );
        }
    }
    for (i, t) in s.base_ladder().into_iter().enumerate() {
        if !(t > 0.0 && t.is_finite()) {
            return c.out_of_range(
                "sampler.t_max",
                Num(s.t_max),
                &format!("the geometric ladder's slot {i} would be at T = {}", Num(t)),
            );
        }
    }
    Ok(())
}

fn listed(c: &Check, s: &SamplerSpec, l: &[f64]) -> Checked {
    if l.len() != s.replicas {
        return c.out_of_range(
            "sampler.ladder",
            l.len(),
            &format!(
                "the list needs one temperature per replica ({})",
                s.replicas
            ),
        );
    }
    for (i, &t) in l.iter().enumerate() {
        c.positive(&format!("sampler.ladder[{i}]"), t)?;
        if i > 0 && t <= l[i - 1] {
            return c.out_of_range(
                &format!("sampler.ladder[{i}]"),
                Num(t),
                "the list must increase strictly",
            );
        }
    }
    Ok(())
}

/// A schedule scales the ladder by T(n) / t_start: t_start must be > 0 (else the
/// schedule would be ignored) and the hottest slot stay finite at the schedule's peak.
fn scaled(c: &Check, s: &SamplerSpec) -> Checked {
    let Some(sc) = &s.schedule else {
        return Ok(());
    };
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN fails too
    if !(sc.t_start > 0.0) {
        return c.out_of_range(
            "sampler.schedule.t_start",
            Num(sc.t_start),
            "a tempering schedule scales the ladder by T(n) / t_start: needs t_start > 0",
        );
    }
    // Every kind of schedule stays between t_start and t_end.
    let peak = sc.t_start.max(sc.t_end) / sc.t_start;
    let top = s.base_ladder().into_iter().fold(0.0, f64::max) * peak;
    if !top.is_finite() {
        return c.out_of_range(
            "sampler.schedule.t_end",
            Num(sc.t_end),
            &format!(
                "scaling the ladder by up to t_end / t_start = {} puts its top slot at T = {}",
                Num(peak),
                Num(top)
            ),
        );
    }
    Ok(())
}

fn parameter(c: &Check, scene: &Scene, pl: &ParameterLadderSpec) -> Checked {
    let s = &scene.sampler;
    let key = pl.key.name();
    match pl.key {
        LadderKey::ThetaC if scene.energy.bend != BendKind::Critical => {
            return Err(c.fail(
                "sampler.parameter_ladder.key",
                format!("\"{key}\" needs energy.bend = \"critical\""),
            ));
        }
        LadderKey::LineTension if scene.n_types() < 2 => {
            return Err(c.fail(
                "sampler.parameter_ladder.key",
                format!("\"{key}\" needs two or more [[material.types]] (no unlike edges)"),
            ));
        }
        _ => {}
    }
    let v = &pl.values;
    if v.len() < 2 {
        return Err(c.fail(
            "sampler.parameter_ladder.values",
            format!("has {} value(s): a ladder needs at least 2", v.len()),
        ));
    }
    if v.len() != s.replicas {
        return c.out_of_range(
            "sampler.replicas",
            s.replicas,
            &format!(
                "a parameter ladder has one slot per value: must equal the {} values",
                v.len()
            ),
        );
    }
    for (i, &x) in v.iter().enumerate() {
        let k = format!("sampler.parameter_ladder.values[{i}]");
        match pl.key {
            LadderKey::LineTension => c.non_negative(&k, x)?,
            LadderKey::ThetaC => {
                if !(x > 0.0 && x <= 180.0) {
                    return c.out_of_range(&k, Num(x), "must be in (0, 180] degrees");
                }
            }
        }
        if let Some(j) = v[..i].iter().position(|&y| y == x) {
            return c.out_of_range(
                &k,
                Num(x),
                &format!("the values must be distinct (values[{j}] is the same)"),
            );
        }
    }
    let own = pl.key.scene_value(scene);
    if v[0] != own {
        return Err(c.fail(
            "sampler.parameter_ladder.values[0]",
            format!(
                "{} must equal the scene's {key} = {} (slot 0 carries the scene's own Hamiltonian)",
                Num(v[0]),
                Num(own)
            ),
        ));
    }
    Ok(())
}
