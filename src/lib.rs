//! vesica: low-energy shapes of elastic crystalline vesicles.
//!
//! Where things live, bottom to top (docs/architecture.md; tests/physics/rooms.rs checks
//! that no import runs up): `console` (printing that never panics on a closed pipe),
//! `error`, `os` (atomic replacement, locks, faults, provenance), `rng` (every stream by
//! what it is for), `mesh` (the immutable triangulation), `state` (positions, types,
//! cached normals), `model` (one file per energy term), `sampler` (tempering, population
//! annealing, schedules), `mc` (moves, Metropolis, HMC), `minimize` (the quench),
//! `analysis` (shape measures), `scene` (the TOML schema and its validation), `format`
//! (the HDF5 file: writer, reader, status, checkpoints), `export` (viewer files), `spec`
//! (a scene turned into a typed `RunSpec`), `driver` (a run from its spec: the block loop
//! and its events), `sweep`, `commands` (one per CLI command).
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
