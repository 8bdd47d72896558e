//! `[sampler.population]`, `[sampler.hmc]` and `[sampler.step_adapt]`.

use super::{Check, Checked};
use crate::scene::message::Num;
use crate::scene::{HmcSpec, PopulationSpec, StepAdaptSpec, MAX_HMC_STEPS};

pub(super) fn population(c: &Check, p: &PopulationSpec) -> Checked {
    if !(p.ess_fraction > 0.0 && p.ess_fraction <= 1.0) {
        return c.out_of_range(
            "sampler.population.ess_fraction",
            Num(p.ess_fraction),
            "must be in (0, 1]",
        );
    }
    c.at_least_one("sampler.population.every", p.every)
}

pub(super) fn hmc(c: &Check, h: &HmcSpec, burnin: u64) -> Checked {
    c.at_least_one("sampler.hmc.every", h.every)?;
    if !(1..=MAX_HMC_STEPS).contains(&h.steps) {
        return c.out_of_range(
            "sampler.hmc.steps",
            h.steps,
            &format!("must be between 1 and {MAX_HMC_STEPS}"),
        );
    }
    c.positive("sampler.hmc.dt", h.dt)?;
    if !(h.target_acceptance > 0.0 && h.target_acceptance < 1.0) {
        return c.out_of_range(
            "sampler.hmc.target_acceptance",
            Num(h.target_acceptance),
            "must be in (0, 1)",
        );
    }
    // dt is adapted from the trajectories of the burn-in: without one, `adapt` would do
    // nothing, silently.
    if h.adapt && burnin < h.every {
        return Err(c.fail(
            "sampler.hmc.adapt",
            format!(
                "adapts dt during the burn-in, but sampler.burnin = {burnin} has no trajectory \
                 (one every {} sweeps): set sampler.burnin >= {} or adapt = false",
                h.every, h.every
            ),
        ));
    }
    Ok(())
}

pub(super) fn step_adapt(c: &Check, a: &StepAdaptSpec) -> Checked {
    if !(a.target > 0.0 && a.target < 1.0) {
        return c.out_of_range(
            "sampler.step_adapt.target",
            Num(a.target),
            "must be in (0, 1)",
        );
    }
    c.at_least_one("sampler.step_adapt.every", a.every)
}
