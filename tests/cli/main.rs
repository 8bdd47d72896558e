//! The command line as a user meets it, in one test binary (one link instead of seven):
//! commands and their output, the help and signal surface, the bad-input corpus, the
//! SLURM and Python scripts, and the ground-state reference runs. Every test here starts
//! `vesica` (or python3, bash) as a child process. Run one module with
//! `cargo test --release --test cli bad_input::`.
//!
//! Children are started through `common::command`, which keeps them from inheriting the
//! HDF5 files this process has open (see there): modules that once ran in processes of
//! their own share one now.

#[path = "../common/mod.rs"]
mod common;

mod bad_input;
mod cli;
mod cli_surface;
mod ground_states;
mod messages;
mod nothing_lost;
mod python;
mod scripts;
mod slurm;
