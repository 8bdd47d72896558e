//! The one reader of a vesica file: every command that opens an output (resume, energy,
//! analyze, export, info, [initial]) goes through [`VesicaFile::open`], which checks that
//! it is an HDF5 file, a vesica file, and of the format version this program reads.
//!
//! Live files. A run being written (its writer holds `OUT.h5.lock`) or a SWMR file
//! killed hard (HDF5's open-for-writing mark still set) is opened read-only with HDF5's
//! file locking off ([`open_read_only`]), in SWMR-read mode when the file carries the
//! mark: the reader sees the run as of the writer's last flush (every checkpoint and
//! every few records), never waits for the writer, never takes a lock the writer
//! needs, and never writes to the file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::InputError;
use crate::format::{Status, FORMAT, FORMAT_VERSION};
use crate::mesh::{Mesh, Vec3};
use crate::model::TERM_NAMES;
use crate::os::h5::read_attr_str;
use crate::scene::{LoadedScene, Scene};

/// An open vesica file (read-only) with its identifying attributes.
pub struct VesicaFile {
    pub path: PathBuf,
    pub file: hdf5::File,
    pub status: Status,
    /// The resolved scene as stored.
    pub scene_text: String,
    /// Whether the run is being written (or a killed SWMR file), as opened.
    pub live: Live,
}

/// One slot's configuration as a file stores it: a position per vertex and a type per
/// vertex. The working form is [`crate::state::Shell`], which adds the triangle normals
/// that moves keep cached; those need the mesh, so whoever simulates or measures a
/// stored configuration builds its `Shell` (`Shell::new`, the same normals to the bit).
#[derive(Debug, Clone, PartialEq)]
pub struct Configuration {
    pub x: Vec<Vec3>,
    pub types: Vec<u8>,
}

/// The final state of a run as stored.
pub struct Stored {
    pub scene: Scene,
    pub mesh: Arc<Mesh>,
    /// One per slot.
    pub shells: Vec<Configuration>,
    pub energy: Vec<(String, Vec<f64>)>,
}

fn bad(file: &Path, msg: impl std::fmt::Display) -> InputError {
    InputError(format!("{}: {msg}", file.display()))
}

/// Why `path` does not open as HDF5, in one line a user can act on: missing, a
/// directory, not HDF5, or damaged (with what to do about a run killed mid-write).
pub fn unreadable(path: &Path, e: &hdf5::Error) -> InputError {
    let text = e.to_string();
    let why = match std::fs::metadata(path) {
        Err(e) => return bad(path, crate::os::fault::describe_io(&e)),
        Ok(m) if m.is_dir() => return bad(path, "is a directory, not a vesica file"),
        Ok(m) if !m.is_file() => return bad(path, "not a regular file"),
        Ok(m) if m.len() == 0 => "empty".to_string(),
        Ok(_) if text.contains("h5clear") => {
            return bad(
                path,
                "was killed while in SWMR mode: `vesica resume` clears HDF5's \
                 open-for-writing mark and continues it (other readers: `h5clear -s` \
                 from hdf5-tools)",
            )
        }
        Ok(_) if text.contains("signature") => {
            return bad(path, "not an HDF5 file (no HDF5 signature)")
        }
        Ok(_) if text.contains("truncated") => "truncated".to_string(),
        Ok(_) => "damaged".to_string(),
    };
    bad(
        path,
        format!(
            "an HDF5 file that cannot be read ({why}); if it is a run killed while it was \
             being created or written, nothing can resume it: run its scene again with \
             `vesica run SCENE -o {} --force`",
            crate::os::provenance::shell_quote(&path.display().to_string())
        ),
    )
}

/// What is at a run's output path, looked at as HDF5 opens a file by default, so that
/// a file another process holds open for writing shows as [`Found::Busy`]: what a
/// sweep decides from whether to skip, resume or run a point.
#[derive(Debug, Clone)]
pub enum Found {
    /// HDF5's file lock: another process has the file open for writing.
    Busy,
    /// Not a vesica run file (another program's, or damaged).
    Unreadable,
    /// A run file: its status and its stored scene (None if it does not parse).
    Run {
        status: Status,
        scene: Option<Box<Scene>>,
    },
}

/// Looks at `path` (which exists) without SWMR or lock-file handling; see [`Found`].
pub fn probe(path: &Path) -> Found {
    let file = match hdf5::File::open(path) {
        Ok(f) => f,
        Err(e) if e.to_string().contains("unable to lock file") => return Found::Busy,
        Err(_) => return Found::Unreadable,
    };
    if read_attr_str(&file, "format").ok().as_deref() != Some(FORMAT) {
        return Found::Unreadable;
    }
    let Ok(status) = Status::read(&file) else {
        return Found::Unreadable;
    };
    let scene = read_attr_str(&file, "scene")
        .ok()
        .and_then(|t| crate::scene::parse_stored(path, &t).ok())
        .map(|s| Box::new(s.scene));
    Found::Run { status, scene }
}

/// How [`open_read_only`] opened a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Live {
    /// A writer holds the output's lock (the run is being written).
    pub written: bool,
    /// The file carries SWMR's open-for-writing mark (a live SWMR run, or one killed
    /// hard): opened in SWMR-read mode.
    pub swmr: bool,
}

/// Opens an HDF5 file read-only. A file that a vesica writer holds, or that carries the
/// SWMR mark, is opened with HDF5's file locking off (the writer's lock would refuse a
/// locking reader: "unable to lock file"), in SWMR-read mode for a marked file; any
/// other file as HDF5 opens it by default.
pub fn open_read_only(path: &Path) -> hdf5::Result<(hdf5::File, Live)> {
    let live = Live {
        written: crate::os::lock::holder(path).is_some(),
        swmr: crate::format::swmr::is_marked(path),
    };
    if !live.written && !live.swmr {
        return Ok((hdf5::File::open(path)?, live));
    }
    let mode = if live.swmr {
        hdf5::file::OpenMode::ReadSWMR
    } else {
        hdf5::file::OpenMode::Read
    };
    let file = hdf5::File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .open_as(path, mode)?;
    Ok((file, live))
}

impl VesicaFile {
    pub fn open(path: &Path) -> Result<VesicaFile, InputError> {
        let (file, live) = open_read_only(path).map_err(|e| unreadable(path, &e))?;
        let format = read_attr_str(&file, "format")
            .map_err(|_| bad(path, "not a vesica file (no `format` attribute)"))?;
        if format != FORMAT {
            return Err(bad(
                path,
                format!("not a vesica file (format = {format:?})"),
            ));
        }
        let version: i64 = file
            .attr("format_version")
            .and_then(|a| a.read_scalar())
            .map_err(|e| bad(path, format!("format_version: {e}")))?;
        if version != FORMAT_VERSION {
            return Err(bad(
                path,
                format!("format_version {version}; this vesica reads {FORMAT_VERSION}"),
            ));
        }
        let status = Status::read(&file).map_err(|e| bad(path, e))?;
        let scene_text =
            read_attr_str(&file, "scene").map_err(|e| bad(path, format!("scene: {e}")))?;
        Ok(VesicaFile {
            path: path.to_path_buf(),
            file,
            status,
            scene_text,
            live,
        })
    }

    /// The stored scene, parsed and validated again (named `OUT.h5:/scene` in errors).
    pub fn loaded_scene(&self) -> Result<LoadedScene, InputError> {
        let name = PathBuf::from(format!("{}:/scene", self.path.display()));
        crate::scene::parse_stored(&name, &self.scene_text)
    }

    /// An error unless the run is complete (only then is there a final state).
    pub fn require_complete(&self) -> Result<(), InputError> {
        if self.live.written {
            let who = crate::os::lock::holder(&self.path)
                .map_or("another process".to_string(), |h| h.to_string());
            let q = crate::os::provenance::shell_quote(&self.path.display().to_string());
            return Err(bad(
                &self.path,
                format!(
                    "the run is being written by {who}: it is not complete, there is no \
                     final state yet (its frames so far: `vesica export {q} --frame -1` or \
                     `--format xdmf`; `vesica info {q}` says how far it is)"
                ),
            ));
        }
        if self.status != Status::Complete {
            return Err(bad(
                &self.path,
                format!(
                    "run status is {:?}: the run is not complete, there is no final state",
                    self.status.as_str()
                ),
            ));
        }
        Ok(())
    }

    fn dataset(&self, name: &str) -> Result<hdf5::Dataset, InputError> {
        self.file
            .dataset(name)
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))
    }

    /// A whole dataset as a flat vector.
    pub fn read_vec<T: hdf5::H5Type>(&self, name: &str) -> Result<Vec<T>, InputError> {
        self.dataset(name)?
            .read_raw()
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))
    }

    /// Every slot of the final state with the stored final energies.
    pub fn read_final(&self) -> Result<Stored, InputError> {
        self.require_complete()?;
        let scene = self.loaded_scene()?.scene;
        let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
        let n = mesh.n_vertices();
        let x: Vec<f64> = self.read_vec("final/positions")?;
        let t: Vec<u8> = self.read_vec("final/types")?;
        if !x.len().is_multiple_of(3 * n) || t.len() * 3 != x.len() {
            return Err(bad(
                &self.path,
                "final/positions and final/types do not match the mesh",
            ));
        }
        let r = t.len() / n;
        let shells = (0..r)
            .map(|s| Configuration {
                x: slot_positions(&x, n, s),
                types: t[s * n..(s + 1) * n].to_vec(),
            })
            .collect();
        let mut energy = Vec::new();
        for name in TERM_NAMES.iter().chain(std::iter::once(&"total")) {
            let path = format!("final/energy/{name}");
            if self.file.dataset(&path).is_ok() {
                energy.push((name.to_string(), self.read_vec(&path)?));
            }
        }
        Ok(Stored {
            scene,
            mesh,
            shells,
            energy,
        })
    }

    /// One slot of the final state: positions and types.
    pub fn read_slot(&self, slot: usize) -> Result<Configuration, InputError> {
        self.require_complete()?;
        let shape = self.dataset("final/positions")?.shape();
        if shape.len() != 3 || shape[2] != 3 || slot >= shape[0] {
            return Err(bad(
                &self.path,
                format!("no slot {slot} (final/positions has shape {shape:?})"),
            ));
        }
        let n = shape[1];
        let x: Vec<f64> = self.read_vec("final/positions")?;
        let t: Vec<u8> = self.read_vec("final/types")?;
        if t.len() != shape[0] * n {
            return Err(bad(
                &self.path,
                "final/types does not match final/positions",
            ));
        }
        Ok(Configuration {
            x: slot_positions(&x, n, slot),
            types: t[slot * n..(slot + 1) * n].to_vec(),
        })
    }
}

impl VesicaFile {
    /// The last stored frame of `slot` (the frames complete in all three /frames series,
    /// as of the writer's last flush for a live run): the configuration, the frame's
    /// index and its sweep.
    pub fn read_last_frame(&self, slot: usize) -> Result<(Configuration, usize, i64), InputError> {
        let pos = self.dataset("frames/positions")?;
        let typ = self.dataset("frames/types")?;
        let steps: Vec<i64> = self.read_vec("frames/step")?;
        let (ps, ts) = (pos.shape(), typ.shape());
        if ps.len() != 4 || ps[3] != 3 || ts.len() != 3 || ts[1..] != ps[1..3] {
            return Err(bad(
                &self.path,
                format!("frames/positions {ps:?} and frames/types {ts:?} do not match"),
            ));
        }
        if slot >= ps[1] {
            return Err(bad(
                &self.path,
                format!("no slot {slot} (frames/positions has shape {ps:?})"),
            ));
        }
        let k = ps[0].min(ts[0]).min(steps.len());
        if k == 0 {
            return Err(bad(&self.path, "no frame stored yet"));
        }
        let x: Vec<f64> = pos
            .read_slice_2d::<f64, _>((k - 1, slot, .., ..))
            .map_err(|e| bad(&self.path, format!("frames/positions: {e}")))?
            .iter()
            .copied()
            .collect();
        let types: Vec<u8> = typ
            .read_slice_1d::<u8, _>((k - 1, slot, ..))
            .map_err(|e| bad(&self.path, format!("frames/types: {e}")))?
            .to_vec();
        let n = ps[2];
        Ok((
            Configuration {
                x: slot_positions(&x, n, 0),
                types,
            },
            k - 1,
            steps[k - 1],
        ))
    }
}

fn slot_positions(x: &[f64], n: usize, slot: usize) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let k = 3 * (slot * n + i);
            Vec3::new(x[k], x[k + 1], x[k + 2])
        })
        .collect()
}

/// The final state of a complete run (see [`VesicaFile::read_final`]).
pub fn read_final(file: &Path) -> Result<Stored, InputError> {
    VesicaFile::open(file)?.read_final()
}

/// One slot of the final state of a complete run: positions and types.
pub fn read_slot(file: &Path, slot: usize) -> Result<Configuration, InputError> {
    VesicaFile::open(file)?.read_slot(slot)
}
