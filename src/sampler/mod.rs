//! Samplers over a ladder of chains. `Tempering` runs R chains at R temperature slots
//! and exchanges them between neighbouring slots; the paper's single-chain annealing is
//! the same engine with R = 1 and a cooling schedule.

pub mod plan;
pub mod schedule;
pub mod tempering;

pub use plan::TemperaturePlan;
pub use schedule::Schedule;
pub use tempering::{EngineState, ExchangeStats, Tempering};

/// What the tempering engine needs of a chain.
pub trait Chain: Send {
    /// Current (running) energy.
    fn energy(&self) -> f64;
    /// N elementary moves at temperature t.
    fn sweep(&mut self, t: f64);
}
