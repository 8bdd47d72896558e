//! The file's layout while a run writes it: the root attributes and /mesh (written
//! once), the growing series of /samples and /frames, their flushes, and the closing
//! of the file, normally or frozen after a failure.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::records::RunInfo;
use super::space::{freeze_fd, Space, RECORD_SLACK};
use super::{Record, Shared};
use crate::format::checkpoint;
use crate::format::{Status, FORMAT, FORMAT_VERSION};
use crate::model::Energies;
use crate::os::fault::{self, describe_h5, describe_io};
use crate::os::h5::{attr, attr_str, attr_vec, write_array, Series};

/// Why a record was not written.
pub(super) enum Fail {
    /// Nothing of this record reached the HDF5 file (the disk space was refused before,
    /// or the checkpoint file failed after a successful flush): the file can be flushed
    /// and closed normally.
    Clean(String),
    /// An HDF5 call failed: its library state may not match the disk any more.
    Dirty(String),
}

pub(super) fn h5_fail_msg(path: &Path, what: &str, e: &hdf5::Error) -> String {
    format!("{}: {what}: {}", path.display(), describe_h5(e, path))
}

pub(super) fn h5_fail(path: &Path, what: &str, e: &hdf5::Error) -> hdf5::Error {
    hdf5::Error::from(h5_fail_msg(path, what, e))
}

pub(super) struct FileState {
    /// None after the file is closed (and only for a moment while a SWMR file is
    /// reopened for its final records).
    pub(super) file: Option<hdf5::File>,
    pub(super) path: PathBuf,
    pub(super) swmr: bool,
    pub(super) terms: Vec<&'static str>,
    /// The growing datasets (closed before a SWMR file is reopened).
    pub(super) rows: Option<Rows>,
    pub(super) last_flush: Instant,
    pub(super) space: Space,
    /// The last checkpoint that reached the disk: (path, sweeps done).
    pub(super) last_checkpoint: Option<(PathBuf, u64)>,
}

pub(super) struct Rows {
    step: Series,
    temperature: Series,
    energy: Vec<Series>,
    acc_disp: Series,
    acc_swap: Option<Series>,
    acc_hmc: Option<Series>,
    step_size: Option<Series>,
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
        b += self.step_size.as_ref().map_or(0, |s| s.next_push_bytes());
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
pub(super) fn write_header(file: &hdf5::File, info: &RunInfo) -> hdf5::Result<()> {
    let mesh = &info.mesh;
    let (n, r) = (mesh.n_vertices(), info.slots);
    attr_str(file, "format", FORMAT)?;
    attr(file, "format_version", FORMAT_VERSION)?;
    attr_str(file, "program_version", env!("CARGO_PKG_VERSION"))?;
    Status::Running.write(file)?;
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
    crate::os::provenance::begin(file, true)?;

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
    // The distance-2 colouring a colour-order run moves by (built with its chains).
    if let Some(c) = mesh.computed_colouring() {
        write_array(&g, "colour", &[n], &c.colour)?;
    }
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
    pub(super) fn new(
        file: hdf5::File,
        path: &Path,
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
            step_size: if info.step_adapt {
                Some(series::<f64>(&s, "step_size", &[r], rows, ls)?)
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
        // The H5MD view over the series, growing with them from the first frame on.
        crate::format::h5md::add_h5md_view(&file, None)?;
        if swmr {
            // Readers may now open the file with h5py's swmr=True; no new objects or
            // attributes until the file is reopened for the final records.
            file.start_swmr()?;
        }
        Ok(FileState {
            path: path.to_path_buf(),
            file: Some(file),
            swmr,
            terms: info.terms.clone(),
            rows: Some(rows_),
            last_flush: Instant::now(),
            space,
            last_checkpoint: None,
        })
    }

    pub(super) fn file(&self) -> Result<&hdf5::File, Fail> {
        self.file
            .as_ref()
            .ok_or_else(|| Fail::Dirty(format!("{}: the output is closed", self.path.display())))
    }

    pub(super) fn h5(&self, what: &str) -> impl Fn(hdf5::Error) -> Fail + '_ {
        let what = what.to_string();
        move |e| {
            Fail::Dirty(h5_fail_msg(
                &self.path,
                &format!("writing {what} failed"),
                &e,
            ))
        }
    }

    pub(super) fn flush(&mut self) -> Result<(), Fail> {
        fault::kill_point("flush");
        self.file()?.flush().map_err(self.h5("a flush"))?;
        self.space.flushed();
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Records the failure (one line, with the last good checkpoint) and closes the
    /// file: normally if nothing of the failed record reached HDF5 (the flush goes into
    /// space reserved before), frozen read-only otherwise, so that nothing half-written
    /// follows the last flush.
    pub(super) fn fail(&mut self, f: Fail, shared: &Shared) {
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
            .get_or_insert(line.clone());
        if clean && self.flush().is_ok() {
            // Best effort (the disk may be full): say why the run stopped, so that
            // `vesica info` does not take a clean stop for a crash.
            let _ = self.mark_failed(&line);
            let _ = self.close_file();
        } else {
            self.freeze();
        }
    }

    /// Status "failed" and the one-line reason (`failure`): a run that stopped cleanly
    /// on an error (exit 1); its last checkpoint resumes it once the cause is fixed.
    pub(super) fn mark_failed(&mut self, why: &str) -> Result<(), Fail> {
        self.ensure(RECORD_SLACK, "marking the output failed")?;
        self.leave_swmr()?;
        crate::os::provenance::end(self.file()?, Status::Failed.as_str())
            .map_err(self.h5("the provenance"))?;
        attr_str(self.file()?, "failure", why).map_err(self.h5("the failure"))?;
        Status::Failed
            .write(self.file()?)
            .map_err(self.h5("the status"))?;
        self.flush()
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
    pub(super) fn close(&mut self) -> Result<(), Fail> {
        if self.file.is_some() {
            self.flush()?;
        }
        self.close_file()
    }

    /// A SWMR writer may not add objects or change attributes: close every handle and
    /// reopen the file normally for the final records.
    pub(super) fn leave_swmr(&mut self) -> Result<(), Fail> {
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

    pub(super) fn term_values(&self, e: &[Energies]) -> Vec<Vec<f64>> {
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
    pub(super) fn ensure(&mut self, bytes: u64, what: &str) -> Result<(), Fail> {
        self.space.ensure(bytes, what).map_err(Fail::Clean)
    }

    pub(super) fn write(&mut self, rec: Record, shared: &Shared) -> Result<(), Fail> {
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
                if let Some(a) = &mut rows.step_size {
                    a.push(&s.step_size).map_err(bad)?;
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
            Record::Checkpoint(cp, path) => {
                self.flush()?;
                checkpoint::write_atomic(&path, &cp).map_err(|e| {
                    Fail::Clean(format!(
                        "{}: cannot write the checkpoint: {}",
                        path.display(),
                        describe_io(&e)
                    ))
                })?;
                *shared
                    .last_checkpoint
                    .lock()
                    .unwrap_or_else(|e| e.into_inner()) = Some((path.clone(), cp.done));
                self.last_checkpoint = Some((path, cp.done));
                // The .xdmf beside the run, for the frames flushed so far (ParaView opens
                // an unfinished run); a convenience: a failure leaves the run alone.
                let xdmf = crate::format::xdmf::xdmf_path(&self.path);
                let _ = crate::format::xdmf::write_live(self.file()?, &self.path, &xdmf);
            }
            Record::Interrupted => {
                self.ensure(RECORD_SLACK, "marking the output interrupted")?;
                self.leave_swmr()?;
                crate::os::provenance::end(self.file()?, Status::Interrupted.as_str())
                    .map_err(self.h5("the provenance"))?;
                Status::Interrupted
                    .write(self.file()?)
                    .map_err(self.h5("the status"))?;
                self.flush()?;
            }
            Record::Failed(why) => self.mark_failed(&why)?,
            Record::Sync(_) => unreachable!("answered by the writer loop"),
        }
        Ok(())
    }
}
