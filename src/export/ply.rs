//! PLY 1.0 (ASCII or binary little-endian) with a colour, the type, the defect flag and the distance per vertex.

use std::io::{self, Write};

use super::source::{Config, Source};

/// PLY vertex colours: the twelve defects red, type 0 blue-grey, any other type yellow
/// (the colours of scripts/snapshot.py).
pub const PLY_DEFECT_RGB: [u8; 3] = [220, 30, 30];
pub const PLY_HARD_RGB: [u8; 3] = [153, 168, 194];
pub const PLY_SOFT_RGB: [u8; 3] = [250, 209, 46];

pub(super) fn ply_rgb(t: u8, defect: u8) -> [u8; 3] {
    if defect != 0 {
        PLY_DEFECT_RGB
    } else if t == 0 {
        PLY_HARD_RGB
    } else {
        PLY_SOFT_RGB
    }
}

pub(super) fn write_ply(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
) -> io::Result<()> {
    write_header(w, src, c, origin, "ascii")?;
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

/// The same elements and properties as [`write_ply`], as `binary_little_endian`.
pub(super) fn write_ply_binary(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    d: &[f64],
    origin: &str,
) -> io::Result<()> {
    write_header(w, src, c, origin, "binary_little_endian")?;
    let mut row = Vec::with_capacity(40);
    for (i, v) in c.positions.chunks_exact(3).enumerate() {
        row.clear();
        for x in v {
            row.extend_from_slice(&x.to_le_bytes());
        }
        row.extend_from_slice(&ply_rgb(c.types[i], src.defect[i]));
        row.push(c.types[i]);
        row.push(src.defect[i]);
        row.extend_from_slice(&d[i].to_le_bytes());
        w.write_all(&row)?;
    }
    for t in src.triangles.chunks_exact(3) {
        row.clear();
        row.push(3);
        for v in t {
            row.extend_from_slice(&v.to_le_bytes());
        }
        w.write_all(&row)?;
    }
    Ok(())
}

fn write_header(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    origin: &str,
    format: &str,
) -> io::Result<()> {
    let (n, f) = (c.types.len(), src.n_triangles());
    writeln!(w, "ply")?;
    writeln!(w, "format {format} 1.0")?;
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
    Ok(())
}
