//! The records the driver hands to the writer, and what is known before the first sweep.

use std::sync::Arc;

use crate::mesh::Mesh;
use crate::model::Energies;
use crate::sampler::ExchangeStats;

/// Everything known before the first sweep.
#[derive(Debug, Clone)]
pub struct RunInfo {
    pub seed: u64,
    pub scene_toml: String,
    pub mesh: Arc<Mesh>,
    pub slots: usize,
    pub terms: Vec<&'static str>,
    pub gamma: f64,
    pub young_modulus: f64,
    pub bending_rigidity: f64,
    pub type_names: Vec<String>,
    pub type_eps: Vec<f64>,
    pub type_kappa: Vec<f64>,
    pub type_count: Vec<i64>,
    pub line_tension: f64,
    pub bend: String,
    pub theta_c_deg: f64,
    pub pressure: f64,
    pub sampler: String,
    pub tempering: bool,
    /// The chains make HMC trajectories (`/samples/acceptance/hmc`).
    pub hmc: bool,
    /// The displacement step adapts by stages (`/samples/step_size`).
    pub step_adapt: bool,
}

impl RunInfo {
    pub fn typed(&self) -> bool {
        self.type_names.len() > 1
    }
}

/// One row of /samples: a value per slot of every series.
pub struct Sample {
    pub step: u64,
    pub temperature: Vec<f64>,
    pub energies: Vec<Energies>,
    pub acceptance_displacement: Vec<f64>,
    pub acceptance_swap: Vec<f64>,
    /// HMC trajectories accepted per slot since the last sample (empty without HMC).
    pub acceptance_hmc: Vec<f64>,
    /// Each slot's displacement step zeta (empty unless it adapts by stages).
    pub step_size: Vec<f64>,
    pub drift: Vec<f64>,
    pub replica: Vec<i32>,
}

/// One row of /frames: the configuration of every slot. Not one
/// [`crate::format::reader::Configuration`] per slot: the driver copies the chains straight
/// into the (R, N, 3) and (R, N) layout of the datasets, and the writer thread pushes
/// each as one row, with no second copy.
pub struct Frame {
    pub step: u64,
    /// (R, N, 3) flattened.
    pub positions: Vec<f64>,
    /// (R, N) flattened.
    pub types: Vec<u8>,
}

/// The records written once at the end. The configurations are flat in the layout of
/// /final/positions and /final/types, for the reason given at [`Frame`].
pub struct Final {
    pub step: u64,
    /// (R, N, 3) flattened.
    pub positions: Vec<f64>,
    /// (R, N) flattened.
    pub types: Vec<u8>,
    pub temperature: Vec<f64>,
    pub energies: Vec<Energies>,
    pub replica: Vec<i32>,
    pub exchange: Option<ExchangeStats>,
    pub exchange_every: u64,
    /// The base temperature of each slot at the end (adaptive ladders move in burn-in).
    pub ladder: Vec<f64>,
    /// Per slot, when the scene asked for a final quench.
    pub quench: Option<Vec<crate::minimize::QuenchReport>>,
    pub wall_seconds: f64,
    pub threads: usize,
    /// `/best`: the lowest-energy configuration of the target slots (and its quench).
    pub best: Option<crate::format::best::BestRecord>,
    /// `/population`: population annealing's steps, weights and families.
    pub population: Option<crate::format::best::PopulationRecord>,
}
