//! Files: the HDF5 output (writer thread and reader) and checkpoints. Layout:
//! docs/format.md.
pub mod checkpoint;
pub mod export;
pub mod h5;
pub mod h5md;
pub mod reader;
pub mod writer;
pub mod xdmf;
