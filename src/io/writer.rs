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

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{bounded, Sender};

use super::checkpoint::{self, Checkpoint};
use super::fault::{self, describe_h5, describe_io, human_bytes};
use super::h5::{attr, attr_str, attr_vec, write_array, Series};
use crate::mesh::Mesh;
use crate::model::Energies;
use crate::sampler::ExchangeStats;

pub const FORMAT: &str = "vesica";
pub const FORMAT_VERSION: i64 = 1;

/// Everything known before the first sweep.
#[derive(Debug, Clone)]
pub struct RunInfo {
    pub seed: u64,
    pub scene_toml: String,
    pub mesh: Arc<Mesh>,
    pub slots: usize,
    pub terms: Vec<&'static str>,
    pub gamma: f64,
    pub young_modulus: f64,
    pub bending_rigidity: f64,
    pub type_names: Vec<String>,
    pub type_eps: Vec<f64>,
    pub type_kappa: Vec<f64>,
    pub type_count: Vec<i64>,
    pub line_tension: f64,
    pub bend: String,
    pub theta_c_deg: f64,
    pub pressure: f64,
    pub sampler: String,
    pub tempering: bool,
    /// The chains make HMC trajectories (`/samples/acceptance/hmc`).
    pub hmc: bool,
}

impl RunInfo {
    pub fn typed(&self) -> bool {
        self.type_names.len() > 1
    }
}

pub struct Sample {
    pub step: u64,
    pub temperature: Vec<f64>,
    pub energies: Vec<Energies>,
    pub acceptance_displacement: Vec<f64>,
    pub acceptance_swap: Vec<f64>,
    /// HMC trajectories accepted per slot since the last sample (empty without HMC).
    pub acceptance_hmc: Vec<f64>,
    pub drift: Vec<f64>,
    pub replica: Vec<i32>,
}

pub struct Frame {
    pub step: u64,
    /// (R, N, 3) flattened.
    pub positions: Vec<f64>,
    /// (R, N) flattened.
    pub types: Vec<u8>,
}

pub struct Final {
    pub step: u64,
    pub positions: Vec<f64>,
    pub types: Vec<u8>,
    pub temperature: Vec<f64>,
    pub energies: Vec<Energies>,
    pub replica: Vec<i32>,
    pub exchange: Option<ExchangeStats>,
    pub exchange_every: u64,
    /// The base temperature of each slot at the end (adaptive ladders move in burn-in).
    pub ladder: Vec<f64>,
    /// Per slot, when the scene asked for a final quench.
    pub quench: Option<Vec<crate::minimize::QuenchReport>>,
    pub wall_seconds: f64,
    pub threads: usize,
    /// `/best`: the lowest-energy configuration of the target slots (and its quench).
    pub best: Option<super::best::BestRecord>,
    /// `/population`: population annealing's steps, weights and families.
    pub population: Option<super::best::PopulationRecord>,
}

enum Record {
    Sample(Sample),
    Frame(Frame),
    Final(Box<Final>),
    /// Flush the file, then write the checkpoint (so it never claims unflushed rows).
    Checkpoint(Box<Checkpoint>, PathBuf),
    /// Mark the file interrupted (a checkpoint was written before).
    Interrupted,
    /// Flush, then answer: everything sent before is on disk, or has failed.
    Sync(Sender<()>),
}

/// The first failure, shared by the writer thread and the driver.
#[derive(Default)]
struct Shared {
    failure: Mutex<Option<String>>,
}

pub struct Writer {
    tx: Option<Sender<Record>>,
    handle: Option<JoinHandle<()>>,
    shared: Arc<Shared>,
    /// Made by `create` (not reopened by `append`).
    created: bool,
    pub path: PathBuf,
}

/// Disk HDF5 may use for a flush beyond the rows themselves (B-tree nodes, object
/// header continuations, the superblock), and for one record's metadata.
const FLUSH_SLACK: u64 = 256 * 1024;
const RECORD_SLACK: u64 = 16 * 1024;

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
        let file = if swmr {
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .create_excl(path)
        } else {
            hdf5::File::create_excl(path)
        }
        .map_err(|e| h5_fail(path, "cannot create the output", &e))?;
        let made = (|| -> Result<FileState, String> {
            let mut space = Space::open(path, window)?;
            space.ensure(start, "creating the output")?;
            write_header(&file, info).map_err(|e| h5_fail_msg(path, "writing the header", &e))?;
            FileState::new(file, info, None, swmr, space)
                .map_err(|e| h5_fail_msg(path, "creating the series", &e))
        })();
        match made {
            Ok(state) => Ok(Self::spawn(state, path, true)),
            Err(m) => {
                // Created here a moment ago: leave nothing behind.
                let _ = std::fs::remove_file(path);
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
        attr_str(&file, "status", "running")?;
        super::provenance::begin(&file, false)?;
        let state = FileState::new(file, info, Some((samples, frames)), swmr, space)?;
        Ok(Self::spawn(state, path, false))
    }

    fn spawn(state: FileState, path: &Path, created: bool) -> Writer {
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
                    if let Err(f) = state.write(rec) {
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

    /// Writes the final records and closes the file. On Err the file holds the run as
    /// at its last flush (status not "complete") and the last checkpoint is untouched.
    pub fn finish(mut self, f: Final) -> hdf5::Result<()> {
        self.send(Record::Final(Box::new(f)));
        self.close()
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

/// Why a record was not written.
enum Fail {
    /// Nothing of this record reached the HDF5 file (the disk space was refused before,
    /// or the checkpoint file failed after a successful flush): the file can be flushed
    /// and closed normally.
    Clean(String),
    /// An HDF5 call failed: its library state may not match the disk any more.
    Dirty(String),
}

fn h5_fail_msg(path: &Path, what: &str, e: &hdf5::Error) -> String {
    format!("{}: {what}: {}", path.display(), describe_h5(e, path))
}

fn h5_fail(path: &Path, what: &str, e: &hdf5::Error) -> hdf5::Error {
    hdf5::Error::from(h5_fail_msg(path, what, e))
}

/// Disk reserved ahead of the output's end for what HDF5 has still to write.
struct Space {
    /// The output, opened read-write for fallocate and fstat only (never written).
    fd: File,
    path: PathBuf,
    /// The end of the reservation.
    reserved_to: u64,
    /// How much to reserve at a time.
    window: u64,
    /// The most disk that the records since the last flush can still take.
    pending: u64,
}

impl Space {
    fn open(path: &Path, window: u64) -> Result<Space, String> {
        let fd = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| format!("{}: cannot open: {}", path.display(), describe_io(&e)))?;
        Ok(Space {
            fd,
            path: path.to_path_buf(),
            reserved_to: 0,
            window,
            pending: 0,
        })
    }

    /// Makes sure `more` bytes (and all still pending) can be written and flushed; Err
    /// (disk full, one line) before anything is written otherwise.
    fn ensure(&mut self, more: u64, what: &str) -> Result<(), String> {
        let size = self
            .fd
            .metadata()
            .map_err(|e| format!("{}: {}", self.path.display(), describe_io(&e)))?
            .len();
        let need = self.pending + more + FLUSH_SLACK;
        if self.reserved_to < size + need {
            let full = |e: &std::io::Error| {
                let free = fault::free_bytes(&self.path).unwrap_or(0);
                if e.raw_os_error() == Some(libc::ENOSPC) || e.raw_os_error() == Some(libc::EDQUOT)
                {
                    format!(
                        "{}: disk full: {what} needs {}, {} free",
                        self.path.display(),
                        human_bytes(need),
                        human_bytes(free)
                    )
                } else {
                    format!(
                        "{}: cannot reserve disk space: {}",
                        self.path.display(),
                        describe_io(e)
                    )
                }
            };
            let len = need.max(self.window);
            match fault::reserve(&self.fd, &self.path, size, len) {
                Ok(_) => self.reserved_to = size + len,
                Err(_) if len > need => {
                    // Not a whole window: enough for this record will do.
                    fault::reserve(&self.fd, &self.path, size, need).map_err(|e| full(&e))?;
                    self.reserved_to = size + need;
                }
                Err(e) => return Err(full(&e)),
            }
        }
        self.pending += more;
        Ok(())
    }

    fn flushed(&mut self) {
        self.pending = 0;
    }

    /// Gives back what is reserved past the end (after the HDF5 file is closed).
    fn release(&self) {
        let size = self.fd.metadata().map(|m| m.len()).unwrap_or(0);
        fault::unreserve(
            &self.fd,
            self.reserved_to.saturating_sub(size).max(self.window),
        );
    }
}

/// The most disk one frame and one round of samples can take, twice, and a margin:
/// what the writer keeps reserved ahead of the file's end.
pub fn default_reserve(info: &RunInfo) -> u64 {
    let (r, n) = (info.slots as u64, info.mesh.n_vertices() as u64);
    let frame = r * n * 25 + r * n * 25 / 64 + 4096;
    let series = info.terms.len() as u64 + 1 + 5;
    let samples = 64 * (series * r * 8 + 8);
    2 * (frame + samples) + (1 << 20)
}

/// Header attributes and /mesh, with a margin.
fn header_bytes(info: &RunInfo) -> u64 {
    let m = &info.mesh;
    let n = m.n_vertices() as u64;
    (m.triangles.len() as u64) * 12
        + (m.edges.len() as u64) * 8
        + n * 24
        + n * 4
        + info.scene_toml.len() as u64 * 2
        + 64 * 1024
}

struct FileState {
    /// None after the file is closed (and only for a moment while a SWMR file is
    /// reopened for its final records).
    file: Option<hdf5::File>,
    path: PathBuf,
    swmr: bool,
    slots: usize,
    n: usize,
    terms: Vec<&'static str>,
    /// The growing datasets (closed before a SWMR file is reopened).
    rows: Option<Rows>,
    last_flush: Instant,
    space: Space,
    /// The last checkpoint that reached the disk: (path, sweeps done).
    last_checkpoint: Option<(PathBuf, u64)>,
}

struct Rows {
    step: Series,
    temperature: Series,
    energy: Vec<Series>,
    acc_disp: Series,
    acc_swap: Option<Series>,
    acc_hmc: Option<Series>,
    drift: Series,
    replica: Series,
    frame_step: Series,
    frame_positions: Series,
    frame_types: Series,
}

impl Rows {
    fn sample_bytes(&self) -> u64 {
        let mut b = self.step.next_push_bytes()
            + self.temperature.next_push_bytes()
            + self.acc_disp.next_push_bytes()
            + self.drift.next_push_bytes()
            + self.replica.next_push_bytes();
        b += self.energy.iter().map(|s| s.next_push_bytes()).sum::<u64>();
        b += self.acc_swap.as_ref().map_or(0, |s| s.next_push_bytes());
        b += self.acc_hmc.as_ref().map_or(0, |s| s.next_push_bytes());
        b + RECORD_SLACK
    }

    fn frame_bytes(&self) -> u64 {
        self.frame_step.next_push_bytes()
            + self.frame_positions.next_push_bytes()
            + self.frame_types.next_push_bytes()
            + RECORD_SLACK
    }
}

/// Root attributes and /mesh: written once, when the file is created.
fn write_header(file: &hdf5::File, info: &RunInfo) -> hdf5::Result<()> {
    let mesh = &info.mesh;
    let (n, r) = (mesh.n_vertices(), info.slots);
    attr_str(file, "format", FORMAT)?;
    attr(file, "format_version", FORMAT_VERSION)?;
    attr_str(file, "program_version", env!("CARGO_PKG_VERSION"))?;
    attr_str(file, "status", "running")?;
    attr(file, "seed", info.seed)?;
    attr_str(file, "scene", &info.scene_toml)?;
    attr(file, "n_vertices", n as i64)?;
    attr(file, "n_triangles", mesh.triangles.len() as i64)?;
    attr(file, "n_edges", mesh.edges.len() as i64)?;
    attr(file, "mesh_p", mesh.p as i64)?;
    attr(file, "mesh_q", mesh.q as i64)?;
    attr(file, "radius", mesh.radius)?;
    attr(file, "gamma", info.gamma)?;
    attr(file, "young_modulus", info.young_modulus)?;
    attr(file, "bending_rigidity", info.bending_rigidity)?;
    attr_str(file, "type_names", &info.type_names.join(","))?;
    attr_vec(file, "type_eps", &info.type_eps)?;
    attr_vec(file, "type_kappa", &info.type_kappa)?;
    attr_vec(file, "type_count", &info.type_count)?;
    attr(file, "line_tension", info.line_tension)?;
    attr_str(
        file,
        "line_tension_convention",
        crate::model::line_tension::CONVENTION,
    )?;
    attr_str(file, "bend", &info.bend)?;
    attr(file, "theta_c_deg", info.theta_c_deg)?;
    attr(file, "pressure", info.pressure)?;
    attr_str(file, "terms", &info.terms.join(","))?;
    attr_str(file, "sampler", &info.sampler)?;
    attr(file, "slots", r as i64)?;
    super::provenance::begin(file, true)?;

    let g = file.create_group("mesh")?;
    let tri: Vec<i32> = mesh.triangles.iter().flatten().map(|&v| v as i32).collect();
    write_array(&g, "triangles", &[mesh.triangles.len(), 3], &tri)?;
    let edges: Vec<i32> = mesh.edges.iter().flatten().map(|&v| v as i32).collect();
    write_array(&g, "edges", &[mesh.edges.len(), 2], &edges)?;
    let defects: Vec<i32> = mesh.defects.iter().map(|&v| v as i32).collect();
    write_array(&g, "defects", &[defects.len()], &defects)?;
    // Per-vertex defect flag (1 at the twelve five-fold vertices): a vertex attribute for
    // XDMF / ParaView and H5MD readers, which cannot index /mesh/defects themselves.
    let mut defect_flag = vec![0u8; n];
    for &v in &mesh.defects {
        defect_flag[v as usize] = 1;
    }
    write_array(&g, "defect_flag", &[n], &defect_flag)?;
    let x0: Vec<f64> = mesh
        .positions
        .iter()
        .flat_map(|v| [v.x, v.y, v.z])
        .collect();
    write_array(&g, "initial_positions", &[n, 3], &x0)?;

    Ok(())
}

impl FileState {
    /// Creates the series (`resume = None`) or reopens them cut to (samples, frames) rows.
    fn new(
        file: hdf5::File,
        info: &RunInfo,
        resume: Option<(usize, usize)>,
        swmr: bool,
        space: Space,
    ) -> hdf5::Result<FileState> {
        let (n, r) = (info.mesh.n_vertices(), info.slots);
        let group = |name: &str| -> hdf5::Result<hdf5::Group> {
            if resume.is_some() {
                file.group(name)
            } else {
                file.create_group(name)
            }
        };
        let (s, ge, ga, fr) = (
            group("samples")?,
            group("samples/energy")?,
            group("samples/acceptance")?,
            group("frames")?,
        );
        let rows = 64;
        fn series<T: hdf5::H5Type>(
            g: &hdf5::Group,
            name: &str,
            row: &[usize],
            chunk: usize,
            len: Option<usize>,
        ) -> hdf5::Result<Series> {
            match len {
                None => Series::create::<T>(g, name, row, chunk),
                Some(len) => Series::open(g, name, len),
            }
        }
        let ls = resume.map(|x| x.0);
        let lf = resume.map(|x| x.1);
        let mut energy = Vec::new();
        for t in info.terms.iter().chain(std::iter::once(&"total")) {
            energy.push(series::<f64>(&ge, t, &[r], rows, ls)?);
        }
        let rows_ = Rows {
            step: series::<i64>(&s, "step", &[], rows, ls)?,
            temperature: series::<f64>(&s, "temperature", &[r], rows, ls)?,
            energy,
            acc_disp: series::<f64>(&ga, "displacement", &[r], rows, ls)?,
            acc_swap: if info.typed() {
                Some(series::<f64>(&ga, "swap", &[r], rows, ls)?)
            } else {
                None
            },
            acc_hmc: if info.hmc {
                Some(series::<f64>(&ga, "hmc", &[r], rows, ls)?)
            } else {
                None
            },
            drift: series::<f64>(&s, "drift", &[r], rows, ls)?,
            replica: series::<i32>(&s, "replica", &[r], rows, ls)?,
            frame_step: series::<i64>(&fr, "step", &[], 16, lf)?,
            frame_positions: series::<f64>(&fr, "positions", &[r, n, 3], 1, lf)?,
            frame_types: series::<u8>(&fr, "types", &[r, n], 1, lf)?,
        };
        drop((s, ge, ga, fr));
        if swmr {
            // Readers may now open the file with h5py's swmr=True; no new objects or
            // attributes until the file is reopened for the final records.
            file.start_swmr()?;
        }
        Ok(FileState {
            path: PathBuf::from(file.filename()),
            file: Some(file),
            swmr,
            slots: r,
            n,
            terms: info.terms.clone(),
            rows: Some(rows_),
            last_flush: Instant::now(),
            space,
            last_checkpoint: None,
        })
    }

    fn file(&self) -> Result<&hdf5::File, Fail> {
        self.file
            .as_ref()
            .ok_or_else(|| Fail::Dirty(format!("{}: the output is closed", self.path.display())))
    }

    fn h5(&self, what: &str) -> impl Fn(hdf5::Error) -> Fail + '_ {
        let what = what.to_string();
        move |e| {
            Fail::Dirty(h5_fail_msg(
                &self.path,
                &format!("writing {what} failed"),
                &e,
            ))
        }
    }

    fn flush(&mut self) -> Result<(), Fail> {
        self.file()?.flush().map_err(self.h5("a flush"))?;
        self.space.flushed();
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Records the failure (one line, with the last good checkpoint) and closes the
    /// file: normally if nothing of the failed record reached HDF5 (the flush goes into
    /// space reserved before), frozen read-only otherwise, so that nothing half-written
    /// follows the last flush.
    fn fail(&mut self, f: Fail, shared: &Shared) {
        let (msg, clean) = match f {
            Fail::Clean(m) => (m, true),
            Fail::Dirty(m) => (m, false),
        };
        let tail = match &self.last_checkpoint {
            Some((p, done)) => format!(
                "; the last good checkpoint is {} (sweep {done})",
                p.display()
            ),
            None => "; no checkpoint was written".to_string(),
        };
        let line = fault::one_line(&format!("{msg}{tail}"));
        shared
            .failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get_or_insert(line);
        if clean && self.flush().is_ok() {
            let _ = self.close_file();
        } else {
            self.freeze();
        }
    }

    /// Points HDF5's file descriptor away from the file, then closes: what HDF5 still
    /// writes (its metadata cache, flushed on close) never lands half-way on disk.
    fn freeze(&mut self) {
        if let Some(file) = &self.file {
            freeze_fd(file);
        }
        self.rows = None;
        if let Some(f) = self.file.take() {
            let _ = f.close();
        }
        self.space.release();
    }

    /// Closes the file normally (after the last flush) and gives back reserved space.
    fn close_file(&mut self) -> Result<(), Fail> {
        self.rows = None;
        let r = match self.file.take() {
            Some(f) => f.close().map_err(self.h5("the file's close")),
            None => Ok(()),
        };
        self.space.release();
        r
    }

    /// The end of a run without failures: flush and close.
    fn close(&mut self) -> Result<(), Fail> {
        if self.file.is_some() {
            self.flush()?;
        }
        self.close_file()
    }

    /// A SWMR writer may not add objects or change attributes: close every handle and
    /// reopen the file normally for the final records.
    fn leave_swmr(&mut self) -> Result<(), Fail> {
        if !self.swmr {
            return Ok(());
        }
        self.flush()?;
        self.rows = None;
        // Flushed above; a failure to close shows in the reopening.
        drop(self.file.take());
        // A live SWMR reader holds its lock on the file for as long as one read lasts:
        // retry the reopening for a while rather than lose the final records to it.
        let open = || {
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .open_rw(&self.path)
        };
        let mut reopened = open();
        for _ in 0..100 {
            match &reopened {
                Err(e) if e.to_string().contains("lock") => {
                    std::thread::sleep(Duration::from_millis(50));
                    reopened = open();
                }
                _ => break,
            }
        }
        self.file = Some(reopened.map_err(self.h5("the reopened file"))?);
        self.swmr = false;
        Ok(())
    }

    fn term_values(&self, e: &[Energies]) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> = self
            .terms
            .iter()
            .map(|t| {
                let k = crate::model::TERM_NAMES
                    .iter()
                    .position(|n| n == t)
                    .unwrap_or(0);
                e.iter().map(|x| x.values()[k]).collect()
            })
            .collect();
        rows.push(e.iter().map(|x| x.total()).collect());
        rows
    }

    fn rows(&mut self) -> Result<&mut Rows, Fail> {
        let p = self.path.clone();
        self.rows
            .as_mut()
            .ok_or_else(|| Fail::Dirty(format!("{}: a record after the final ones", p.display())))
    }

    /// Reserves what a record needs; Clean failure (nothing written) if the disk is full.
    fn ensure(&mut self, bytes: u64, what: &str) -> Result<(), Fail> {
        self.space.ensure(bytes, what).map_err(Fail::Clean)
    }

    fn write(&mut self, rec: Record) -> Result<(), Fail> {
        match rec {
            Record::Sample(s) => {
                let need = self.rows()?.sample_bytes();
                self.ensure(need, "writing the next sample")?;
                let values = self.term_values(&s.energies);
                let path = self.path.clone();
                let bad = |e| Fail::Dirty(h5_fail_msg(&path, "writing a sample failed", &e));
                let rows = self.rows()?;
                rows.step.push(&[s.step as i64]).map_err(bad)?;
                rows.temperature.push(&s.temperature).map_err(bad)?;
                for (series, row) in rows.energy.iter_mut().zip(&values) {
                    series.push(row).map_err(bad)?;
                }
                rows.acc_disp
                    .push(&s.acceptance_displacement)
                    .map_err(bad)?;
                if let Some(a) = &mut rows.acc_swap {
                    a.push(&s.acceptance_swap).map_err(bad)?;
                }
                if let Some(a) = &mut rows.acc_hmc {
                    a.push(&s.acceptance_hmc).map_err(bad)?;
                }
                rows.drift.push(&s.drift).map_err(bad)?;
                rows.replica.push(&s.replica).map_err(bad)?;
                if self.last_flush.elapsed() > Duration::from_secs(2) {
                    self.flush()?;
                }
            }
            Record::Frame(f) => {
                let need = self.rows()?.frame_bytes();
                self.ensure(need, "writing the next frame")?;
                let path = self.path.clone();
                let bad = |e| Fail::Dirty(h5_fail_msg(&path, "writing a frame failed", &e));
                let rows = self.rows()?;
                rows.frame_step.push(&[f.step as i64]).map_err(bad)?;
                rows.frame_positions.push(&f.positions).map_err(bad)?;
                rows.frame_types.push(&f.types).map_err(bad)?;
                self.flush()?;
            }
            Record::Final(f) => self.write_final(&f)?,
            Record::Checkpoint(cp, path) => {
                self.flush()?;
                checkpoint::write_atomic(&path, &cp).map_err(|e| {
                    Fail::Clean(format!(
                        "{}: cannot write the checkpoint: {}",
                        path.display(),
                        describe_io(&e)
                    ))
                })?;
                self.last_checkpoint = Some((path, cp.done));
            }
            Record::Interrupted => {
                self.ensure(RECORD_SLACK, "marking the output interrupted")?;
                self.leave_swmr()?;
                super::provenance::end(self.file()?, "interrupted")
                    .map_err(self.h5("the provenance"))?;
                attr_str(self.file()?, "status", "interrupted").map_err(self.h5("the status"))?;
                self.flush()?;
            }
            Record::Sync(_) => unreachable!("answered by the writer loop"),
        }
        Ok(())
    }

    /// The disk the final records can take, with a margin per object.
    fn final_bytes(&self, f: &Final) -> u64 {
        let (r, n) = (self.slots as u64, self.n as u64);
        let terms = self.terms.len() as u64 + 1;
        let mut b = r * n * 25 + r * 8 * (terms + 3);
        let mut objects = 8 + terms;
        if f.quench.is_some() {
            b += r * 8 * (terms + 3);
            objects += 5 + terms;
        }
        if let Some(x) = &f.exchange {
            b += (3 * x.attempts.len() as u64 + 3 * r) * 8;
            objects += 10;
        }
        if let Some(best) = &f.best {
            b += best.best.x.len() as u64 * 49;
            objects += 14;
        }
        if let Some(p) = &f.population {
            b += p.history.len() as u64 * 80 + p.ancestors.len() as u64 * 16;
            objects += 16;
        }
        b + objects * 16 * 1024
    }

    fn write_final(&mut self, f: &Final) -> Result<(), Fail> {
        // The last consistent state on disk first; then all the final records' space at
        // once, so that a full disk stops them before the first is written.
        self.flush()?;
        let need = self.final_bytes(f);
        self.ensure(need, "writing the final records")?;
        self.leave_swmr()?;
        let (r, n) = (self.slots, self.n);
        let e = self.h5("the final records");
        let file = self.file()?;
        if let Some(b) = &f.best {
            super::best::write_best(file, b).map_err(&e)?;
        }
        if let Some(p) = &f.population {
            super::best::write_population(file, p).map_err(&e)?;
        }
        let g = file.create_group("final").map_err(&e)?;
        write_array(&g, "positions", &[r, n, 3], &f.positions).map_err(&e)?;
        write_array(&g, "types", &[r, n], &f.types).map_err(&e)?;
        write_array(&g, "temperature", &[r], &f.temperature).map_err(&e)?;
        write_array(&g, "replica", &[r], &f.replica).map_err(&e)?;
        attr(&g, "step", f.step as i64).map_err(&e)?;
        let ge = g.create_group("energy").map_err(&e)?;
        let rows = self.term_values(&f.energies);
        for (name, row) in self
            .terms
            .iter()
            .chain(std::iter::once(&"total"))
            .zip(&rows)
        {
            write_array(&ge, name, &[r], row).map_err(&e)?;
        }
        if let Some(q) = &f.quench {
            let gq = file.create_group("quench").map_err(&e)?;
            let before: Vec<Energies> = q.iter().map(|x| x.energy_before).collect();
            let gb = gq.create_group("energy_before").map_err(&e)?;
            for (name, row) in self
                .terms
                .iter()
                .chain(std::iter::once(&"total"))
                .zip(&self.term_values(&before))
            {
                write_array(&gb, name, &[r], row).map_err(&e)?;
            }
            write_array(
                &gq,
                "max_force",
                &[r],
                &q.iter().map(|x| x.max_force).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            write_array(
                &gq,
                "iterations",
                &[r],
                &q.iter().map(|x| x.iterations as i64).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            write_array(
                &gq,
                "converged",
                &[r],
                &q.iter().map(|x| x.converged as u8).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
        }
        if let Some(x) = &f.exchange {
            let gx = file.create_group("exchange").map_err(&e)?;
            let to_i64 = |v: &[u64]| v.iter().map(|&a| a as i64).collect::<Vec<_>>();
            let pairs = x.attempts.len();
            write_array(&gx, "attempts", &[pairs], &to_i64(&x.attempts)).map_err(&e)?;
            write_array(&gx, "accepts", &[pairs], &to_i64(&x.accepts)).map_err(&e)?;
            write_array(&gx, "acceptance", &[pairs], &x.acceptance()).map_err(&e)?;
            write_array(&gx, "round_trips", &[r], &to_i64(&x.round_trips)).map_err(&e)?;
            write_array(&gx, "up_fraction", &[r], &x.up_fraction()).map_err(&e)?;
            write_array(&gx, "ladder", &[r], &f.ladder).map_err(&e)?;
            attr(&gx, "rounds", x.rounds as i64).map_err(&e)?;
            attr(&gx, "exchange_every", f.exchange_every as i64).map_err(&e)?;
            attr(
                &gx,
                "mean_round_trip_sweeps",
                x.mean_round_trip_rounds() * f.exchange_every as f64,
            )
            .map_err(&e)?;
        }
        drop(e);
        // The records on disk before the status says so.
        self.flush()?;
        let e = self.h5("the final status");
        let file = self.file()?;
        attr(file, "wall_seconds", f.wall_seconds).map_err(&e)?;
        attr(file, "threads", f.threads as i64).map_err(&e)?;
        super::provenance::end(file, "complete").map_err(&e)?;
        attr_str(file, "status", "complete").map_err(&e)?;
        drop(e);
        self.flush()
    }
}

/// See [`FileState::freeze`]: HDF5's descriptor is replaced by one of an anonymous
/// in-memory file, so that whatever HDF5 still writes (its caches, flushed on close)
/// lands there and the close succeeds, leaving the library's state clean and the real
/// file untouched. The real file's descriptor (and HDF5's lock on it) is closed.
fn freeze_fd(file: &hdf5::File) {
    let id = file.id();
    let mut handle: *mut std::ffi::c_void = std::ptr::null_mut();
    // SAFETY: a valid file id; HDF5 writes a pointer to the sec2 driver's int fd.
    let rc = hdf5::sync::sync(|| unsafe {
        hdf5_sys::h5f::H5Fget_vfd_handle(id, hdf5_sys::h5p::H5P_DEFAULT, &mut handle)
    });
    if rc < 0 || handle.is_null() {
        return;
    }
    // SAFETY: the sec2 (default) driver's handle is a pointer to its int descriptor.
    let fd = unsafe { *(handle as *const libc::c_int) };
    let sink = sink_fd();
    if sink >= 0 {
        // SAFETY: both descriptors are open; dup2 replaces fd atomically.
        unsafe {
            libc::dup2(sink, fd);
            libc::close(sink);
        }
    }
}

#[cfg(target_os = "linux")]
fn sink_fd() -> libc::c_int {
    // SAFETY: a NUL-terminated name; returns a new descriptor or -1.
    unsafe { libc::memfd_create(c"vesica-frozen".as_ptr(), libc::MFD_CLOEXEC) }
}

#[cfg(not(target_os = "linux"))]
fn sink_fd() -> libc::c_int {
    use std::os::fd::IntoRawFd;
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open("/dev/null")
        .map_or(-1, |f| f.into_raw_fd())
}
