//! VTK writers (XML PolyData, XML UnstructuredGrid, legacy ASCII, the .pvd collection)
//! and what every format shares: the origin comment, the distances, the dispatch.

use std::io::{self, Write};
use std::path::PathBuf;

use base64::Engine;

use super::ply::{write_ply, write_ply_binary};
use super::source::{Config, Source};
use super::{Encoding, Kind};

/// One line for the file's comment: where the configuration came from.
pub(super) fn origin_text(file: &str, slot: usize, what: &str, step: Option<i64>) -> String {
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
pub(super) fn distances(x: &[f64]) -> Vec<f64> {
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

pub(super) fn write_config(
    w: &mut dyn Write,
    kind: Kind,
    enc: Encoding,
    compress: bool,
    src: &Source,
    c: &Config,
    origin: &str,
) -> io::Result<()> {
    let d = distances(&c.positions);
    let binary = |unstructured| {
        let base64 = enc == Encoding::Base64;
        let packing = Packing { base64, compress };
        (unstructured, packing)
    };
    match (kind, enc) {
        (Kind::Vtp, Encoding::Ascii) => write_vtk_xml(w, src, c, &d, origin, false),
        (Kind::Vtu, Encoding::Ascii) => write_vtk_xml(w, src, c, &d, origin, true),
        (Kind::Vtp, _) => {
            let (u, p) = binary(false);
            write_vtk_xml_appended(w, src, c, &d, origin, u, p)
        }
        (Kind::Vtu, _) => {
            let (u, p) = binary(true);
            write_vtk_xml_appended(w, src, c, &d, origin, u, p)
        }
        (Kind::LegacyVtk, _) => write_legacy_vtk(w, src, c, &d, origin),
        (Kind::Ply, Encoding::Ascii) => write_ply(w, src, c, &d, origin),
        (Kind::Ply, _) => write_ply_binary(w, src, c, &d, origin),
        (Kind::Xyz, _) => unreachable!("XYZ is written by export_xyz"),
    }
}

/// How the appended data of a binary VTK XML file are packed.
#[derive(Clone, Copy)]
pub(super) struct Packing {
    /// base64 text instead of raw bytes.
    base64: bool,
    /// zlib blocks (`vtkZLibDataCompressor`).
    compress: bool,
}

/// VTK's block size for compressed arrays (vtkDataCompressor's default).
const ZLIB_BLOCK: usize = 32768;

/// One array of the appended section: its header (UInt64 words) and payload, as VTK
/// lays them out: uncompressed `[bytes]` + data; compressed `[blocks, block size, last
/// block's size, compressed size of each block...]` + the compressed blocks.
fn pack_array(data: &[u8], compress: bool) -> io::Result<(Vec<u8>, Vec<u8>)> {
    let mut header = Vec::new();
    let mut payload = Vec::new();
    if !compress {
        header.extend_from_slice(&(data.len() as u64).to_le_bytes());
        payload.extend_from_slice(data);
        return Ok((header, payload));
    }
    let blocks: Vec<&[u8]> = data.chunks(ZLIB_BLOCK).collect();
    let last = blocks.last().map_or(0, |b| b.len());
    let mut sizes = Vec::with_capacity(blocks.len());
    for b in &blocks {
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(b)?;
        let out = z.finish()?;
        sizes.push(out.len() as u64);
        payload.extend_from_slice(&out);
    }
    for v in [blocks.len() as u64, ZLIB_BLOCK as u64, last as u64]
        .into_iter()
        .chain(sizes)
    {
        header.extend_from_slice(&v.to_le_bytes());
    }
    Ok((header, payload))
}

fn le_bytes<T: Copy, const K: usize>(values: &[T], f: impl Fn(T) -> [u8; K]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * K);
    for &v in values {
        out.extend_from_slice(&f(v));
    }
    out
}

/// XML PolyData or UnstructuredGrid with every array in the appended section (raw
/// bytes or base64, optionally zlib blocks): the same arrays, names and types as
/// [`write_vtk_xml`].
pub(super) fn write_vtk_xml_appended(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
    unstructured: bool,
    packing: Packing,
) -> io::Result<()> {
    let (n, f) = (c.types.len(), src.n_triangles());
    let kind = if unstructured {
        "UnstructuredGrid"
    } else {
        "PolyData"
    };
    let types: Vec<i32> = c.types.iter().map(|&t| i32::from(t)).collect();
    let defect: Vec<i32> = src.defect.iter().map(|&t| i32::from(t)).collect();
    let offsets: Vec<i32> = (1..=f).map(|i| (3 * i) as i32).collect();
    // (section, name, VTK type, components, little-endian bytes)
    let mut arrays: Vec<(&str, &str, &str, usize, Vec<u8>)> = vec![
        (
            "PointData",
            "type",
            "Int32",
            1,
            le_bytes(&types, i32::to_le_bytes),
        ),
        (
            "PointData",
            "defect",
            "Int32",
            1,
            le_bytes(&defect, i32::to_le_bytes),
        ),
        (
            "PointData",
            "distance",
            "Float64",
            1,
            le_bytes(d, f64::to_le_bytes),
        ),
        (
            "Points",
            "Points",
            "Float64",
            3,
            le_bytes(&c.positions, f64::to_le_bytes),
        ),
        (
            "Cells",
            "connectivity",
            "Int32",
            1,
            le_bytes(&src.triangles, i32::to_le_bytes),
        ),
        (
            "Cells",
            "offsets",
            "Int32",
            1,
            le_bytes(&offsets, i32::to_le_bytes),
        ),
    ];
    if unstructured {
        arrays.push(("Cells", "types", "UInt8", 1, vec![VTK_TRIANGLE; f]));
    }
    // The appended section and each array's offset into it (bytes, or base64 characters).
    let b64 = base64::engine::general_purpose::STANDARD;
    let mut appended: Vec<u8> = Vec::new();
    let mut offset_of = Vec::with_capacity(arrays.len());
    for a in &arrays {
        offset_of.push(appended.len());
        let (header, payload) = pack_array(&a.4, packing.compress)?;
        if packing.base64 {
            // Header and data encoded separately, as VTK writes them.
            appended.extend_from_slice(b64.encode(&header).as_bytes());
            appended.extend_from_slice(b64.encode(&payload).as_bytes());
        } else {
            appended.extend_from_slice(&header);
            appended.extend_from_slice(&payload);
        }
    }
    let compressor = if packing.compress {
        " compressor=\"vtkZLibDataCompressor\""
    } else {
        ""
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(w, "<!-- {origin} -->")?;
    writeln!(
        w,
        "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>"
    )?;
    writeln!(w, "  <{kind}>")?;
    if let Some(step) = c.step {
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
    let cells = if unstructured { "Cells" } else { "Polys" };
    let mut open: Option<&str> = None;
    for (a, off) in arrays.iter().zip(&offset_of) {
        let section = if a.0 == "Cells" { cells } else { a.0 };
        if open != Some(section) {
            if let Some(s) = open {
                writeln!(w, "      </{s}>")?;
            }
            if section == "PointData" {
                writeln!(w, "      <PointData Scalars=\"type\">")?;
            } else {
                writeln!(w, "      <{section}>")?;
            }
            open = Some(section);
        }
        let comps = if a.3 > 1 {
            format!(" NumberOfComponents=\"{}\"", a.3)
        } else {
            String::new()
        };
        writeln!(
            w,
            "        <DataArray type=\"{}\" Name=\"{}\"{comps} format=\"appended\" offset=\"{off}\"/>",
            a.2, a.1
        )?;
    }
    if let Some(s) = open {
        writeln!(w, "      </{s}>")?;
    }
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </{kind}>")?;
    let encoding = if packing.base64 { "base64" } else { "raw" };
    writeln!(w, "  <AppendedData encoding=\"{encoding}\">")?;
    w.write_all(b"   _")?;
    w.write_all(&appended)?;
    writeln!(w)?;
    writeln!(w, "  </AppendedData>")?;
    writeln!(w, "</VTKFile>")?;
    Ok(())
}

/// Numbers per line in the long one-component arrays.
const PER_LINE: usize = 12;

pub(super) fn write_rows<T>(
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
pub(super) fn write_vtk_xml(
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
pub(super) fn write_legacy_vtk(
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

pub(super) fn xml_attr(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The ParaView collection: one DataSet per frame, timestep = the frame's sweep count,
/// file names relative to the .pvd (the frames sit beside it).
pub(super) fn write_pvd(w: &mut dyn Write, files: &[PathBuf], steps: &[i64]) -> io::Result<()> {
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
