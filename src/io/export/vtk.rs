//! VTK writers (XML PolyData, XML UnstructuredGrid, legacy ASCII, the .pvd collection)
//! and what every format shares: the origin comment, the distances, the dispatch.

use std::io::{self, Write};
use std::path::PathBuf;

use super::ply::write_ply;
use super::source::{Config, Source};
use super::Kind;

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
