//! Files: the HDF5 output (writer thread and reader) and checkpoints. Layout:
//! docs/format.md.
pub mod analysis;
pub mod atomic;
pub mod best;
pub mod checkpoint;
pub mod export;
pub mod fault;
pub mod finish;
pub mod h5;
pub mod h5md;
pub mod input;
pub mod lock;
pub mod provenance;
pub mod reader;
pub mod swmr;
pub mod writer;
pub mod xdmf;
