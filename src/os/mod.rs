//! Operating-system plumbing, below the file format: the one way a file is replaced
//! (`atomic`), one owner per output (`lock`), naming I/O failures, free space and the
//! test-only kill points (`fault`), bounded reading of a user's input file (`input`),
//! small helpers over the hdf5 crate (`h5`), and which command, host, threads and
//! revision made a file (`provenance`). Nothing here knows a vesica dataset name.
pub mod atomic;
pub mod fault;
pub mod h5;
pub mod input;
pub mod lock;
pub mod provenance;
