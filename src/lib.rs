//! vesica: low-energy shapes of elastic crystalline vesicles.
//!
//! Where things live: `mesh` (the immutable triangulation), `model` (one file per energy
//! term), `state` (positions, types, cached normals), `mc` (moves and Metropolis),
//! `sampler` (annealing and tempering over a ladder of chains), `io` (the HDF5 file),
//! `scene` (the TOML schema and its validation), `run` (scene to file).
pub mod analysis;
pub mod commands;
pub mod driver;
pub mod error;
pub mod io;
pub mod mc;
pub mod mesh;
pub mod minimize;
pub mod model;
pub mod run;
pub mod sampler;
pub mod scene;
pub mod setup;
pub mod state;
pub mod sweep;
