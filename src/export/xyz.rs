//! Extended XYZ (the format of ASE's `extxyz` and OVITO's XYZ reader): per frame the
//! vertex count, one comment line of `key=value` pairs, then one line per vertex.

use std::io::{self, Write};

use super::source::{Config, Source};
use super::vtk::{distances, origin_text};

/// The `species` column: a stand-in chemical symbol per vertex type index (type 0 H,
/// 1 He, ...; X beyond the list). ASE reads only element symbols there; the real type
/// names are in the comment line's `type_names` and the index in `vertex_type`.
pub const XYZ_SPECIES: [&str; 18] = [
    "H", "He", "Li", "Be", "B", "C", "N", "O", "F", "Ne", "Na", "Mg", "Al", "Si", "P", "S", "Cl",
    "Ar",
];

/// The value of a `key="..."` pair: no quotes, backslashes or line breaks inside.
fn quoted(s: &str) -> String {
    let clean: String = s
        .chars()
        .map(|c| {
            if c == '"' || c == '\\' || c.is_control() {
                ' '
            } else {
                c
            }
        })
        .collect();
    format!("\"{clean}\"")
}

/// One frame (`frame = None`: the final state).
pub(super) fn write_xyz_frame(
    w: &mut dyn Write,
    src: &Source,
    c: &Config,
    file: &str,
    slot: usize,
    frame: Option<usize>,
    type_names: &str,
) -> io::Result<()> {
    let n = c.types.len();
    let d = distances(&c.positions);
    let what = match frame {
        Some(k) => format!("frame {k}"),
        None => "final state".to_string(),
    };
    writeln!(w, "{n}")?;
    write!(
        w,
        "Properties=species:S:1:pos:R:3:vertex_type:I:1:defect:I:1:distance:R:1 pbc=\"F F F\" slot={slot}"
    )?;
    if let Some(k) = frame {
        write!(w, " frame={k}")?;
    }
    if let Some(step) = c.step {
        write!(w, " step={step}")?;
    }
    writeln!(
        w,
        " type_names={} origin={}",
        quoted(type_names),
        quoted(&origin_text(file, slot, &what, c.step))
    )?;
    for (i, v) in c.positions.chunks_exact(3).enumerate() {
        let t = c.types[i];
        let sp = XYZ_SPECIES.get(usize::from(t)).copied().unwrap_or("X");
        writeln!(
            w,
            "{sp} {:e} {:e} {:e} {t} {} {:e}",
            v[0], v[1], v[2], src.defect[i], d[i]
        )?;
    }
    Ok(())
}
