//! The value a key takes when a scene leaves it out: one function per key, named for
//! what the value means (so changing one default never changes another key's).

use super::schema::{BendKind, Ladder, Resampling, SamplerKind, ScheduleSpec};
use crate::mc::SweepOrder;
use crate::sampler::schedule::ScheduleKind;

pub(super) fn default_seed() -> u64 {
    1
}

pub(super) fn default_bend() -> BendKind {
    BendKind::SeungNelson
}
pub(super) fn default_theta_c_deg() -> f64 {
    14.0
}

pub(super) fn default_sampler_kind() -> SamplerKind {
    SamplerKind::Anneal
}
/// Sequential: each vertex once per sweep in storage order; it mixes as well per sweep
/// as random choice and costs less, the more so the larger the shell
/// (lab/performance.md). Earlier runs, and their files, were random: `parse_stored`.
pub(super) fn default_sweep_order() -> SweepOrder {
    SweepOrder::Sequential
}
pub(super) fn default_sweeps() -> u64 {
    20000
}
/// zeta, the half-width of a displacement component.
pub(super) fn default_step() -> f64 {
    0.05
}
pub(super) fn default_quench_tolerance() -> f64 {
    1e-6
}
pub(super) fn default_quench_energy_tolerance() -> f64 {
    1e-12
}
pub(super) fn default_quench_max_iterations() -> u64 {
    100_000
}
pub(super) fn default_t_min() -> f64 {
    1e-5
}
pub(super) fn default_t_max() -> f64 {
    1e-2
}
pub(super) fn default_exchange_every() -> u64 {
    10
}
pub(super) fn default_ladder() -> Ladder {
    Ladder::Geometric
}

pub(super) fn default_schedule_t_start() -> f64 {
    1e-3
}
pub(super) fn default_power_exponent() -> f64 {
    2.0
}

pub(super) fn default_sample_every() -> u64 {
    100
}
pub(super) fn default_frame_every() -> u64 {
    1000
}
pub(super) fn default_checkpoint_every() -> u64 {
    1000
}
/// Independent restarts of an anneal.
pub(super) fn default_anneal_replicas() -> usize {
    1
}
/// Temperature slots of a tempering run (without a parameter ladder).
pub(super) fn default_tempering_replicas() -> usize {
    8
}
/// The population of population annealing.
pub(super) fn default_population_replicas() -> usize {
    32
}

/// The cooling of anneal and population annealing without `[sampler.schedule]`.
pub(super) fn default_schedule() -> ScheduleSpec {
    ScheduleSpec {
        kind: ScheduleKind::Linear,
        t_start: default_schedule_t_start(),
        t_end: 0.0,
        exponent: default_power_exponent(),
    }
}

/// Population annealing resamples when ESS < this fraction of R.
pub(super) fn default_ess_fraction() -> f64 {
    0.5
}
pub(super) fn default_resampling() -> Resampling {
    Resampling::Systematic
}
/// Sweeps per temperature step of population annealing.
pub(super) fn default_population_every() -> u64 {
    10
}

pub(super) fn default_hmc_steps() -> u64 {
    100
}
pub(super) fn default_hmc_dt() -> f64 {
    0.05
}
pub(super) fn default_hmc_target_acceptance() -> f64 {
    0.7
}
pub(super) fn default_hmc_adapt() -> bool {
    true
}
/// A random-walk Metropolis acceptance in the usual 0.2-0.5 band, chosen before any
/// measurement (lab/quench.md, "The anneal's tail").
pub(super) fn default_step_target() -> f64 {
    0.3
}
/// 1% of the benchmark's 100 000-sweep anneal: enough moves per stage (1000 N) for an
/// acceptance estimate to 1e-3, many stages per anneal.
pub(super) fn default_step_every() -> u64 {
    1000
}
