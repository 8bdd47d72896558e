//! The HDF5 writer: it owns the file on its own thread and takes records through a
//! channel, so the samplers never wait on disk. The layout is documented in
//! docs/format.md.
//!
//! Failures. The first failure (disk full, permission, a directory in the way, ...) is
//! kept in a slot the driver polls after each block ([`Writer::failure`]), as one line
//! naming the file, the cause and the last good checkpoint; [`Writer::sync`] and
//! [`Writer::checkpoint_sync`] wait until everything sent so far is on disk, for the
//! first records (sweep 0). After a failure nothing more is written to the output.
//!
//! A full disk never leaves an unreadable file: before each record the writer reserves
//! (fallocate, FALLOC_FL_KEEP_SIZE) the most disk HDF5 can use for it and for the
//! records not yet flushed, so a full disk is found before a write that could leave the
//! file half-updated; the file is then flushed (into space already reserved) and closed
//! normally, as its last consistent state, with status "running" and the last
//! checkpoint intact for `vesica resume`. The final records are reserved whole before
//! the first of them is written. If an HDF5 write fails anyway (a file system without
//! fallocate, an I/O error), the file descriptor is frozen read-only at once, so that
//! HDF5 cannot write half its metadata cache on close: the file stays as it was at its
//! last flush, like after a kill.
//!
//! One job per file: `records` (what the driver sends), this module (the thread and its
//! queue), `layout` (the header and the growing series), `finalize` (the final records),
//! `space` (disk reservation and the frozen descriptor).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crossbeam_channel::{bounded, Sender};

use crate::format::checkpoint::Checkpoint;
use crate::os::fault::{self, human_bytes};

mod finalize;
pub mod finish;
mod layout;
mod records;
mod space;

pub use finalize::{write_final_records, FinalLayout};
use layout::{h5_fail, h5_fail_msg, write_header, FileState};
pub use records::{Final, Frame, RunInfo, Sample};
pub use space::default_reserve;
use space::{header_bytes, Space, FLUSH_SLACK};

/// The staging name of a new output until its header is on disk: `OUT.h5.creating`.
pub fn creating_path(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".creating");
    PathBuf::from(s)
}

enum Record {
    Sample(Sample),
    Frame(Frame),
    /// Flush the file, then write the checkpoint (so it never claims unflushed rows).
    Checkpoint(Box<Checkpoint>, PathBuf),
    /// Mark the file interrupted (a checkpoint was written before).
    Interrupted,
    /// Mark the file failed, with the reason (the run stops with exit 1).
    Failed(String),
    /// Flush, then answer: everything sent before is on disk, or has failed.
    Sync(Sender<()>),
}

/// The first failure, shared by the writer thread and the driver.
#[derive(Default)]
struct Shared {
    failure: Mutex<Option<String>>,
    /// The last checkpoint that reached the disk: (path, sweeps done).
    last_checkpoint: Mutex<Option<(PathBuf, u64)>>,
}

pub struct Writer {
    tx: Option<Sender<Record>>,
    handle: Option<JoinHandle<()>>,
    shared: Arc<Shared>,
    /// Made by `create` (not reopened by `append`).
    created: bool,
    /// The shapes of the final records.
    layout: FinalLayout,
    pub path: PathBuf,
}

impl Writer {
    /// Creates the file (header, mesh, empty series) before returning, so that a bad
    /// path or a full disk fails at once (and leaves no file); later records are
    /// written on the writer thread. Never replaces an existing file.
    /// With `swmr`, the file uses the HDF5 1.10 format and single-writer/multiple-reader
    /// mode, so h5py can read it while it grows (`h5py.File(path, "r", swmr=True)`).
    pub fn create(path: &Path, info: &RunInfo, swmr: bool) -> hdf5::Result<Writer> {
        Self::create_reserving(path, info, swmr, default_reserve(info))
    }

    /// [`Writer::create`] keeping `reserve` bytes of disk reserved ahead of the file's
    /// end (besides what each record needs); `create` uses [`default_reserve`]. A small
    /// reserve makes a full disk show sooner (tests use 0).
    pub fn create_reserving(
        path: &Path,
        info: &RunInfo,
        swmr: bool,
        reserve: u64,
    ) -> hdf5::Result<Writer> {
        let window = reserve;
        let start = header_bytes(info);
        if let Some(free) = fault::free_bytes(path) {
            if free < start + FLUSH_SLACK + window {
                return Err(hdf5::Error::from(format!(
                    "{}: disk full: creating the output needs {}, {} free",
                    path.display(),
                    human_bytes(start + FLUSH_SLACK + window),
                    human_bytes(free)
                )));
            }
        }
        // Made under a staging name and linked into place once its header and series
        // are on disk: a kill at any instant of the creation leaves no output, never an
        // unreadable one (the staging file is the next run's to remove).
        let staging = creating_path(path);
        let _ = std::fs::remove_file(&staging);
        let file = if swmr {
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .create_excl(&staging)
        } else {
            hdf5::File::create_excl(&staging)
        }
        .map_err(|e| h5_fail(path, "cannot create the output", &e))?;
        fault::kill_point("create:opened");
        let made = (|| -> Result<FileState, String> {
            let mut space = Space::open(&staging, window)?.named(path);
            space.ensure(start, "creating the output")?;
            write_header(&file, info).map_err(|e| h5_fail_msg(path, "writing the header", &e))?;
            fault::kill_point("create:header");
            let mut state = FileState::new(file, path, info, None, swmr, space)
                .map_err(|e| h5_fail_msg(path, "creating the series", &e))?;
            state
                .flush()
                .map_err(|_| format!("{}: flushing the new output failed", path.display()))?;
            fault::kill_point("create:flushed");
            // OUT.psf and OUT.slot<K>.h5md (MDAnalysis), pointing at OUT.h5 by name.
            crate::format::h5md::write_companions(path, &info.mesh, info.slots)?;
            // A hard link never replaces: an output that appeared meanwhile stays.
            std::fs::hard_link(&staging, path).map_err(|e| {
                format!(
                    "{}: cannot create the output: {}",
                    path.display(),
                    crate::os::fault::describe_io(&e)
                )
            })?;
            let _ = std::fs::remove_file(&staging);
            Ok(state)
        })();
        match made {
            Ok(state) => Ok(Self::spawn(state, path, true, info)),
            Err(m) => {
                // Created here a moment ago: leave nothing behind.
                let _ = std::fs::remove_file(&staging);
                Err(hdf5::Error::from(m))
            }
        }
    }

    /// Reopens a run's file to continue it, cutting /samples and /frames back to the
    /// rows a checkpoint accounts for. Checks the disk space first: a full disk is
    /// refused before the file is touched.
    pub fn append(
        path: &Path,
        info: &RunInfo,
        samples: usize,
        frames: usize,
        swmr: bool,
    ) -> hdf5::Result<Writer> {
        let window = default_reserve(info);
        let mut space = Space::open(path, window).map_err(hdf5::Error::from)?;
        space
            .ensure(FLUSH_SLACK, "reopening the output")
            .map_err(hdf5::Error::from)?;
        let file = if swmr {
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .open_rw(path)?
        } else {
            hdf5::File::open_rw(path)?
        };
        for g in ["final", "exchange", "quench"] {
            if file.link_exists(g) {
                file.unlink(g)?;
            }
        }
        crate::format::status::Status::Running.write(&file)?;
        crate::os::provenance::begin(&file, false)?;
        let state = FileState::new(file, path, info, Some((samples, frames)), swmr, space)?;
        // A file made before they existed gets them now (the others the same again).
        crate::format::h5md::write_companions(path, &info.mesh, info.slots)
            .map_err(hdf5::Error::from)?;
        Ok(Self::spawn(state, path, false, info))
    }

    fn spawn(state: FileState, path: &Path, created: bool, info: &RunInfo) -> Writer {
        let (tx, rx) = bounded::<Record>(256);
        let shared = Arc::new(Shared::default());
        let sh = shared.clone();
        let handle = std::thread::Builder::new()
            .name("vesica-hdf5".into())
            .spawn(move || {
                let mut state = state;
                let mut failed = false;
                for rec in rx {
                    if let Record::Sync(reply) = rec {
                        if !failed {
                            if let Err(f) = state.flush() {
                                failed = true;
                                state.fail(f, &sh);
                            }
                        }
                        let _ = reply.send(());
                        continue;
                    }
                    // After a failure keep draining so the samplers never block.
                    if failed {
                        continue;
                    }
                    if let Err(f) = state.write(rec, &sh) {
                        failed = true;
                        state.fail(f, &sh);
                    }
                }
                if !failed {
                    if let Err(f) = state.close() {
                        state.fail(f, &sh);
                    }
                }
            })
            .expect("spawn the HDF5 writer thread");
        Writer {
            tx: Some(tx),
            handle: Some(handle),
            shared,
            created,
            layout: FinalLayout {
                terms: info.terms.clone(),
                slots: info.slots,
                n: info.mesh.n_vertices(),
            },
            path: path.to_path_buf(),
        }
    }

    /// The first failure so far, one line: the file, the cause (disk full, permission
    /// denied, a directory in the way, ...) and the last good checkpoint. Poll it after
    /// each block; once set, nothing more is written and the run should stop (exit 1).
    pub fn failure(&self) -> Option<String> {
        self.shared
            .failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Waits until every record sent so far is written and flushed (or has failed):
    /// Err is the failure, as [`Writer::failure`].
    pub fn sync(&self) -> Result<(), String> {
        let (reply, done) = bounded(1);
        if let Some(tx) = &self.tx {
            if tx.send(Record::Sync(reply)).is_ok() {
                let _ = done.recv();
            }
        }
        match self.failure() {
            Some(f) => Err(f),
            None if self.tx.is_none() => {
                Err(format!("{}: the output is closed", self.path.display()))
            }
            None => Ok(()),
        }
    }

    /// Writes a checkpoint (after flushing the file) and waits until it is on disk: for
    /// the first one, at sweep 0, so a bad checkpoint path or a full disk is reported
    /// before any sampling.
    pub fn checkpoint_sync(&self, cp: Checkpoint, path: PathBuf) -> Result<(), String> {
        self.checkpoint(cp, path);
        self.sync()
    }

    pub fn checkpoint(&self, cp: Checkpoint, path: PathBuf) {
        self.send(Record::Checkpoint(Box::new(cp), path));
    }

    /// Marks the file failed (status "failed", attribute `failure` = `why`) and closes
    /// it: a run that stops on an error of its own (a non-finite energy).
    pub fn fail(mut self, why: &str) {
        self.send(Record::Failed(why.to_string()));
        let _ = self.close();
    }

    /// Marks the file interrupted and closes it.
    pub fn interrupt(mut self) -> hdf5::Result<()> {
        self.send(Record::Interrupted);
        self.close()
    }

    pub fn sample(&self, s: Sample) {
        self.send(Record::Sample(s));
    }

    pub fn frame(&self, f: Frame) {
        self.send(Record::Frame(f));
    }

    /// Closes the running file and finishes it ([`crate::format::writer::finish`]): the final
    /// records, the H5MD view, status "complete" and the .xdmf beside it, all at once.
    /// On Err the file holds the run as at its last flush (status "running") and the
    /// last checkpoint is untouched; the checkpoint is the caller's to remove on Ok.
    pub fn finish(mut self, f: Final) -> hdf5::Result<()> {
        self.close()?;
        crate::os::fault::kill_point("finish:running-closed");
        let last = self
            .shared
            .last_checkpoint
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        crate::format::writer::finish::finish(&self.path, &self.layout, &f, last.as_ref())
            .map_err(hdf5::Error::from)
    }

    /// Closes the file without a final record (status stays "running"). Err is the
    /// first failure, as [`Writer::failure`].
    pub fn close(&mut self) -> hdf5::Result<()> {
        drop(self.tx.take());
        if let Some(h) = self.handle.take() {
            if h.join().is_err() {
                let mut slot = self
                    .shared
                    .failure
                    .lock()
                    .unwrap_or_else(|e| e.into_inner());
                slot.get_or_insert_with(|| {
                    format!("{}: the HDF5 writer thread panicked", self.path.display())
                });
            }
        }
        match self.failure() {
            Some(f) => Err(hdf5::Error::from(f)),
            None => Ok(()),
        }
    }

    /// Closes and deletes a file this writer created (not one reopened by `append`):
    /// for a run that fails before its first checkpoint, which leaves nothing to
    /// resume from. Err if the file could not be removed.
    pub fn discard(mut self) -> std::io::Result<()> {
        let _ = self.close();
        if self.created {
            std::fs::remove_file(&self.path)?;
        }
        Ok(())
    }

    fn send(&self, r: Record) {
        if let Some(tx) = &self.tx {
            // A send fails only if the thread is gone; its error is reported by close().
            let _ = tx.send(r);
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
