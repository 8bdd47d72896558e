//! The library's physics and engine tests in one binary (one link instead of ten):
//! no test here starts a vesica process. Run one module with
//! `cargo test --release --test physics hmc::`.
#[path = "../common/mod.rs"]
mod common;

mod adaptive_ladder;
mod colour;
mod equipartition;
mod extremes;
mod gradient_paths;
mod hmc;
mod mesh;
mod model;
mod orders;
mod population_exact;
mod quench;
mod rooms;
mod schedule;
mod support;
mod tempering_exact;
