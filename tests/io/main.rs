//! Runs and their files, in one test binary (one link instead of nine): resume and
//! faults (interrupts, full disks, stale temporaries, locks), long runs, the samplers
//! end to end, the H5MD view, export, live reading, sweeps and analysis. Run one module
//! with `cargo test --release --test io faults::`.
//!
//! Children are started through `common::command`, which keeps them from inheriting the
//! HDF5 files this process has open (see there): modules that once ran in processes of
//! their own share one now.

#[path = "../common/mod.rs"]
mod common;

mod analysis;
mod checkpoints;
mod export;
mod faults;
mod finish;
mod h5md;
mod kill_anywhere;
mod live;
mod live_readers;
mod longrun;
mod resume;
mod samplers;
mod sweep;
