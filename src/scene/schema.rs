//! The scene's tables as serde structs (unknown keys are errors). What each key means,
//! its default and its range: docs/scene.md.

use serde::{Deserialize, Serialize};

use super::defaults::*;
use super::forms::{opt_table, opt_tables, table};
pub use crate::mc::SweepOrder;
pub use crate::minimize::QuenchMethod;
use crate::sampler::schedule::ScheduleKind;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Any u64; from 2^63 on written as a quoted string (see `forms::seed`).
    #[serde(default = "default_seed", with = "super::forms::seed")]
    pub seed: u64,
    #[serde(deserialize_with = "table")]
    pub mesh: MeshSpec,
    #[serde(deserialize_with = "table")]
    pub material: MaterialSpec,
    #[serde(default, deserialize_with = "table")]
    pub energy: EnergySpec,
    #[serde(default, deserialize_with = "table")]
    pub sampler: SamplerSpec,
    #[serde(default, deserialize_with = "table")]
    pub output: OutputSpec,
    /// Start from the final state of an earlier run instead of the sphere.
    #[serde(
        default,
        deserialize_with = "opt_table",
        skip_serializing_if = "Option::is_none"
    )]
    pub initial: Option<InitialSpec>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// A complete vesica output file (path relative to the working directory).
    pub from: String,
    /// Which temperature slot of its /final state (0: the coldest).
    #[serde(default)]
    pub slot: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub p: u32,
    pub q: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fvk: Option<f64>,
    #[serde(default)]
    pub line_tension: f64,
    #[serde(
        default,
        deserialize_with = "opt_tables",
        skip_serializing_if = "Option::is_none"
    )]
    pub types: Option<Vec<TypeSpec>>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TypeSpec {
    pub name: String,
    pub eps: f64,
    pub kappa: f64,
    pub fraction: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum BendKind {
    #[serde(rename = "seung-nelson")]
    SeungNelson,
    #[serde(rename = "critical")]
    Critical,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnergySpec {
    #[serde(default = "default_bend")]
    pub bend: BendKind,
    #[serde(default = "default_theta_c_deg")]
    pub theta_c_deg: f64,
    #[serde(default)]
    pub pressure: f64,
}

impl Default for EnergySpec {
    fn default() -> Self {
        EnergySpec {
            bend: default_bend(),
            theta_c_deg: default_theta_c_deg(),
            pressure: 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// R independent anneals (restarts) along `[sampler.schedule]`.
    Anneal,
    /// R chains on a temperature ladder exchanging configurations.
    Tempering,
    /// R replicas annealed together, reweighted and resampled (Machta 2010).
    Population,
}

/// `ladder = "geometric"` (between t_min and t_max), `"adaptive"` (starts geometric,
/// moves during burn-in), or an explicit increasing list of temperatures. Written back
/// in the same form (see `forms.rs`).
#[derive(Debug, Clone, PartialEq)]
pub enum Ladder {
    Geometric,
    Adaptive,
    List(Vec<f64>),
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSpec {
    pub kind: ScheduleKind,
    #[serde(default = "default_schedule_t_start")]
    pub t_start: f64,
    #[serde(default)]
    pub t_end: f64,
    #[serde(default = "default_power_exponent")]
    pub exponent: f64,
}

/// How population annealing draws the next population from the weights.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    /// One uniform draw, R evenly spaced points on the cumulative weights.
    Systematic,
    /// Each replica gets round(R w_i) copies (the population then fixed back to R).
    Nearest,
}

/// `[sampler.population]`: only with `kind = "population"` (filled with its defaults
/// when that kind has no table, so the stored scene states them).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PopulationSpec {
    /// Resample when the effective sample size falls below this fraction of R; (0, 1].
    #[serde(default = "default_ess_fraction")]
    pub ess_fraction: f64,
    #[serde(default = "default_resampling")]
    pub resampling: Resampling,
    /// Sweeps per temperature step (T held at the schedule's value at the step's first
    /// sweep); >= 1.
    #[serde(default = "default_population_every")]
    pub every: u64,
}

impl Default for PopulationSpec {
    fn default() -> Self {
        PopulationSpec {
            ess_fraction: default_ess_fraction(),
            resampling: default_resampling(),
            every: default_population_every(),
        }
    }
}

/// `[sampler.hmc]`: hybrid Monte Carlo trajectories of all vertices, with any kind.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HmcSpec {
    /// One trajectory after every `every` sweeps of local moves; >= 1 (no default).
    pub every: u64,
    /// Leapfrog steps per trajectory; 1..=100000.
    #[serde(default = "default_hmc_steps")]
    pub steps: u64,
    /// Leapfrog time step (the starting one when adapted); > 0.
    #[serde(default = "default_hmc_dt")]
    pub dt: f64,
    /// The acceptance `adapt` steers dt towards; in (0, 1).
    #[serde(default = "default_hmc_target_acceptance")]
    pub target_acceptance: f64,
    /// Adapt dt during `sampler.burnin` sweeps, then freeze it.
    #[serde(default = "default_hmc_adapt")]
    pub adapt: bool,
}

/// `[sampler.step_adapt]`: the anneal's displacement step zeta adapted once per stage of
/// `every` sweeps towards an acceptance `target`, frozen within a stage (so each stage is
/// an exact Metropolis chain with a fixed proposal). Absent: the paper's fixed zeta.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StepAdaptSpec {
    /// The displacement acceptance each stage's step is steered towards; in (0, 1).
    #[serde(default = "default_step_target")]
    pub target: f64,
    /// Sweeps per stage; >= 1.
    #[serde(default = "default_step_every")]
    pub every: u64,
}

/// The scene value a parameter ladder varies across the slots.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum LadderKey {
    #[serde(rename = "material.line_tension")]
    LineTension,
    #[serde(rename = "energy.theta_c_deg")]
    ThetaC,
}

impl LadderKey {
    /// The key as a scene writes it.
    pub fn name(self) -> &'static str {
        match self {
            LadderKey::LineTension => "material.line_tension",
            LadderKey::ThetaC => "energy.theta_c_deg",
        }
    }

    /// The scene's own value of the key (what slot 0 carries).
    pub fn scene_value(self, scene: &Scene) -> f64 {
        match self {
            LadderKey::LineTension => scene.material.line_tension,
            LadderKey::ThetaC => scene.energy.theta_c_deg,
        }
    }

    /// `scene` with the key set to `value`: the Hamiltonian of a slot carrying `value`.
    pub fn set(self, scene: &mut Scene, value: f64) {
        match self {
            LadderKey::LineTension => scene.material.line_tension = value,
            LadderKey::ThetaC => scene.energy.theta_c_deg = value,
        }
    }
}

/// `[sampler.parameter_ladder]`: only with `kind = "tempering"`; slot s runs the scene's
/// Hamiltonian with `key` set to `values[s]` (`values[0]` is the scene's own value).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParameterLadderSpec {
    pub key: LadderKey,
    pub values: Vec<f64>,
}

/// `[sampler]`. Read through `SamplerInput` so that the default of `replicas`, which
/// depends on the kind, is resolved when the scene is read and stored with it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(from = "SamplerInput")]
pub struct SamplerSpec {
    pub kind: SamplerKind,
    pub sweeps: u64,
    pub step: f64,
    pub quench: bool,
    /// Quench: stop once the largest per-vertex force |dE/dx_i| is at most this.
    pub quench_tolerance: f64,
    /// Quench: a safety cap per configuration (FIRE steps, or L-BFGS gradient evaluations).
    pub quench_max_iterations: u64,
    /// Quench: the minimiser. Written into the resolved scene only when not FIRE, so that
    /// scenes stored before the key existed (FIRE then) resolve to the same text.
    #[serde(skip_serializing_if = "QuenchMethod::is_fire")]
    pub quench_method: QuenchMethod,
    /// Quench (L-BFGS): also at a minimum once the energy fell by at most this fraction
    /// over the last iterations. Stored only when the method is L-BFGS.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quench_energy_tolerance: Option<f64>,
    /// Quench (L-BFGS, critical-angle bending): the smoothing widths of the stages
    /// (default `minimize::SMOOTHING`); stored only when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quench_smoothing: Option<Vec<f64>>,
    /// Quench (L-BFGS, critical-angle bending): gradient evaluations per stage but the last
    /// (default `minimize::STAGE_EVALUATIONS`); stored only when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quench_stage_evaluations: Option<u64>,
    /// Anneal: independent restarts; tempering: slots; population: population size.
    pub replicas: usize,
    pub t_min: f64,
    pub t_max: f64,
    pub exchange_every: u64,
    pub ladder: Ladder,
    /// Sweeps of burn-in, during which an adaptive ladder and the HMC step move (then
    /// freeze).
    pub burnin: u64,
    /// Which vertex each displacement attempt of a sweep moves (`mc::SweepOrder`).
    /// Written into the resolved scene only when not the default, so that scenes without
    /// it resolve to the same text as before the key existed.
    #[serde(skip_serializing_if = "SweepOrder::is_random")]
    pub order: SweepOrder,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ScheduleSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub population: Option<PopulationSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hmc: Option<HmcSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parameter_ladder: Option<ParameterLadderSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_adapt: Option<StepAdaptSpec>,
}

impl Default for SamplerSpec {
    fn default() -> Self {
        toml::from_str("").expect("sampler defaults")
    }
}

/// Most replicas (restarts, slots or population) a scene may ask for.
pub const MAX_REPLICAS: usize = 4096;

/// Most leapfrog steps in one HMC trajectory.
pub const MAX_HMC_STEPS: u64 = 100_000;

impl SamplerSpec {
    /// Tempering: each slot's base temperature, before any schedule scales the ladder:
    /// the scene's list, or geometric between t_min and t_max (computed in logarithms
    /// where t_max / t_min overflows, and never above t_max).
    pub fn base_ladder(&self) -> Vec<f64> {
        let r = self.replicas;
        let (lo, hi) = (self.t_min, self.t_max);
        match &self.ladder {
            Ladder::List(l) => l.clone(),
            Ladder::Geometric | Ladder::Adaptive => (0..r)
                .map(|i| {
                    if r == 1 {
                        return lo;
                    }
                    let x = i as f64 / (r - 1) as f64;
                    let ratio = hi / lo;
                    if ratio.is_finite() {
                        lo * ratio.powf(x)
                    } else if i == 0 {
                        lo
                    } else {
                        (lo.ln() + (hi.ln() - lo.ln()) * x).exp().min(hi)
                    }
                })
                .collect(),
        }
    }

    /// The cooling schedule of anneal and population (the scene's, or linear 1e-3 -> 0);
    /// for tempering the optional scaling of the ladder.
    pub fn schedule_or_default(&self) -> ScheduleSpec {
        self.schedule.clone().unwrap_or_else(default_schedule)
    }
}

/// `[sampler]` as written, before the kind-dependent defaults are resolved.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SamplerInput {
    #[serde(default = "default_sampler_kind")]
    kind: SamplerKind,
    #[serde(default = "default_sweeps")]
    sweeps: u64,
    #[serde(default = "default_step")]
    step: f64,
    #[serde(default)]
    quench: bool,
    #[serde(default = "default_quench_tolerance")]
    quench_tolerance: f64,
    #[serde(default = "default_quench_max_iterations")]
    quench_max_iterations: u64,
    #[serde(default)]
    quench_method: QuenchMethod,
    #[serde(default)]
    quench_energy_tolerance: Option<f64>,
    #[serde(default)]
    quench_smoothing: Option<Vec<f64>>,
    #[serde(default)]
    quench_stage_evaluations: Option<u64>,
    #[serde(default)]
    replicas: Option<usize>,
    #[serde(default = "default_t_min")]
    t_min: f64,
    #[serde(default = "default_t_max")]
    t_max: f64,
    #[serde(default = "default_exchange_every")]
    exchange_every: u64,
    #[serde(default = "default_ladder")]
    ladder: Ladder,
    #[serde(default)]
    burnin: u64,
    #[serde(default = "default_sweep_order")]
    order: SweepOrder,
    #[serde(default, deserialize_with = "opt_table")]
    schedule: Option<ScheduleSpec>,
    #[serde(default, deserialize_with = "opt_table")]
    population: Option<PopulationSpec>,
    #[serde(default, deserialize_with = "opt_table")]
    hmc: Option<HmcSpec>,
    #[serde(default, deserialize_with = "opt_table")]
    parameter_ladder: Option<ParameterLadderSpec>,
    #[serde(default, deserialize_with = "opt_table")]
    step_adapt: Option<StepAdaptSpec>,
}

impl From<SamplerInput> for SamplerSpec {
    fn from(i: SamplerInput) -> SamplerSpec {
        let replicas = i
            .replicas
            .unwrap_or_else(|| match (&i.parameter_ladder, i.kind) {
                (Some(pl), _) => pl.values.len(),
                (None, SamplerKind::Anneal) => default_anneal_replicas(),
                (None, SamplerKind::Tempering) => default_tempering_replicas(),
                (None, SamplerKind::Population) => default_population_replicas(),
            });
        let population = match (i.population, i.kind) {
            (None, SamplerKind::Population) => Some(PopulationSpec::default()),
            (p, _) => p,
        };
        SamplerSpec {
            kind: i.kind,
            sweeps: i.sweeps,
            step: i.step,
            quench: i.quench,
            quench_tolerance: i.quench_tolerance,
            quench_max_iterations: i.quench_max_iterations,
            quench_method: i.quench_method,
            // Filled in for L-BFGS so that the stored scene says it; FIRE has no such rule.
            quench_energy_tolerance: match i.quench_method {
                QuenchMethod::Lbfgs => Some(
                    i.quench_energy_tolerance
                        .unwrap_or_else(default_quench_energy_tolerance),
                ),
                QuenchMethod::Fire => i.quench_energy_tolerance,
            },
            quench_smoothing: i.quench_smoothing,
            quench_stage_evaluations: i.quench_stage_evaluations,
            replicas,
            t_min: i.t_min,
            t_max: i.t_max,
            exchange_every: i.exchange_every,
            ladder: i.ladder,
            burnin: i.burnin,
            order: i.order,
            schedule: i.schedule,
            population,
            hmc: i.hmc,
            parameter_ladder: i.parameter_ladder,
            step_adapt: i.step_adapt,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    #[serde(default = "default_sample_every")]
    pub sample_every: u64,
    #[serde(default = "default_frame_every")]
    pub frame_every: u64,
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: u64,
    /// Also checkpoint whenever this many wall-clock seconds have passed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_seconds: Option<f64>,
    /// Write the file in HDF5 single-writer/multiple-reader mode (for watching a run).
    #[serde(default)]
    pub swmr: bool,
    /// Checkpoint path (default: the output path with `.checkpoint` appended).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<String>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        toml::from_str("").expect("output defaults")
    }
}
