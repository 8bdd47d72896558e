//! The scene's tables as serde structs (unknown keys are errors). What each key means,
//! its default and its range: docs/scene.md.

use serde::{Deserialize, Serialize};

use super::defaults::*;
use crate::sampler::schedule::ScheduleKind;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub mesh: MeshSpec,
    pub material: MaterialSpec,
    #[serde(default)]
    pub energy: EnergySpec,
    #[serde(default)]
    pub sampler: SamplerSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// Start from the final state of an earlier run instead of the sphere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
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
    Anneal,
    Tempering,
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

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SamplerSpec {
    #[serde(default = "default_sampler_kind")]
    pub kind: SamplerKind,
    #[serde(default = "default_sweeps")]
    pub sweeps: u64,
    #[serde(default = "default_step")]
    pub step: f64,
    #[serde(default)]
    pub quench: bool,
    /// Quench: stop once the largest per-vertex force |dE/dx_i| is at most this.
    #[serde(default = "default_quench_tolerance")]
    pub quench_tolerance: f64,
    /// Quench: FIRE steps allowed per configuration.
    #[serde(default = "default_quench_max_iterations")]
    pub quench_max_iterations: u64,
    #[serde(default = "default_tempering_replicas")]
    pub replicas: usize,
    #[serde(default = "default_t_min")]
    pub t_min: f64,
    #[serde(default = "default_t_max")]
    pub t_max: f64,
    #[serde(default = "default_exchange_every")]
    pub exchange_every: u64,
    #[serde(default = "default_ladder")]
    pub ladder: Ladder,
    /// Tempering: sweeps of burn-in, during which an adaptive ladder moves (then freezes).
    #[serde(default)]
    pub burnin: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ScheduleSpec>,
}

impl Default for SamplerSpec {
    fn default() -> Self {
        toml::from_str("").expect("sampler defaults")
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
