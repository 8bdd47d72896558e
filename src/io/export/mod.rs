//! Viewer export (`vesica export`): one configuration of one temperature slot, or the
//! slot's whole trajectory, as ASCII files that ParaView, MeshLab, Blender and meshio
//! open; or an XDMF description of the whole file (`super::xdmf`).
//!
//! - VTK, chosen by the output's extension:
//!   - `.vtp` (the default): XML PolyData, ASCII data arrays. A trajectory is one `.vtp`
//!     per stored frame (`NAME_0000.vtp`, ...) plus `NAME.pvd`, a ParaView collection
//!     whose `timestep` is each frame's sweep count, so ParaView opens it as one
//!     animation.
//!   - `.vtu`: XML UnstructuredGrid (triangle cells, VTK type 5), the same arrays; a
//!     trajectory is `NAME_0000.vtu`, ... plus `NAME.pvd`. meshio reads it (it reads no
//!     .vtp).
//!   - `.vtk`: legacy ASCII VTK 4.2, `DATASET UNSTRUCTURED_GRID`, the same point data
//!     (meshio, ParaView, VisIt). A trajectory is `NAME_0000.vtk`, ... without a
//!     collection (a .pvd names XML files only); the step is in each file's header line.
//! - PLY: ASCII 1.0, `double` x y z, `uchar` red green blue (a colour per vertex: the
//!   twelve defects red, type 0 blue-grey, other types yellow, as in the snapshots),
//!   `uchar type`, `uchar defect`, `double distance`, faces as `list uchar int
//!   vertex_indices`. A trajectory is `NAME_0000.ply`, ... Viewers that drop custom
//!   properties (ParaView's PLY reader) still show the colours.
//! - XDMF (`.xdmf`): every frame of every slot and the final states, pointing into the
//!   HDF5 datasets (nothing copied); `--slot`, `--frame` and `--all-frames` do not apply.
//!
//! Per vertex: `type` (the vertex type index), `defect` (1 for the twelve five-fold
//! vertices of /mesh/defects), `distance` (from the centroid of that configuration).
//! Triangles are /mesh/triangles as stored: counter-clockwise seen from outside.
//! Coordinates are printed as the shortest decimal that reads back to the same f64, so
//! a parser recovers the stored values exactly. Every file is written to a temporary
//! beside its target and renamed into place once all of them are complete: an error
//! leaves no partial file.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::error::InputError;
use crate::io::atomic::Staged;

mod names;
mod ply;
pub use ply::{PLY_DEFECT_RGB, PLY_HARD_RGB, PLY_SOFT_RGB};
mod source;
mod vtk;

use names::{check_name, check_targets, ext_of, series_stem, single_target, with_ext};
use source::Source;
use vtk::{origin_text, write_config, write_pvd};

/// The file format written by [`export`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// ASCII VTK: XML PolyData .vtp (default; .pvd collection for a trajectory), XML
    /// UnstructuredGrid .vtu, or legacy .vtk, by the output's extension
    Vtk,
    /// ASCII PLY (.ply) with vertex colours
    Ply,
    /// XDMF description of the whole run pointing into the HDF5 file (.xdmf; ParaView)
    Xdmf,
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        match s.to_ascii_lowercase().as_str() {
            "vtk" | "vtp" | "vtu" => Ok(Format::Vtk),
            "ply" => Ok(Format::Ply),
            "xdmf" | "xmf" => Ok(Format::Xdmf),
            _ => Err(format!(
                "unknown export format {s:?}: expected vtk, ply or xdmf"
            )),
        }
    }
}

/// The file kind actually written: the format and, for VTK, the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Vtp,
    Vtu,
    LegacyVtk,
    Ply,
}

impl Kind {
    fn ext(self) -> &'static str {
        match self {
            Kind::Vtp => "vtp",
            Kind::Vtu => "vtu",
            Kind::LegacyVtk => "vtk",
            Kind::Ply => "ply",
        }
    }

    /// Trajectories of the XML kinds get a .pvd collection.
    fn has_collection(self) -> bool {
        matches!(self, Kind::Vtp | Kind::Vtu)
    }
}

/// Writes the configuration of temperature slot `slot` of the vesica file `h5` to `out`
/// and returns the files written, in order (for `all_frames` with VTK the `.pvd` last).
///
/// - `frame = None`, `all_frames = false`: the final state (the run must be complete).
/// - `frame = Some(f)`: stored frame `f` of /frames; negative counts from the end (-1 is
///   the last).
/// - `all_frames`: every stored frame, as `STEM_0000.EXT`, ... beside `out` (at least
///   four digits, numbered by frame index), and for VTK the collection `STEM.pvd`.
///
/// `out` may omit the extension (it is added); VTK accepts `.vtp`, `.vtu`, `.vtk` (and
/// `.pvd` with `all_frames`, for .vtp frames), PLY `.ply`, XDMF `.xdmf` (or `.xmf`).
/// Existing outputs are refused unless `force`.
///
/// XDMF describes every frame of every slot and the final state (see `super::xdmf`):
/// `slot` is not used and `frame` / `all_frames` are refused.
pub fn export(
    h5: &Path,
    format: Format,
    out: &Path,
    slot: usize,
    frame: Option<i64>,
    all_frames: bool,
    force: bool,
) -> Result<Vec<PathBuf>, InputError> {
    if all_frames && frame.is_some() {
        return Err(bad(
            h5,
            "choose one of a single frame and all frames (--frame and --all-frames exclude each other)",
        ));
    }
    if format == Format::Xdmf {
        return export_xdmf(h5, out, frame, all_frames, force);
    }
    let mut src = Source::open(h5)?;
    let name = h5
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();

    if !all_frames {
        let (config, what) = match frame {
            None => (src.final_state(slot)?, "final state".to_string()),
            Some(f) => {
                let frames = src.frames(slot)?;
                let k = frames.index(f)?;
                (
                    frames.read(&src, k)?,
                    format!("frame {k} of {}", frames.count),
                )
            }
        };
        let (target, kind) = single_target(out, format)?;
        check_targets(std::slice::from_ref(&target), force)?;
        let origin = origin_text(&name, slot, &what, config.step);
        let mut staged = Staged::new();
        staged
            .add(&target, |w| write_config(w, kind, &src, &config, &origin))
            .map_err(cannot_write(&target))?;
        return staged.commit().map_err(cannot_write(&target));
    }

    let frames = src.frames(slot)?;
    let (stem, kind, collection) = series_stem(out, format)?;
    let width = 4.max(frames.count.saturating_sub(1).to_string().len());
    let files: Vec<PathBuf> = (0..frames.count)
        .map(|k| {
            let mut s: OsString = stem.clone().into_os_string();
            s.push(format!("_{k:0width$}.{}", kind.ext()));
            PathBuf::from(s)
        })
        .collect();
    let mut targets = files.clone();
    targets.extend(collection.iter().cloned());
    check_targets(&targets, force)?;

    let mut staged = Staged::new();
    for (k, file) in files.iter().enumerate() {
        let config = frames.read(&src, k)?;
        let what = format!("frame {k} of {}", frames.count);
        let origin = origin_text(&name, slot, &what, config.step);
        staged
            .add(file, |w| write_config(w, kind, &src, &config, &origin))
            .map_err(cannot_write(file))?;
    }
    if let Some(pvd) = &collection {
        staged
            .add(pvd, |w| write_pvd(w, &files, &frames.steps))
            .map_err(cannot_write(pvd))?;
    }
    staged.commit().map_err(cannot_write(out))
}

/// The error of a failed write of `file` (its temporary files are already removed).
fn cannot_write(file: &Path) -> impl Fn(std::io::Error) -> InputError + '_ {
    move |e| bad(file, format!("cannot write: {e}"))
}

fn bad(file: &Path, msg: impl std::fmt::Display) -> InputError {
    InputError(format!("{}: {msg}", file.display()))
}

fn export_xdmf(
    h5: &Path,
    out: &Path,
    frame: Option<i64>,
    all_frames: bool,
    force: bool,
) -> Result<Vec<PathBuf>, InputError> {
    if frame.is_some() || all_frames {
        return Err(bad(
            h5,
            "an XDMF description names every frame of every slot: drop --frame / --all-frames",
        ));
    }
    check_name(out)?;
    let target = match ext_of(out).as_deref() {
        None => with_ext(out, "xdmf"),
        Some("xdmf" | "xmf") => out.to_path_buf(),
        Some(_) => return Err(bad(out, "XDMF export: name the output NAME.xdmf")),
    };
    check_targets(std::slice::from_ref(&target), force)?;
    crate::io::xdmf::write_xdmf(h5, &target)?;
    Ok(vec![target])
}
