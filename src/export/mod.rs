//! Viewer export (`vesica export`): one configuration of one temperature slot, or the
//! slot's whole trajectory, as files that ParaView, MeshLab, Blender, meshio, ASE and
//! OVITO open; or an XDMF description of the whole file (`super::xdmf`).
//!
//! - VTK, chosen by the output's extension:
//!   - `.vtp` (the default): XML PolyData. A trajectory is one `.vtp` per stored frame
//!     (`NAME_0000.vtp`, ...) plus `NAME.pvd`, a ParaView collection whose `timestep`
//!     is each frame's sweep count, so ParaView opens it as one animation.
//!   - `.vtu`: XML UnstructuredGrid (triangle cells, VTK type 5), the same arrays; a
//!     trajectory is `NAME_0000.vtu`, ... plus `NAME.pvd`. meshio reads it (it reads no
//!     .vtp).
//!   - The XML kinds are binary by default ([`Encoding::Binary`]: VTK's appended data,
//!     raw little-endian with UInt64 block headers); [`Encoding::Base64`] writes the
//!     appended data as base64 (a file that stays valid text), [`Encoding::Ascii`] the
//!     numbers as text inside each DataArray; `compress` (binary or base64) zlib-
//!     compresses the arrays in VTK's 32 KiB blocks (`vtkZLibDataCompressor`).
//!   - `.vtk`: legacy ASCII VTK 4.2, `DATASET UNSTRUCTURED_GRID`, the same point data
//!     (meshio, ParaView, VisIt). A trajectory is `NAME_0000.vtk`, ... without a
//!     collection (a .pvd names XML files only); the step is in each file's header line.
//! - PLY: binary little-endian 1.0 by default (ASCII with [`Encoding::Ascii`]),
//!   `double` x y z, `uchar` red green blue (a colour per vertex: the twelve defects
//!   red, type 0 blue-grey, other types yellow, as in the snapshots), `uchar type`,
//!   `uchar defect`, `double distance`, faces as `list uchar int vertex_indices`. A
//!   trajectory is `NAME_0000.ply`, ... Viewers that drop custom properties
//!   (ParaView's PLY reader) still show the colours.
//! - XYZ (`.xyz`): extended XYZ (text), one frame per block, all frames of a trajectory
//!   in one file (ASE's `ase.io.read(f, index=":")`, OVITO). No `Lattice` (the shell is
//!   not periodic), `pbc="F F F"`; `Properties=species:S:1:pos:R:3:vertex_type:I:1:
//!   defect:I:1:distance:R:1`. `species` is a stand-in chemical symbol per vertex type
//!   ([`XYZ_SPECIES`]: ASE accepts nothing else), the type names are in the comment
//!   line's `type_names`, with `step`, `slot` and `frame`.
//! - XDMF (`.xdmf`): every frame of every slot and the final states, pointing into the
//!   HDF5 datasets (nothing copied); `--slot`, `--frame` and `--all-frames` do not apply.
//!
//! Per vertex: `type` (the vertex type index), `defect` (1 for the twelve five-fold
//! vertices of /mesh/defects), `distance` (from the centroid of that configuration).
//! Triangles are /mesh/triangles as stored: counter-clockwise seen from outside.
//! Text coordinates are printed as the shortest decimal that reads back to the same
//! f64, binary ones as the stored bytes, so a parser recovers the stored values exactly.
//! Every file is written to a temporary beside its target and renamed into place once
//! all of them are complete: an error leaves no partial file.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::error::InputError;
use crate::os::atomic::Staged;

mod names;
mod ply;
pub use ply::{PLY_DEFECT_RGB, PLY_HARD_RGB, PLY_SOFT_RGB};
mod source;
mod vtk;
mod xyz;
pub use xyz::XYZ_SPECIES;

use names::{check_name, check_targets, ext_of, series_stem, single_target, with_ext};
use source::Source;
use vtk::{origin_text, write_config, write_pvd};

/// The file format written by [`export`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// VTK: XML PolyData .vtp (default; .pvd collection for a trajectory), XML
    /// UnstructuredGrid .vtu (both binary unless --encoding ascii), or legacy ASCII .vtk,
    /// by the output's extension
    Vtk,
    /// PLY (.ply) with vertex colours (binary little-endian unless --encoding ascii)
    Ply,
    /// Extended XYZ (.xyz; ASE, OVITO): species, positions, type, defect, distance; all
    /// frames in one file
    Xyz,
    /// XDMF description of the whole run pointing into the HDF5 file (.xdmf; ParaView)
    Xdmf,
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        match s.to_ascii_lowercase().as_str() {
            "vtk" | "vtp" | "vtu" => Ok(Format::Vtk),
            "ply" => Ok(Format::Ply),
            "xyz" | "extxyz" => Ok(Format::Xyz),
            "xdmf" | "xmf" => Ok(Format::Xdmf),
            _ => Err(format!(
                "unknown export format {s:?}: expected vtk, ply, xyz or xdmf"
            )),
        }
    }
}

/// How the numbers of a VTK XML or PLY file are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Encoding {
    /// Numbers as text (the only choice for legacy .vtk and .xyz)
    Ascii,
    /// Raw little-endian bytes: VTK XML appended data, PLY binary_little_endian
    /// (the default for .vtp, .vtu and .ply)
    Binary,
    /// VTK XML appended data as base64 text (.vtp, .vtu only)
    Base64,
}

/// How [`export_with`] writes its files.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Options {
    /// None: the kind's default (binary for .vtp, .vtu and .ply; text for .vtk, .xyz).
    pub encoding: Option<Encoding>,
    /// zlib-compress the arrays of a binary or base64 .vtp / .vtu.
    pub compress: bool,
}

/// The file kind actually written: the format and, for VTK, the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Vtp,
    Vtu,
    LegacyVtk,
    Ply,
    Xyz,
}

impl Kind {
    fn ext(self) -> &'static str {
        match self {
            Kind::Vtp => "vtp",
            Kind::Vtu => "vtu",
            Kind::LegacyVtk => "vtk",
            Kind::Ply => "ply",
            Kind::Xyz => "xyz",
        }
    }

    /// Trajectories of the XML kinds get a .pvd collection.
    fn has_collection(self) -> bool {
        matches!(self, Kind::Vtp | Kind::Vtu)
    }

    /// The encoding `opts` asks of this kind, or why it cannot have it.
    fn encoding(self, opts: Options) -> Result<Encoding, String> {
        let xml = matches!(self, Kind::Vtp | Kind::Vtu);
        let e = opts.encoding.unwrap_or(match self {
            Kind::Vtp | Kind::Vtu | Kind::Ply => Encoding::Binary,
            Kind::LegacyVtk | Kind::Xyz => Encoding::Ascii,
        });
        let name = match self {
            Kind::LegacyVtk => "a legacy .vtk",
            Kind::Xyz => "an .xyz",
            Kind::Ply => "a .ply",
            _ => "a .vtp / .vtu",
        };
        match e {
            Encoding::Ascii if opts.compress => Err(
                "--compress applies to binary or base64 .vtp / .vtu files, not to ASCII \
                 (drop --compress or choose --encoding binary|base64)"
                    .to_string(),
            ),
            _ if opts.compress && !xml => Err(format!(
                "--compress applies to .vtp / .vtu only, not to {name}"
            )),
            Encoding::Binary if !xml && self != Kind::Ply => Err(format!(
                "{name} is text only: --encoding ascii (the default) or choose .vtp / .vtu / .ply"
            )),
            Encoding::Base64 if !xml => Err(format!(
                "--encoding base64 applies to .vtp / .vtu only, not to {name} \
                 (allowed: ascii, binary{})",
                if self == Kind::Ply {
                    ""
                } else {
                    " for .vtp/.vtu/.ply"
                }
            )),
            e => Ok(e),
        }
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
    export_with(
        h5,
        format,
        out,
        slot,
        frame,
        all_frames,
        force,
        Options::default(),
    )
}

/// [`export`] with the encoding and compression of `opts` (refused, exit 2, for a kind
/// that cannot have them: see [`Encoding`]).
#[allow(clippy::too_many_arguments)]
pub fn export_with(
    h5: &Path,
    format: Format,
    out: &Path,
    slot: usize,
    frame: Option<i64>,
    all_frames: bool,
    force: bool,
    opts: Options,
) -> Result<Vec<PathBuf>, InputError> {
    if all_frames && frame.is_some() {
        return Err(bad(
            h5,
            "choose one of a single frame and all frames (--frame and --all-frames exclude each other)",
        ));
    }
    if format == Format::Xdmf {
        if opts != Options::default() {
            return Err(bad(
                out,
                "an XDMF description has no --encoding / --compress (its data stay in the HDF5 file)",
            ));
        }
        return export_xdmf(h5, out, frame, all_frames, force);
    }
    if format == Format::Xyz {
        let (target, kind) = single_target(out, format)?;
        kind.encoding(opts).map_err(|m| bad(&target, m))?;
        return export_xyz(h5, &target, slot, frame, all_frames, force);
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
        let enc = kind.encoding(opts).map_err(|m| bad(&target, m))?;
        check_targets(std::slice::from_ref(&target), force)?;
        let origin = origin_text(&name, slot, &what, config.step);
        let mut staged = Staged::new();
        staged
            .add(&target, |w| {
                write_config(w, kind, enc, opts.compress, &src, &config, &origin)
            })
            .map_err(cannot_write(&target))?;
        return staged.commit().map_err(cannot_write(&target));
    }

    let frames = src.frames(slot)?;
    let (stem, kind, collection) = series_stem(out, format)?;
    let enc = kind.encoding(opts).map_err(|m| bad(out, m))?;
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
            .add(file, |w| {
                write_config(w, kind, enc, opts.compress, &src, &config, &origin)
            })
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
    crate::format::xdmf::write_xdmf(h5, &target)?;
    Ok(vec![target])
}

/// Extended XYZ: one configuration (the final state or `frame`) or every frame of the
/// slot, in one file.
fn export_xyz(
    h5: &Path,
    target: &Path,
    slot: usize,
    frame: Option<i64>,
    all_frames: bool,
    force: bool,
) -> Result<Vec<PathBuf>, InputError> {
    let mut src = Source::open(h5)?;
    let name = h5
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let type_names = crate::os::h5::read_attr_str(&src.file, "type_names").unwrap_or_default();
    let mut configs = Vec::new();
    if all_frames {
        let frames = src.frames(slot)?;
        for k in 0..frames.count {
            configs.push((Some(k), frames.read(&src, k)?));
        }
    } else {
        match frame {
            None => configs.push((None, src.final_state(slot)?)),
            Some(f) => {
                let frames = src.frames(slot)?;
                let k = frames.index(f)?;
                configs.push((Some(k), frames.read(&src, k)?));
            }
        }
    }
    check_targets(&[target.to_path_buf()], force)?;
    let mut staged = Staged::new();
    staged
        .add(target, |w| {
            for (k, c) in &configs {
                xyz::write_xyz_frame(w, &src, c, &name, slot, *k, &type_names)?;
            }
            Ok(())
        })
        .map_err(cannot_write(target))?;
    staged.commit().map_err(cannot_write(target))
}
