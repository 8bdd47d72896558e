//! `[sampler]` and `[sampler.schedule]`: the method, its length and step, the quench,
//! the temperature ladder of tempering and the cooling schedule.

use super::{Check, Checked};
use crate::sampler::schedule::ScheduleKind;
use crate::scene::message::Num;
use crate::scene::{Ladder, SamplerKind, SamplerSpec, Scene, ScheduleSpec};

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
    if let Some(sc) = &s.schedule {
        schedule(c, sc)?;
    }
    match s.kind {
        SamplerKind::Anneal => {}
        SamplerKind::Tempering => tempering(c, s)?,
    }
    if s.burnin > s.sweeps {
        return c.out_of_range(
            "sampler.burnin",
            s.burnin,
            &format!("must be <= sweeps = {}", s.sweeps),
        );
    }
    c.positive("sampler.quench_tolerance", s.quench_tolerance)?;
    c.at_least_one("sampler.quench_max_iterations", s.quench_max_iterations)?;
    Ok(())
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
    }
    c.positive("sampler.schedule.exponent", sc.exponent)
}

fn tempering(c: &Check, s: &SamplerSpec) -> Checked {
    if s.replicas < 1 {
        return c.out_of_range("sampler.replicas", s.replicas, "must be >= 1");
    }
    c.at_least_one("sampler.exchange_every", s.exchange_every)?;
    match &s.ladder {
        Ladder::Geometric | Ladder::Adaptive => {
            c.positive("sampler.t_min", s.t_min)?;
            c.positive("sampler.t_max", s.t_max)?;
            if s.t_min > s.t_max {
                return c.out_of_range(
                    "sampler.t_min",
                    Num(s.t_min),
                    &format!("must be <= t_max = {}", Num(s.t_max)),
                );
            }
            if s.ladder == Ladder::Adaptive && s.burnin < s.exchange_every.saturating_mul(100) {
                return c.out_of_range(
                    "sampler.burnin",
                    s.burnin,
                    &format!(
                        "an adaptive ladder needs a burn-in of at least 100 exchange rounds ({} sweeps)",
                        s.exchange_every.saturating_mul(100)
                    ),
                );
            }
        }
        Ladder::List(l) => {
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
        }
    }
    Ok(())
}
