//! XDMF description of a run file, for ParaView (its "XDMF Reader", Xdmf 2) and VisIt:
//! an XML file that points INTO the HDF5 datasets, so nothing is copied.
//!
//! Layout (`write_xdmf(h5, xdmf)`):
//! - one temporal collection per slot, `slot<K>`, with one triangle grid per stored
//!   frame: `<Time Value=sweep>`, the points a HyperSlab of /frames/positions
//!   (frame k, slot K), the node attributes `type` (HyperSlab of /frames/types) and
//!   `defect` (/mesh/defect_flag, 1 at the twelve five-fold vertices);
//! - when the run has a final state, a spatial collection `final` with one grid per
//!   slot, `final_slot<K>` (HyperSlabs of /final/positions and /final/types).
//!
//! The connectivity is /mesh/triangles in every grid. The HDF5 file is named relative to
//! the XDMF file's directory (so the two can move together). Only the frames that are
//! complete when the description is written are named (the three /frames series cut to
//! the shortest), so a description of a file still being written is valid for the rows
//! it names; write it again to see more. Files written before /mesh/defect_flag existed
//! get no `defect` attribute.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Component, Path, PathBuf};

use crate::error::InputError;
use crate::format::FORMAT;
use crate::os::atomic::Staged;
use crate::os::h5::read_attr_str;

fn bad(file: &Path, msg: impl std::fmt::Display) -> InputError {
    InputError(format!("{}: {msg}", file.display()))
}

/// What the description names: shapes and steps read from the file.
struct Layout {
    /// Frames complete in all three /frames series.
    frames: usize,
    steps: Vec<i64>,
    /// Dimensions of /frames/positions as stored (K may exceed `frames` while writing).
    frame_dims: Vec<usize>,
    frame_type_dims: Vec<usize>,
    slots: usize,
    n: usize,
    triangles: usize,
    defect_flag: bool,
    /// Final state present (R, N, 3).
    final_state: bool,
    type_names: String,
}

fn read_layout(h5: &Path) -> Result<Layout, InputError> {
    std::fs::metadata(h5).map_err(|e| bad(h5, format!("cannot read: {e}")))?;
    let (file, _) = crate::format::reader::open_read_only(h5)
        .map_err(|e| bad(h5, format!("cannot open as HDF5: {e}")))?;
    layout_of(&file, h5)
}

/// The layout of an open vesica file (`h5` names it in errors).
fn layout_of(file: &hdf5::File, h5: &Path) -> Result<Layout, InputError> {
    let format = read_attr_str(file, "format")
        .map_err(|_| bad(h5, "not a vesica file (no `format` attribute)"))?;
    if format != FORMAT {
        return Err(bad(h5, format!("not a vesica file (format = {format:?})")));
    }
    let shape = |name: &str| -> Result<Vec<usize>, InputError> {
        file.dataset(name)
            .map(|d| d.shape())
            .map_err(|e| bad(h5, format!("{name}: {e}")))
    };
    let tri = shape("mesh/triangles")?;
    let pos = shape("frames/positions")?;
    let typ = shape("frames/types")?;
    let steps: Vec<i64> = file
        .dataset("frames/step")
        .and_then(|d| d.read_raw())
        .map_err(|e| bad(h5, format!("frames/step: {e}")))?;
    if tri.len() != 2 || tri[1] != 3 {
        return Err(bad(
            h5,
            format!("mesh/triangles has shape {tri:?}, expected (F, 3)"),
        ));
    }
    if pos.len() != 4 || pos[3] != 3 || typ.len() != 3 || typ[1..] != pos[1..3] {
        return Err(bad(
            h5,
            format!(
                "frames/positions {pos:?} and frames/types {typ:?} do not have the shapes \
                 (K, R, N, 3) and (K, R, N)"
            ),
        ));
    }
    let (slots, n) = (pos[1], pos[2]);
    let frames = pos[0].min(typ[0]).min(steps.len());
    let defect_flag = match file.dataset("mesh/defect_flag") {
        Ok(d) if d.shape() == [n] => true,
        Ok(d) => {
            return Err(bad(
                h5,
                format!(
                    "mesh/defect_flag has shape {:?}, expected ({n},)",
                    d.shape()
                ),
            ))
        }
        Err(_) => false,
    };
    let final_state = match (file.dataset("final/positions"), file.dataset("final/types")) {
        (Ok(p), Ok(t)) => p.shape() == [slots, n, 3] && t.shape() == [slots, n],
        _ => false,
    };
    Ok(Layout {
        frames,
        steps: steps[..frames].to_vec(),
        frame_dims: pos,
        frame_type_dims: typ,
        slots,
        n,
        triangles: tri[0],
        defect_flag,
        final_state,
        type_names: read_attr_str(file, "type_names").unwrap_or_default(),
    })
}

/// `h5` as seen from the directory of `xdmf`: a relative path when both resolve, else
/// the absolute path of `h5`.
fn relative_to(h5: &Path, xdmf: &Path) -> Result<PathBuf, InputError> {
    let h5_abs = h5
        .canonicalize()
        .map_err(|e| bad(h5, format!("cannot resolve: {e}")))?;
    let dir = match xdmf.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let dir_abs = dir
        .canonicalize()
        .map_err(|e| bad(xdmf, format!("cannot write into {}: {e}", dir.display())))?;
    let a: Vec<Component> = h5_abs.components().collect();
    let b: Vec<Component> = dir_abs.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return Ok(h5_abs);
    }
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &a[common..] {
        rel.push(c.as_os_str());
    }
    Ok(rel)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn dims(d: &[usize]) -> String {
    d.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// A HyperSlab of the HDF5 dataset `path` (dims `src`): index `lead` on the leading axes,
/// everything of the others. `number`, `precision`: Xdmf's type of the dataset.
fn hyperslab(
    out: &mut String,
    indent: &str,
    h5: &str,
    (path, src, lead): (&str, &[usize], &[usize]),
    (number, precision): (&str, u8),
) {
    let rank = src.len();
    let start: Vec<usize> = (0..rank)
        .map(|i| lead.get(i).copied().unwrap_or(0))
        .collect();
    let count: Vec<usize> = (0..rank)
        .map(|i| if i < lead.len() { 1 } else { src[i] })
        .collect();
    let _ = writeln!(
        out,
        "{indent}<DataItem ItemType=\"HyperSlab\" Dimensions=\"{}\" Type=\"HyperSlab\">",
        dims(&count)
    );
    let _ = writeln!(
        out,
        "{indent}  <DataItem Dimensions=\"3 {rank}\" Format=\"XML\">{} {} {}</DataItem>",
        dims(&start),
        dims(&vec![1; rank]),
        dims(&count)
    );
    let _ = writeln!(
        out,
        "{indent}  <DataItem Dimensions=\"{}\" NumberType=\"{number}\" Precision=\"{precision}\" Format=\"HDF\">{h5}:/{path}</DataItem>",
        dims(src)
    );
    let _ = writeln!(out, "{indent}</DataItem>");
}

/// One triangle grid: topology, points and node attributes.
fn grid(
    out: &mut String,
    l: &Layout,
    h5: &str,
    name: &str,
    time: Option<i64>,
    positions: (&str, &[usize], &[usize]),
    types: (&str, &[usize], &[usize]),
) {
    let i = "      ";
    let _ = writeln!(out, "    <Grid Name=\"{name}\" GridType=\"Uniform\">");
    if let Some(t) = time {
        let _ = writeln!(out, "{i}<Time Value=\"{t}\"/>");
    }
    let _ = writeln!(
        out,
        "{i}<Topology TopologyType=\"Triangle\" NumberOfElements=\"{}\">",
        l.triangles
    );
    let _ = writeln!(
        out,
        "{i}  <DataItem Dimensions=\"{} 3\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">{h5}:/mesh/triangles</DataItem>",
        l.triangles
    );
    let _ = writeln!(out, "{i}</Topology>");
    let _ = writeln!(out, "{i}<Geometry GeometryType=\"XYZ\">");
    hyperslab(out, &format!("{i}  "), h5, positions, ("Float", 8));
    let _ = writeln!(out, "{i}</Geometry>");
    let _ = writeln!(
        out,
        "{i}<Attribute Name=\"type\" AttributeType=\"Scalar\" Center=\"Node\">"
    );
    hyperslab(out, &format!("{i}  "), h5, types, ("UChar", 1));
    let _ = writeln!(out, "{i}</Attribute>");
    if l.defect_flag {
        let _ = writeln!(
            out,
            "{i}<Attribute Name=\"defect\" AttributeType=\"Scalar\" Center=\"Node\">"
        );
        let _ = writeln!(
            out,
            "{i}  <DataItem Dimensions=\"{}\" NumberType=\"UChar\" Precision=\"1\" Format=\"HDF\">{h5}:/mesh/defect_flag</DataItem>",
            l.n
        );
        let _ = writeln!(out, "{i}</Attribute>");
    }
    let _ = writeln!(out, "    </Grid>");
}

fn render(l: &Layout, h5_ref: &str, source_name: &str) -> String {
    let mut out = String::new();
    let h5 = xml_escape(h5_ref);
    let _ = writeln!(out, "<?xml version=\"1.0\" ?>");
    let comment = format!(
        "vesica run {source_name}: {} frame(s) of {} slot(s), N = {}, types {}; time = sweep",
        l.frames, l.slots, l.n, l.type_names
    )
    .replace("--", "- -");
    let _ = writeln!(out, "<!-- {} -->", xml_escape(&comment));
    let _ = writeln!(out, "<Xdmf Version=\"2.0\">");
    let _ = writeln!(out, "  <Domain>");
    for s in 0..l.slots {
        let _ = writeln!(
            out,
            "  <Grid Name=\"slot{s}\" GridType=\"Collection\" CollectionType=\"Temporal\">"
        );
        for k in 0..l.frames {
            grid(
                &mut out,
                l,
                &h5,
                &format!("slot{s}_frame{k}"),
                Some(l.steps[k]),
                ("frames/positions", &l.frame_dims, &[k, s]),
                ("frames/types", &l.frame_type_dims, &[k, s]),
            );
        }
        let _ = writeln!(out, "  </Grid>");
    }
    if l.final_state {
        let _ = writeln!(
            out,
            "  <Grid Name=\"final\" GridType=\"Collection\" CollectionType=\"Spatial\">"
        );
        let pdims = [l.slots, l.n, 3];
        let tdims = [l.slots, l.n];
        for s in 0..l.slots {
            grid(
                &mut out,
                l,
                &h5,
                &format!("final_slot{s}"),
                None,
                ("final/positions", &pdims, &[s]),
                ("final/types", &tdims, &[s]),
            );
        }
        let _ = writeln!(out, "  </Grid>");
    }
    let _ = writeln!(out, "  </Domain>");
    let _ = writeln!(out, "</Xdmf>");
    out
}

/// Writes `xdmf`, an XDMF 2 description of the vesica file `h5` pointing into its
/// datasets (module doc). Atomic: a temporary file renamed into place; an existing
/// `xdmf` is replaced. Errors name the file and the problem.
pub fn write_xdmf(h5: &Path, xdmf: &Path) -> Result<(), InputError> {
    let text = describe(h5, h5, xdmf)?;
    let cannot = |e: io::Error| InputError(format!("{}: cannot write: {e}", xdmf.display()));
    let mut staged = Staged::new();
    staged
        .add(xdmf, |w: &mut dyn Write| w.write_all(text.as_bytes()))
        .map_err(cannot)?;
    staged.commit().map_err(cannot)?;
    Ok(())
}

/// The XDMF text for `xdmf` describing the layout of `source` under the name `named`
/// (the same file, or the finish stage's copy of it that becomes `named`).
pub fn describe(source: &Path, named: &Path, xdmf: &Path) -> Result<String, InputError> {
    if xdmf.file_name().is_none() || xdmf.as_os_str().to_string_lossy().ends_with('/') {
        return Err(bad(xdmf, "not a file name"));
    }
    if xdmf.is_dir() {
        return Err(bad(xdmf, "is a directory"));
    }
    let layout = read_layout(source)?;
    let rel = relative_to(named, xdmf)?;
    let rel = rel.to_str().ok_or_else(|| {
        bad(
            named,
            "the path is not valid UTF-8, which an XDMF file cannot name",
        )
    })?;
    let name = named
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(render(&layout, rel, &name))
}

/// Rewrites `xdmf` (atomically) for the frames an open file holds: what the writer
/// does after each checkpoint's flush, so the description beside a run exists from its
/// first frame on and grows with it. `h5` is the file's path.
pub fn write_live(file: &hdf5::File, h5: &Path, xdmf: &Path) -> Result<(), InputError> {
    let layout = layout_of(file, h5)?;
    let rel = relative_to(h5, xdmf)?;
    let rel = rel.to_str().ok_or_else(|| {
        bad(
            h5,
            "the path is not valid UTF-8, which an XDMF file cannot name",
        )
    })?;
    let name = h5
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = render(&layout, rel, &name);
    crate::os::atomic::write_atomically_fixed(xdmf, |w| w.write_all(text.as_bytes()))
        .map_err(|e| InputError(format!("{}: cannot write: {e}", xdmf.display())))
}

/// The XDMF file written beside an output: `OUT.h5` -> `OUT.xdmf`.
pub fn xdmf_path(h5: &Path) -> PathBuf {
    h5.with_extension("xdmf")
}
