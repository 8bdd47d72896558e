//! Samplers over a ladder of chains. `Tempering` runs R chains at R temperature slots
//! and exchanges them between neighbouring slots; the paper's single-chain annealing is
//! the same engine with R = 1 and a cooling schedule. `Population` anneals R replicas at
//! one temperature, reweighting and resampling them at each temperature step.

pub mod plan;
pub mod population;
pub mod schedule;
pub mod tempering;

pub use plan::TemperaturePlan;
pub use population::{
    Population, PopulationOptions, PopulationState, Resampling, StepRecord, CLONE_BASE,
};
pub use schedule::Schedule;
pub use tempering::{EngineState, ExchangeStats, Tempering};

/// What the tempering engine needs of a chain.
pub trait Chain: Send {
    /// Current (running) energy.
    fn energy(&self) -> f64;
    /// N elementary moves at temperature t.
    fn sweep(&mut self, t: f64);
}

/// What population annealing needs of a chain besides `Chain`: a copy of the whole chain
/// (configuration, caches, move bookkeeping) that continues on the given RNG stream
/// instead of the original's.
pub trait Respawn: Sized {
    fn respawn(&self, rng: rand_chacha::ChaCha8Rng) -> Self;
}
