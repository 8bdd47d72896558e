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
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use hdf5::{Hyperslab, Selection, SliceOrIndex};

use super::h5::read_attr_str;
use crate::error::InputError;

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
        let staged = stage(&target, |w| write_config(w, kind, &src, &config, &origin))?;
        return commit(vec![staged]);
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

    let mut staged = Vec::with_capacity(targets.len());
    for (k, file) in files.iter().enumerate() {
        let config = frames.read(&src, k)?;
        let what = format!("frame {k} of {}", frames.count);
        let origin = origin_text(&name, slot, &what, config.step);
        staged.push(stage(file, |w| {
            write_config(w, kind, &src, &config, &origin)
        })?);
    }
    if let Some(pvd) = &collection {
        staged.push(stage(pvd, |w| write_pvd(w, &files, &frames.steps))?);
    }
    commit(staged)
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
    super::xdmf::write_xdmf(h5, &target)?;
    Ok(vec![target])
}

// ---------------------------------------------------------------------------------
// Reading

/// The open file and its topology (/mesh), checked against N once N is known.
struct Source {
    path: PathBuf,
    file: hdf5::File,
    /// (F, 3) flattened, as stored.
    triangles: Vec<i32>,
    defects: Vec<i32>,
    /// 1 for the five-fold vertices; filled by `topology`.
    defect: Vec<u8>,
}

/// One configuration of one slot: 3N coordinates, N types, the sweep count.
struct Config {
    positions: Vec<f64>,
    types: Vec<u8>,
    step: Option<i64>,
}

/// /frames as seen for one slot.
struct Frames {
    path: PathBuf,
    slot: usize,
    count: usize,
    steps: Vec<i64>,
}

impl Source {
    fn open(path: &Path) -> Result<Source, InputError> {
        fs::metadata(path).map_err(|e| bad(path, format!("cannot read: {e}")))?;
        // Format and version are checked by the one reader of a vesica file.
        let file = super::reader::VesicaFile::open(path)?.file;
        let tri = file
            .dataset("mesh/triangles")
            .map_err(|e| bad(path, format!("not a vesica file (mesh/triangles: {e})")))?;
        let shape = tri.shape();
        if shape.len() != 2 || shape[1] != 3 || shape[0] == 0 {
            return Err(bad(
                path,
                format!("mesh/triangles has shape {shape:?}, expected (F, 3)"),
            ));
        }
        let triangles: Vec<i32> = tri
            .read_raw()
            .map_err(|e| bad(path, format!("mesh/triangles: {e}")))?;
        let defects: Vec<i32> = file
            .dataset("mesh/defects")
            .and_then(|d| d.read_raw())
            .map_err(|e| bad(path, format!("not a vesica file (mesh/defects: {e})")))?;
        Ok(Source {
            path: path.to_path_buf(),
            file,
            triangles,
            defects,
            defect: Vec::new(),
        })
    }

    fn n_triangles(&self) -> usize {
        self.triangles.len() / 3
    }

    /// Checks the mesh indices against N (from `dataset`) and builds the defect flags.
    fn topology(&mut self, n: usize, dataset: &str) -> Result<(), InputError> {
        if let Some(v) = self.triangles.iter().find(|&&v| v < 0 || v as usize >= n) {
            return Err(bad(
                &self.path,
                format!("mesh/triangles refers to vertex {v}, but {dataset} has {n} vertices"),
            ));
        }
        let mut defect = vec![0u8; n];
        for &v in &self.defects {
            if v < 0 || v as usize >= n {
                return Err(bad(
                    &self.path,
                    format!("mesh/defects refers to vertex {v}, but {dataset} has {n} vertices"),
                ));
            }
            defect[v as usize] = 1;
        }
        self.defect = defect;
        Ok(())
    }

    fn dataset(&self, name: &str) -> Result<hdf5::Dataset, InputError> {
        self.file
            .dataset(name)
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))
    }

    /// The sub-array at the leading indices `index` of dataset `name`, flattened.
    fn slab<T: hdf5::H5Type + Clone>(
        &self,
        name: &str,
        index: &[usize],
    ) -> Result<Vec<T>, InputError> {
        let ds = self.dataset(name)?;
        let mut sel: Vec<SliceOrIndex> = index.iter().map(|&i| SliceOrIndex::from(i)).collect();
        while sel.len() < ds.ndim() {
            sel.push(SliceOrIndex::from(..));
        }
        let a: ndarray::ArrayD<T> = ds
            .read_slice(Selection::from(Hyperslab::from(sel)))
            .map_err(|e| bad(&self.path, format!("{name}: {e}")))?;
        Ok(a.iter().cloned().collect())
    }

    fn final_state(&mut self, slot: usize) -> Result<Config, InputError> {
        let status = read_attr_str(&self.file, "status").unwrap_or_default();
        if status != "complete" || self.file.dataset("final/positions").is_err() {
            return Err(bad(
                &self.path,
                format!(
                    "the run is not complete (status {status:?}): it has no final state; \
                     export a stored frame instead (--frame or --all-frames)"
                ),
            ));
        }
        let shape = self.dataset("final/positions")?.shape();
        let tshape = self.dataset("final/types")?.shape();
        if shape.len() != 3 || shape[2] != 3 || tshape != shape[..2] {
            return Err(bad(
                &self.path,
                format!(
                    "final/positions {shape:?} and final/types {tshape:?} do not have \
                     the shapes (R, N, 3) and (R, N)"
                ),
            ));
        }
        let (r, n) = (shape[0], shape[1]);
        check_slot(&self.path, slot, r)?;
        self.topology(n, "final/positions")?;
        let step: Option<i64> = self
            .file
            .group("final")
            .ok()
            .and_then(|g| g.attr("step").ok())
            .and_then(|a| a.read_scalar().ok());
        let config = Config {
            positions: self.slab("final/positions", &[slot])?,
            types: self.slab("final/types", &[slot])?,
            step,
        };
        check_finite(&self.path, &config, slot, "the final state")?;
        Ok(config)
    }

    fn frames(&mut self, slot: usize) -> Result<Frames, InputError> {
        let shape = self.dataset("frames/positions")?.shape();
        let tshape = self.dataset("frames/types")?.shape();
        let steps: Vec<i64> = self
            .dataset("frames/step")?
            .read_raw()
            .map_err(|e| bad(&self.path, format!("frames/step: {e}")))?;
        if shape.len() != 4 || shape[3] != 3 || tshape.len() != 3 || tshape[1..] != shape[1..3] {
            return Err(bad(
                &self.path,
                format!(
                    "frames/positions {shape:?} and frames/types {tshape:?} do not have \
                     the shapes (K, R, N, 3) and (K, R, N)"
                ),
            ));
        }
        // A file being written may show the three series one row apart: cut to the shortest.
        let count = shape[0].min(tshape[0]).min(steps.len());
        if count == 0 {
            return Err(bad(&self.path, "no frames stored (/frames is empty)"));
        }
        let (r, n) = (shape[1], shape[2]);
        check_slot(&self.path, slot, r)?;
        self.topology(n, "frames/positions")?;
        Ok(Frames {
            path: self.path.clone(),
            slot,
            count,
            steps: steps[..count].to_vec(),
        })
    }
}

impl Frames {
    /// Frame `f` (negative from the end) as an index into /frames.
    fn index(&self, f: i64) -> Result<usize, InputError> {
        let k = self.count as i64;
        if f >= k || f < -k {
            return Err(bad(
                &self.path,
                format!(
                    "no frame {f}: the file stores {k} frame(s), 0..={} (or -{k}..=-1 from the end)",
                    k - 1
                ),
            ));
        }
        Ok(if f < 0 { (k + f) as usize } else { f as usize })
    }

    fn read(&self, src: &Source, k: usize) -> Result<Config, InputError> {
        let config = Config {
            positions: src.slab("frames/positions", &[k, self.slot])?,
            types: src.slab("frames/types", &[k, self.slot])?,
            step: Some(self.steps[k]),
        };
        check_finite(
            &self.path,
            &config,
            self.slot,
            &format!("frame {k} (step {})", self.steps[k]),
        )?;
        Ok(config)
    }
}

fn check_slot(path: &Path, slot: usize, r: usize) -> Result<(), InputError> {
    if slot >= r {
        return Err(bad(
            path,
            format!(
                "no slot {slot}: the file has {r} slot(s), 0..={}",
                r.saturating_sub(1)
            ),
        ));
    }
    Ok(())
}

fn check_finite(path: &Path, c: &Config, slot: usize, what: &str) -> Result<(), InputError> {
    if let Some(i) = c.positions.iter().position(|x| !x.is_finite()) {
        return Err(bad(
            path,
            format!(
                "{what} of slot {slot}: vertex {} has a non-finite coordinate ({}); nothing written",
                i / 3,
                c.positions[i]
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------
// Output names

fn ext_of(p: &Path) -> Option<String> {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

fn check_name(out: &Path) -> Result<(), InputError> {
    if out.file_name().is_none() || out.as_os_str().to_string_lossy().ends_with('/') {
        return Err(bad(out, "not a file name"));
    }
    Ok(())
}

fn with_ext(out: &Path, ext: &str) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

fn single_target(out: &Path, format: Format) -> Result<(PathBuf, Kind), InputError> {
    check_name(out)?;
    let e = ext_of(out);
    match (format, e.as_deref()) {
        (Format::Vtk, None) => Ok((with_ext(out, "vtp"), Kind::Vtp)),
        (Format::Vtk, Some("vtp")) => Ok((out.to_path_buf(), Kind::Vtp)),
        (Format::Vtk, Some("vtu")) => Ok((out.to_path_buf(), Kind::Vtu)),
        (Format::Vtk, Some("vtk")) => Ok((out.to_path_buf(), Kind::LegacyVtk)),
        (Format::Ply, None) => Ok((with_ext(out, "ply"), Kind::Ply)),
        (Format::Ply, Some("ply")) => Ok((out.to_path_buf(), Kind::Ply)),
        (Format::Vtk, Some(_)) => Err(bad(
            out,
            "VTK export: name the output NAME.vtp (XML PolyData), NAME.vtu (XML \
             UnstructuredGrid) or NAME.vtk (legacy)",
        )),
        (Format::Ply, Some(_)) => Err(bad(out, "PLY export: name the output NAME.ply")),
        (Format::Xdmf, _) => unreachable!("XDMF is written by export_xdmf"),
    }
}

/// The stem of a series' frame files, their kind and, for the XML kinds, the collection.
fn series_stem(out: &Path, format: Format) -> Result<(PathBuf, Kind, Option<PathBuf>), InputError> {
    check_name(out)?;
    let e = ext_of(out);
    let (stem, kind) = match (format, e.as_deref()) {
        (Format::Vtk, None) => (out.to_path_buf(), Kind::Vtp),
        (Format::Vtk, Some("vtp" | "pvd")) => (out.with_extension(""), Kind::Vtp),
        (Format::Vtk, Some("vtu")) => (out.with_extension(""), Kind::Vtu),
        (Format::Vtk, Some("vtk")) => (out.with_extension(""), Kind::LegacyVtk),
        (Format::Ply, None) => (out.to_path_buf(), Kind::Ply),
        (Format::Ply, Some("ply")) => (out.with_extension(""), Kind::Ply),
        (Format::Vtk, Some(_)) => {
            return Err(bad(
                out,
                "VTK export of all frames writes NAME.pvd and NAME_0000.vtp, ... (name the \
                 output NAME.pvd), NAME.pvd and NAME_0000.vtu, ... (NAME.vtu) or \
                 NAME_0000.vtk, ... (NAME.vtk)",
            ))
        }
        (Format::Ply, Some(_)) => {
            return Err(bad(
                out,
                "PLY export of all frames writes NAME_0000.ply, ...: name the output NAME.ply",
            ))
        }
        (Format::Xdmf, _) => unreachable!("XDMF is written by export_xdmf"),
    };
    let collection = kind.has_collection().then(|| with_ext(&stem, "pvd"));
    Ok((stem, kind, collection))
}

/// Refuses directories, and existing files unless `force`, before anything is written.
fn check_targets(targets: &[PathBuf], force: bool) -> Result<(), InputError> {
    for t in targets {
        if let Ok(m) = fs::symlink_metadata(t) {
            if m.is_dir() {
                return Err(bad(t, "is a directory"));
            }
            if !force {
                return Err(bad(
                    t,
                    "already exists (use --force to overwrite); nothing written",
                ));
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------
// Writing: temporary files renamed into place

pub(super) struct Staged {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `dest`'s content to a new temporary file beside it (synced to disk).
pub(super) fn stage(
    dest: &Path,
    body: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<Staged, InputError> {
    let cannot = |e: io::Error| bad(dest, format!("cannot write: {e}"));
    let dir = match dest.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = dest.file_name().unwrap_or_default().to_string_lossy();
    let (tmp, file) = loop {
        let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(cannot(e)),
        }
    };
    let staged = Staged {
        tmp,
        dest: dest.to_path_buf(),
        done: false,
    };
    let mut w = BufWriter::with_capacity(1 << 16, file);
    body(&mut w).map_err(cannot)?;
    let file: File = w.into_inner().map_err(|e| cannot(e.into_error()))?;
    file.sync_all().map_err(cannot)?;
    Ok(staged)
}

/// Renames every staged file into place, in order.
pub(super) fn commit(mut staged: Vec<Staged>) -> Result<Vec<PathBuf>, InputError> {
    let mut written = Vec::with_capacity(staged.len());
    for s in staged.iter_mut() {
        fs::rename(&s.tmp, &s.dest).map_err(|e| bad(&s.dest, format!("cannot write: {e}")))?;
        s.done = true;
        written.push(s.dest.clone());
    }
    if let Some(dir) = written.first().and_then(|p| p.parent()) {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(written)
}

// ---------------------------------------------------------------------------------
// Formats

/// One line for the file's comment: where the configuration came from.
fn origin_text(file: &str, slot: usize, what: &str, step: Option<i64>) -> String {
    let step = step.map(|s| format!(", step {s}")).unwrap_or_default();
    let text = format!("vesica export of {file}: slot {slot}, {what}{step}");
    // Safe inside an XML comment and on one PLY comment line.
    let mut text: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    while text.contains("--") {
        text = text.replace("--", "- -");
    }
    text
}

/// Distance of each vertex from the centroid of the configuration.
fn distances(x: &[f64]) -> Vec<f64> {
    let n = x.len() / 3;
    let mut c = [0.0f64; 3];
    for v in x.chunks_exact(3) {
        for k in 0..3 {
            c[k] += v[k];
        }
    }
    for ck in &mut c {
        *ck /= n as f64;
    }
    x.chunks_exact(3)
        .map(|v| ((v[0] - c[0]).powi(2) + (v[1] - c[1]).powi(2) + (v[2] - c[2]).powi(2)).sqrt())
        .collect()
}

fn write_config(
    w: &mut dyn Write,
    kind: Kind,
    src: &Source,
    c: &Config,
    origin: &str,
) -> io::Result<()> {
    let d = distances(&c.positions);
    match kind {
        Kind::Vtp => write_vtk_xml(w, src, c, &d, origin, false),
        Kind::Vtu => write_vtk_xml(w, src, c, &d, origin, true),
        Kind::LegacyVtk => write_legacy_vtk(w, src, c, &d, origin),
        Kind::Ply => write_ply(w, src, c, &d, origin),
    }
}

/// Numbers per line in the long one-component arrays.
const PER_LINE: usize = 12;

fn write_rows<T>(
    w: &mut dyn Write,
    indent: &str,
    values: &[T],
    per_line: usize,
    mut put: impl FnMut(&mut dyn Write, &T) -> io::Result<()>,
) -> io::Result<()> {
    for row in values.chunks(per_line) {
        w.write_all(indent.as_bytes())?;
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                w.write_all(b" ")?;
            }
            put(w, v)?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}

/// XML PolyData (`.vtp`) or, with `unstructured`, XML UnstructuredGrid (`.vtu`): the
/// same points and point data; triangles as Polys or as cells of VTK type 5.
fn write_vtk_xml(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
    unstructured: bool,
) -> io::Result<()> {
    let (n, f) = (c.types.len(), src.n_triangles());
    let ind = "          ";
    let kind = if unstructured {
        "UnstructuredGrid"
    } else {
        "PolyData"
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(w, "<!-- {origin} -->")?;
    writeln!(
        w,
        "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <{kind}>")?;
    if let Some(step) = c.step {
        // Read by VTK >= 8.2 as the dataset's time (a plain file series then animates by step).
        writeln!(w, "    <FieldData>")?;
        writeln!(
            w,
            "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{step}</DataArray>"
        )?;
        writeln!(w, "    </FieldData>")?;
    }
    if unstructured {
        writeln!(
            w,
            "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{f}\">"
        )?;
    } else {
        writeln!(
            w,
            "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{f}\">"
        )?;
    }
    writeln!(w, "      <PointData Scalars=\"type\">")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"type\" format=\"ascii\">"
    )?;
    write_rows(w, ind, &c.types, 3 * PER_LINE, |w, t| write!(w, "{t}"))?;
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"defect\" format=\"ascii\">"
    )?;
    write_rows(w, ind, &src.defect, 3 * PER_LINE, |w, t| write!(w, "{t}"))?;
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Float64\" Name=\"distance\" format=\"ascii\">"
    )?;
    write_rows(w, ind, d, 4, |w, x| write!(w, "{x:e}"))?;
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <Points>")?;
    writeln!(
        w,
        "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for v in c.positions.chunks_exact(3) {
        writeln!(w, "{ind}{:e} {:e} {:e}", v[0], v[1], v[2])?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Points>")?;
    let cells = if unstructured { "Cells" } else { "Polys" };
    writeln!(w, "      <{cells}>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for t in src.triangles.chunks_exact(3) {
        writeln!(w, "{ind}{} {} {}", t[0], t[1], t[2])?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">"
    )?;
    let offsets: Vec<usize> = (1..=f).map(|i| 3 * i).collect();
    write_rows(w, ind, &offsets, PER_LINE, |w, o| write!(w, "{o}"))?;
    writeln!(w, "        </DataArray>")?;
    if unstructured {
        writeln!(
            w,
            "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">"
        )?;
        write_rows(w, ind, &vec![VTK_TRIANGLE; f], 3 * PER_LINE, |w, t| {
            write!(w, "{t}")
        })?;
        writeln!(w, "        </DataArray>")?;
    }
    writeln!(w, "      </{cells}>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </{kind}>")?;
    writeln!(w, "</VTKFile>")?;
    Ok(())
}

/// VTK's cell type number of a triangle.
const VTK_TRIANGLE: u8 = 5;

/// Legacy ASCII VTK 4.2, `DATASET UNSTRUCTURED_GRID`: triangles as cells of type 5,
/// point data `type`, `defect` (int) and `distance` (double). The origin (with the
/// step) is the header line, cut to the 255 characters the format allows.
fn write_legacy_vtk(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
) -> io::Result<()> {
    let (n, f) = (c.types.len(), src.n_triangles());
    let header: String = origin.chars().take(255).collect();
    writeln!(w, "# vtk DataFile Version 4.2")?;
    writeln!(w, "{header}")?;
    writeln!(w, "ASCII")?;
    writeln!(w, "DATASET UNSTRUCTURED_GRID")?;
    writeln!(w, "POINTS {n} double")?;
    for v in c.positions.chunks_exact(3) {
        writeln!(w, "{:e} {:e} {:e}", v[0], v[1], v[2])?;
    }
    writeln!(w, "CELLS {f} {}", 4 * f)?;
    for t in src.triangles.chunks_exact(3) {
        writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    writeln!(w, "CELL_TYPES {f}")?;
    write_rows(w, "", &vec![VTK_TRIANGLE; f], 3 * PER_LINE, |w, t| {
        write!(w, "{t}")
    })?;
    writeln!(w, "POINT_DATA {n}")?;
    writeln!(w, "SCALARS type int 1")?;
    writeln!(w, "LOOKUP_TABLE default")?;
    write_rows(w, "", &c.types, 3 * PER_LINE, |w, t| write!(w, "{t}"))?;
    writeln!(w, "SCALARS defect int 1")?;
    writeln!(w, "LOOKUP_TABLE default")?;
    write_rows(w, "", &src.defect, 3 * PER_LINE, |w, t| write!(w, "{t}"))?;
    writeln!(w, "SCALARS distance double 1")?;
    writeln!(w, "LOOKUP_TABLE default")?;
    write_rows(w, "", d, 4, |w, x| write!(w, "{x:e}"))?;
    Ok(())
}

/// PLY vertex colours: the twelve defects red, type 0 blue-grey, any other type yellow
/// (the colours of scripts/snapshot.py).
pub const PLY_DEFECT_RGB: [u8; 3] = [220, 30, 30];
pub const PLY_HARD_RGB: [u8; 3] = [153, 168, 194];
pub const PLY_SOFT_RGB: [u8; 3] = [250, 209, 46];

fn ply_rgb(t: u8, defect: u8) -> [u8; 3] {
    if defect != 0 {
        PLY_DEFECT_RGB
    } else if t == 0 {
        PLY_HARD_RGB
    } else {
        PLY_SOFT_RGB
    }
}

fn write_ply(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
) -> io::Result<()> {
    let (n, f) = (c.types.len(), src.n_triangles());
    writeln!(w, "ply")?;
    writeln!(w, "format ascii 1.0")?;
    writeln!(w, "comment {origin}")?;
    writeln!(
        w,
        "comment type: vertex type index; defect: 1 on the five-fold vertices; distance: from the centroid"
    )?;
    writeln!(
        w,
        "comment red green blue: defects red, type 0 blue-grey, other types yellow"
    )?;
    writeln!(w, "element vertex {n}")?;
    for p in ["x", "y", "z"] {
        writeln!(w, "property double {p}")?;
    }
    for p in ["red", "green", "blue"] {
        writeln!(w, "property uchar {p}")?;
    }
    writeln!(w, "property uchar type")?;
    writeln!(w, "property uchar defect")?;
    writeln!(w, "property double distance")?;
    writeln!(w, "element face {f}")?;
    writeln!(w, "property list uchar int vertex_indices")?;
    writeln!(w, "end_header")?;
    for (i, v) in c.positions.chunks_exact(3).enumerate() {
        let [r, g, b] = ply_rgb(c.types[i], src.defect[i]);
        writeln!(
            w,
            "{:e} {:e} {:e} {r} {g} {b} {} {} {:e}",
            v[0], v[1], v[2], c.types[i], src.defect[i], d[i]
        )?;
    }
    for t in src.triangles.chunks_exact(3) {
        writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    Ok(())
}

fn xml_attr(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The ParaView collection: one DataSet per frame, timestep = the frame's sweep count,
/// file names relative to the .pvd (the frames sit beside it).
fn write_pvd(w: &mut dyn Write, files: &[PathBuf], steps: &[i64]) -> io::Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "  <Collection>")?;
    for (file, step) in files.iter().zip(steps) {
        let name = file.file_name().unwrap_or_default().to_string_lossy();
        writeln!(
            w,
            "    <DataSet timestep=\"{step}\" group=\"\" part=\"0\" file=\"{}\"/>",
            xml_attr(&name)
        )?;
    }
    writeln!(w, "  </Collection>")?;
    writeln!(w, "</VTKFile>")?;
    Ok(())
}
