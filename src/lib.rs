//! vesica: low-energy shapes of elastic crystalline vesicles.
//!
//! Where things live (docs/architecture.md): `mesh` (the immutable triangulation),
//! `model` (one file per energy term), `state` (positions, types, cached normals), `mc`
//! (moves, Metropolis, HMC), `sampler` (tempering, population annealing, schedules),
//! `scene` (the TOML schema and its validation), `analysis` (shape measures), `io` (the
//! HDF5 file, checkpoints, exports), `setup` (scene to a run's parts), `driver` (a run as
//! stages), `sweep`, `commands` (one per CLI command), `console` (printing that never
//! panics on a closed pipe).
// First: its `println!`/`eprintln!` (which never panic on a closed pipe) shadow std's
// in every module below.
#[macro_use]
pub mod console;
pub mod analysis;
pub mod commands;
pub mod driver;
pub mod error;
pub mod export;
pub mod format;
pub mod mc;
pub mod mesh;
pub mod minimize;
pub mod model;
pub mod os;
pub mod rng;
pub mod sampler;
pub mod scene;
pub mod spec;
pub mod state;
pub mod sweep;
