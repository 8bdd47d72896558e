//! The HDF5 writer: it owns the file on its own thread and takes records through a
//! channel, so the samplers never wait on disk. The layout is documented in
//! docs/format.md.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{bounded, Sender};

use super::checkpoint::{self, Checkpoint};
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
}

pub struct Writer {
    tx: Option<Sender<Record>>,
    handle: Option<JoinHandle<hdf5::Result<()>>>,
    pub path: PathBuf,
}

impl Writer {
    /// Creates the file (header, mesh, empty series) before returning, so that a bad
    /// path fails at once; later records are written on the writer thread.
    /// With `swmr`, the file uses the HDF5 1.10 format and single-writer/multiple-reader
    /// mode, so h5py can read it while it grows (`h5py.File(path, "r", swmr=True)`).
    pub fn create(path: &Path, info: &RunInfo, swmr: bool) -> hdf5::Result<Writer> {
        let file = if swmr {
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .create(path)?
        } else {
            hdf5::File::create(path)?
        };
        write_header(&file, info)?;
        let state = FileState::new(file, info, None, swmr)?;
        Ok(Self::spawn(state, path))
    }

    /// Reopens a run's file to continue it, cutting /samples and /frames back to the
    /// rows a checkpoint accounts for.
    pub fn append(
        path: &Path,
        info: &RunInfo,
        samples: usize,
        frames: usize,
        swmr: bool,
    ) -> hdf5::Result<Writer> {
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
        let state = FileState::new(file, info, Some((samples, frames)), swmr)?;
        Ok(Self::spawn(state, path))
    }

    fn spawn(state: FileState, path: &Path) -> Writer {
        let (tx, rx) = bounded::<Record>(256);
        let handle = std::thread::Builder::new()
            .name("vesica-hdf5".into())
            .spawn(move || {
                let mut state = state;
                let mut result = Ok(());
                for rec in rx {
                    // After a failure keep draining so the samplers never block.
                    if result.is_ok() {
                        result = state.write(rec);
                    }
                }
                result.and_then(|_| state.flush())
            })
            .expect("spawn the HDF5 writer thread");
        Writer {
            tx: Some(tx),
            handle: Some(handle),
            path: path.to_path_buf(),
        }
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

    pub fn finish(mut self, f: Final) -> hdf5::Result<()> {
        self.send(Record::Final(Box::new(f)));
        self.close()
    }

    /// Closes the file without a final record (status stays "running").
    pub fn close(&mut self) -> hdf5::Result<()> {
        drop(self.tx.take());
        match self.handle.take() {
            Some(h) => h.join().expect("the HDF5 writer thread panicked"),
            None => Ok(()),
        }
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

struct FileState {
    /// None only for the moment of reopening a SWMR file for its final records.
    file: Option<hdf5::File>,
    path: PathBuf,
    swmr: bool,
    slots: usize,
    n: usize,
    terms: Vec<&'static str>,
    /// The growing datasets (closed before a SWMR file is reopened).
    rows: Option<Rows>,
    last_flush: Instant,
}

struct Rows {
    step: Series,
    temperature: Series,
    energy: Vec<Series>,
    acc_disp: Series,
    acc_swap: Option<Series>,
    drift: Series,
    replica: Series,
    frame_step: Series,
    frame_positions: Series,
    frame_types: Series,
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
        })
    }

    fn file(&self) -> &hdf5::File {
        self.file.as_ref().expect("the output file is open")
    }

    fn flush(&self) -> hdf5::Result<()> {
        self.file().flush()
    }

    /// A SWMR writer may not add objects or change attributes: close every handle and
    /// reopen the file normally for the final records.
    fn leave_swmr(&mut self) -> hdf5::Result<()> {
        if !self.swmr {
            return Ok(());
        }
        self.flush()?;
        self.rows = None;
        self.file = None;
        self.file = Some(
            hdf5::File::with_options()
                .with_fapl(|p| p.libver_v110())
                .open_rw(&self.path)?,
        );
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
                    .unwrap();
                e.iter().map(|x| x.values()[k]).collect()
            })
            .collect();
        rows.push(e.iter().map(|x| x.total()).collect());
        rows
    }

    fn write(&mut self, rec: Record) -> hdf5::Result<()> {
        match rec {
            Record::Sample(s) => {
                let values = self.term_values(&s.energies);
                let rows = self.rows.as_mut().expect("series are open while sampling");
                rows.step.push(&[s.step as i64])?;
                rows.temperature.push(&s.temperature)?;
                for (series, row) in rows.energy.iter_mut().zip(&values) {
                    series.push(row)?;
                }
                rows.acc_disp.push(&s.acceptance_displacement)?;
                if let Some(a) = &mut rows.acc_swap {
                    a.push(&s.acceptance_swap)?;
                }
                rows.drift.push(&s.drift)?;
                rows.replica.push(&s.replica)?;
                if self.last_flush.elapsed() > Duration::from_secs(2) {
                    self.flush()?;
                    self.last_flush = Instant::now();
                }
            }
            Record::Frame(f) => {
                let rows = self.rows.as_mut().expect("series are open while sampling");
                rows.frame_step.push(&[f.step as i64])?;
                rows.frame_positions.push(&f.positions)?;
                rows.frame_types.push(&f.types)?;
                self.flush()?;
                self.last_flush = Instant::now();
            }
            Record::Final(f) => self.write_final(&f)?,
            Record::Checkpoint(cp, path) => {
                self.flush()?;
                self.last_flush = Instant::now();
                checkpoint::write_atomic(&path, &cp).map_err(|e| {
                    hdf5::Error::from(format!("checkpoint {}: {e}", path.display()))
                })?;
            }
            Record::Interrupted => {
                self.leave_swmr()?;
                attr_str(self.file(), "status", "interrupted")?;
                self.flush()?;
            }
        }
        Ok(())
    }

    fn write_final(&mut self, f: &Final) -> hdf5::Result<()> {
        self.leave_swmr()?;
        let (r, n) = (self.slots, self.n);
        if let Some(b) = &f.best {
            super::best::write_best(self.file(), b)?;
        }
        if let Some(p) = &f.population {
            super::best::write_population(self.file(), p)?;
        }
        let g = self.file().create_group("final")?;
        write_array(&g, "positions", &[r, n, 3], &f.positions)?;
        write_array(&g, "types", &[r, n], &f.types)?;
        write_array(&g, "temperature", &[r], &f.temperature)?;
        write_array(&g, "replica", &[r], &f.replica)?;
        attr(&g, "step", f.step as i64)?;
        let ge = g.create_group("energy")?;
        let rows = self.term_values(&f.energies);
        for (name, row) in self
            .terms
            .iter()
            .chain(std::iter::once(&"total"))
            .zip(&rows)
        {
            write_array(&ge, name, &[r], row)?;
        }
        if let Some(q) = &f.quench {
            let gq = self.file().create_group("quench")?;
            let before: Vec<Energies> = q.iter().map(|x| x.energy_before).collect();
            let gb = gq.create_group("energy_before")?;
            for (name, row) in self
                .terms
                .iter()
                .chain(std::iter::once(&"total"))
                .zip(&self.term_values(&before))
            {
                write_array(&gb, name, &[r], row)?;
            }
            write_array(
                &gq,
                "max_force",
                &[r],
                &q.iter().map(|x| x.max_force).collect::<Vec<_>>(),
            )?;
            write_array(
                &gq,
                "iterations",
                &[r],
                &q.iter().map(|x| x.iterations as i64).collect::<Vec<_>>(),
            )?;
            write_array(
                &gq,
                "converged",
                &[r],
                &q.iter().map(|x| x.converged as u8).collect::<Vec<_>>(),
            )?;
        }
        if let Some(x) = &f.exchange {
            let gx = self.file().create_group("exchange")?;
            let to_i64 = |v: &[u64]| v.iter().map(|&a| a as i64).collect::<Vec<_>>();
            let pairs = x.attempts.len();
            write_array(&gx, "attempts", &[pairs], &to_i64(&x.attempts))?;
            write_array(&gx, "accepts", &[pairs], &to_i64(&x.accepts))?;
            write_array(&gx, "acceptance", &[pairs], &x.acceptance())?;
            write_array(&gx, "round_trips", &[r], &to_i64(&x.round_trips))?;
            write_array(&gx, "up_fraction", &[r], &x.up_fraction())?;
            write_array(&gx, "ladder", &[r], &f.ladder)?;
            attr(&gx, "rounds", x.rounds as i64)?;
            attr(&gx, "exchange_every", f.exchange_every as i64)?;
            attr(
                &gx,
                "mean_round_trip_sweeps",
                x.mean_round_trip_rounds() * f.exchange_every as f64,
            )?;
        }
        attr(self.file(), "wall_seconds", f.wall_seconds)?;
        attr(self.file(), "threads", f.threads as i64)?;
        attr_str(self.file(), "status", "complete")?;
        self.flush()
    }
}
