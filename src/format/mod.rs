//! The vesica file format (layout: docs/format.md): the writer thread and its records
//! (`writer`, with the finish stage that turns a running file into the complete one),
//! the one reader (`reader::VesicaFile`), the run's `Status`, checkpoints, the best
//! configuration and population records (`best`), stored shape analyses (`analysis`),
//! the H5MD view (`h5md`), the XDMF description (`xdmf`), and the recovery of a file
//! killed while open for SWMR writing (`swmr`).
pub mod analysis;
pub mod best;
pub mod checkpoint;
pub mod h5md;
pub mod reader;
pub mod status;
pub mod swmr;
pub mod writer;
pub mod xdmf;

pub use status::Status;

/// The root attribute `format` of every run file.
pub const FORMAT: &str = "vesica";
/// The version of the layout this program writes and reads (root `format_version`).
pub const FORMAT_VERSION: i64 = 1;
