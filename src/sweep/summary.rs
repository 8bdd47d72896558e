//! The summary: one row per point, read from its output file (final energies per
//! vertex, the shape analysis of slot 0), written as `DIR/summary.csv` and
//! `DIR/summary.h5` (layout: docs/format.md, "The sweep summary"), each replaced
//! atomically (`crate::os::atomic`).

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;

use super::disk::{inspect, status_word};
use super::{Action, PointReport, Sweep};
use crate::error::RunError;
use crate::model::TERM_NAMES;
use crate::os::atomic::{write_atomically, TempFile};
use crate::os::h5::{attr, attr_str, attr_vec, write_array};

/// The format attribute of `summary.h5`.
pub const SUMMARY_FORMAT: &str = "vesica-sweep-summary";

/// The fixed columns after the grid keys (the CSV header and the HDF5 dataset names).
pub const SUMMARY_COLUMNS: [&str; 14] = [
    "output",
    "status",
    "energy_per_vertex",
    "stretch_per_vertex",
    "bend_per_vertex",
    "line_tension_per_vertex",
    "pressure_per_vertex",
    "wall_seconds",
    "asphericity",
    "reduced_volume",
    "facet_count",
    "large_facet_count",
    "shape_class",
    "error",
];

/// The summary's column names: `index`, `seed` (unless a grid key), the grid keys,
/// then `SUMMARY_COLUMNS`.
pub fn summary_columns(keys: &[String]) -> Vec<String> {
    let mut c = vec!["index".to_string()];
    if !keys.iter().any(|k| k == "seed") {
        c.push("seed".into());
    }
    c.extend(keys.iter().cloned());
    c.extend(SUMMARY_COLUMNS.iter().map(|s| s.to_string()));
    c
}

/// The summary row of point `i`, from its output file (the point's scene is parsed only
/// when the file exists: to tell a complete point of another scene).
pub(super) fn read_row(sweep: &Sweep, i: usize, dir: &Path, action: Action) -> PointReport {
    let output = dir.join(sweep.file_name(i));
    let mut row = PointReport {
        index: i,
        values: sweep.values(i),
        seed: sweep.seed(i),
        output: output.clone(),
        action,
        status: "missing".into(),
        energy_per_vertex: f64::NAN,
        terms_per_vertex: [f64::NAN; 4],
        wall_seconds: f64::NAN,
        asphericity: f64::NAN,
        reduced_volume: f64::NAN,
        facet_count: None,
        large_facet_count: None,
        shape_class: String::new(),
        error: None,
    };
    if !output.exists() {
        return row;
    }
    match sweep.point(i) {
        Ok(p) => row.status = status_word(inspect(&output, &p.scene.scene)),
        Err(e) => {
            // Only possible for a point another task ran (this call checked its own).
            row.status = "invalid".into();
            row.error = Some(e.to_string());
            return row;
        }
    }
    if row.complete() {
        match read_energies(&output) {
            Ok((e, terms, wall)) => {
                row.energy_per_vertex = e;
                row.terms_per_vertex = terms;
                row.wall_seconds = wall;
                if let Some(a) = shape_analysis(&output) {
                    row.asphericity = a.asphericity;
                    row.reduced_volume = a.reduced_volume;
                    row.facet_count = Some(a.facet_count);
                    row.large_facet_count = Some(a.large_facet_count);
                    row.shape_class = a.shape_class;
                }
            }
            Err(e) => {
                row.status = "unreadable".into();
                row.error = Some(format!("{}: {e}", output.display()));
            }
        }
    }
    row
}

/// The analysis of a point's final state (slot 0): read from the file's /analysis when
/// an earlier pass stored it, else measured now and stored (once, so a later pass
/// leaves the file untouched). None if the analysis fails.
fn shape_analysis(output: &Path) -> Option<crate::analysis::Report> {
    crate::format::analysis::read_report(output, 0)
        .or_else(|_| crate::format::analysis::analyze_file(output, 0, true))
        .ok()
}

/// Whether `path` is a sweep summary (its `format` attribute).
pub(super) fn is_summary(path: &Path) -> bool {
    hdf5::File::open(path).is_ok_and(|f| {
        crate::os::h5::read_attr_str(&f, "format").ok().as_deref() == Some(SUMMARY_FORMAT)
    })
}

/// Slot 0's final total energy and each term's, per vertex, and the wall time.
fn read_energies(path: &Path) -> hdf5::Result<(f64, [f64; 4], f64)> {
    let f = crate::format::reader::VesicaFile::open(path)
        .map_err(|e| hdf5::Error::from(e.0))?
        .file;
    let n: i64 = f.attr("n_vertices")?.read_scalar()?;
    let n = n as f64;
    let slot0 = |name: &str| -> hdf5::Result<Option<f64>> {
        match f.dataset(&format!("final/energy/{name}")) {
            Ok(ds) => Ok(ds.read_raw::<f64>()?.first().copied()),
            Err(_) => Ok(None),
        }
    };
    let total = slot0("total")?.ok_or_else(|| hdf5::Error::from("no final/energy/total"))?;
    let mut terms = [0.0; 4];
    for (k, name) in TERM_NAMES.iter().enumerate() {
        // A term the scene leaves out contributes exactly 0.
        terms[k] = slot0(name)?.unwrap_or(0.0) / n;
    }
    let wall: f64 = f.attr("wall_seconds")?.read_scalar()?;
    Ok((total / n, terms, wall))
}

/// A value as a table cell: strings bare, everything else as TOML.
fn cell_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A float cell: empty for NaN; the shortest text that reads back to the same value,
/// in exponent form outside [1e-5, 1e16) (`8.4e-7`, not `0.00000084`; never hundreds
/// of digits).
fn num(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn count(x: Option<u64>) -> String {
    x.map_or(String::new(), |c| c.to_string())
}

fn output_name(r: &PointReport) -> String {
    r.output
        .file_name()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned())
}

/// The CSV's header line (no newline): how a sweep knows its own summary.
pub(super) fn csv_header(keys: &[String]) -> String {
    summary_columns(keys)
        .iter()
        .map(|c| csv_cell(c))
        .collect::<Vec<_>>()
        .join(",")
}

/// The CSV text: a header line, then one line per row.
fn csv_text(sweep: &Sweep, rows: &[PointReport]) -> String {
    let seed_col = !sweep.keys.iter().any(|k| k == "seed");
    let line = |cells: Vec<String>| {
        let mut l = cells
            .iter()
            .map(|c| csv_cell(c))
            .collect::<Vec<_>>()
            .join(",");
        l.push('\n');
        l
    };
    let mut text = line(summary_columns(&sweep.keys));
    for r in rows {
        let mut cells = vec![r.index.to_string()];
        if seed_col {
            cells.push(r.seed.to_string());
        }
        cells.extend(r.values.iter().map(cell_text));
        cells.push(output_name(r));
        cells.push(r.status.clone());
        cells.push(num(r.energy_per_vertex));
        cells.extend(r.terms_per_vertex.iter().map(|&x| num(x)));
        cells.push(num(r.wall_seconds));
        cells.push(num(r.asphericity));
        cells.push(num(r.reduced_volume));
        cells.push(count(r.facet_count));
        cells.push(count(r.large_facet_count));
        cells.push(r.shape_class.clone());
        cells.push(r.error.clone().unwrap_or_default());
        text.push_str(&line(cells));
    }
    text
}

/// Writes `dir/summary.csv` and `dir/summary.h5`, each atomically.
pub(super) fn write_summary(
    sweep: &Sweep,
    dir: &Path,
    rows: &[PointReport],
) -> Result<(PathBuf, PathBuf), RunError> {
    let csv = dir.join("summary.csv");
    let h5 = dir.join("summary.h5");
    let fail = |p: &Path, e: &dyn fmt::Display| {
        RunError::Failed(format!("{}: cannot write the summary: {e}", p.display()))
    };
    let text = csv_text(sweep, rows);
    write_atomically(&csv, |f| f.write_all(text.as_bytes())).map_err(|e| fail(&csv, &e))?;
    let tmp = TempFile::beside(&h5);
    write_summary_h5(tmp.path(), sweep, rows).map_err(|e| fail(&h5, &e))?;
    tmp.persist(&h5).map_err(|e| fail(&h5, &e))?;
    Ok((csv, h5))
}

fn vlen(s: &str) -> hdf5::Result<VarLenUnicode> {
    s.replace('\0', " ")
        .parse()
        .map_err(|e| hdf5::Error::from(format!("{s:?}: {e:?}")))
}

fn write_strings(g: &hdf5::Group, name: &str, v: &[String]) -> hdf5::Result<()> {
    let data = v
        .iter()
        .map(|s| vlen(s))
        .collect::<hdf5::Result<Vec<_>>>()?;
    write_array(g, name, &[data.len()], &data)
}

fn write_summary_h5(path: &Path, sweep: &Sweep, rows: &[PointReport]) -> hdf5::Result<()> {
    let seed_col = !sweep.keys.iter().any(|k| k == "seed");
    let f = hdf5::File::create(path)?;
    let n = rows.len();
    attr_str(&f, "format", SUMMARY_FORMAT)?;
    attr(&f, "format_version", 1i64)?;
    attr_str(&f, "program_version", env!("CARGO_PKG_VERSION"))?;
    attr_str(&f, "sweep_file", &sweep.file.display().to_string())?;
    attr_str(&f, "base_scene", &sweep.base.display().to_string())?;
    attr_str(&f, "set", &sweep.set.join("\n"))?;
    attr(&f, "n_points", n as i64)?;
    let cols = summary_columns(&sweep.keys)
        .iter()
        .map(|c| vlen(c))
        .collect::<hdf5::Result<Vec<_>>>()?;
    attr_vec(&f, "columns", &cols)?;
    let keys = sweep
        .keys
        .iter()
        .map(|c| vlen(c))
        .collect::<hdf5::Result<Vec<_>>>()?;
    attr_vec(&f, "grid_keys", &keys)?;

    let idx: Vec<i64> = rows.iter().map(|r| r.index as i64).collect();
    write_array(&f, "index", &[n], &idx)?;
    if seed_col {
        let s: Vec<u64> = rows.iter().map(|r| r.seed).collect();
        write_array(&f, "seed", &[n], &s)?;
    }
    for (j, key) in sweep.keys.iter().enumerate() {
        let vals: Vec<&toml::Value> = rows.iter().map(|r| &r.values[j]).collect();
        if vals.iter().all(|v| v.is_integer()) {
            let d: Vec<i64> = vals.iter().map(|v| v.as_integer().unwrap()).collect();
            write_array(&f, key, &[n], &d)?;
        } else if vals.iter().all(|v| v.is_integer() || v.is_float()) {
            let d: Vec<f64> = vals
                .iter()
                .map(|v| {
                    v.as_float()
                        .unwrap_or_else(|| v.as_integer().unwrap() as f64)
                })
                .collect();
            write_array(&f, key, &[n], &d)?;
        } else {
            let d: Vec<String> = vals.iter().map(|v| cell_text(v)).collect();
            write_strings(&f, key, &d)?;
        }
    }
    let strings = |get: &dyn Fn(&PointReport) -> String| rows.iter().map(get).collect::<Vec<_>>();
    let floats = |get: &dyn Fn(&PointReport) -> f64| rows.iter().map(get).collect::<Vec<_>>();
    // Counts: -1 where the point has no analysis.
    let counts = |get: &dyn Fn(&PointReport) -> Option<u64>| {
        rows.iter()
            .map(|r| get(r).map_or(-1, |c| c as i64))
            .collect::<Vec<i64>>()
    };
    write_strings(&f, "output", &strings(&output_name))?;
    write_strings(&f, "status", &strings(&|r| r.status.clone()))?;
    write_array(
        &f,
        "energy_per_vertex",
        &[n],
        &floats(&|r| r.energy_per_vertex),
    )?;
    for (k, name) in TERM_NAMES.iter().enumerate() {
        let t = floats(&|r| r.terms_per_vertex[k]);
        write_array(&f, &format!("{name}_per_vertex"), &[n], &t)?;
    }
    write_array(&f, "wall_seconds", &[n], &floats(&|r| r.wall_seconds))?;
    // From the shape analysis of each point's slot 0 (`vesica analyze`).
    write_array(&f, "asphericity", &[n], &floats(&|r| r.asphericity))?;
    write_array(&f, "reduced_volume", &[n], &floats(&|r| r.reduced_volume))?;
    write_array(&f, "facet_count", &[n], &counts(&|r| r.facet_count))?;
    write_array(
        &f,
        "large_facet_count",
        &[n],
        &counts(&|r| r.large_facet_count),
    )?;
    write_strings(&f, "shape_class", &strings(&|r| r.shape_class.clone()))?;
    write_strings(
        &f,
        "error",
        &strings(&|r| r.error.clone().unwrap_or_default()),
    )?;
    f.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_cells_are_short_and_exact() {
        for (x, text) in [
            (0.0, "0"),
            (0.0016701699666, "0.0016701699666"),
            (8.415852837352925e-7, "8.415852837352925e-7"),
            (1e-300, "1e-300"),
            (3.5e20, "3.5e20"),
            (-2.5e-9, "-2.5e-9"),
            (12.0, "12"),
        ] {
            assert_eq!(num(x), text);
            assert_eq!(text.parse::<f64>().unwrap(), x);
        }
        assert_eq!(num(f64::NAN), "");
        assert_eq!(num(f64::INFINITY), "inf");
    }

    #[test]
    fn csv_cells_are_quoted_when_needed() {
        assert_eq!(csv_cell("a,b"), "\"a,b\"");
        assert_eq!(csv_cell("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_cell("plain"), "plain");
    }
}
