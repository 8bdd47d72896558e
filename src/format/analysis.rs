//! The storage of shape analyses in a vesica file: [`analyze_file`] reads a slot's final
//! configuration, analyses it (`crate::analysis`, pure) and stores the
//! [`Report`] under `/analysis/slot<K>` (layout: docs/format.md, "/analysis");
//! [`read_report`] reads it back.

use std::fmt;
use std::path::Path;

use crate::analysis::{analyze, AnalysedRun, Report};
use crate::error::InputError;
use crate::mesh::{Mesh, MAX_P_PLUS_Q};
use crate::os::h5::{attr, attr_str, read_attr_str, write_array};

fn bad(file: &Path, msg: impl fmt::Display) -> InputError {
    InputError(format!("{}: {msg}", file.display()))
}

/// Reads slot `slot`'s final configuration from a complete vesica file, analyses it
/// and, with `write`, stores the report under `/analysis/slot<slot>` (replacing an
/// earlier analysis of that slot). A run that is not complete (being written,
/// interrupted, killed) has no final state: its last stored frame is analysed instead
/// (the report's source says which) and nothing is written into the file.
pub fn analyze_file(path: &Path, slot: usize, write: bool) -> Result<Report, InputError> {
    let vf = crate::format::reader::VesicaFile::open(path)?;
    let complete = vf.status == crate::format::Status::Complete && !vf.live.written;
    let (stored, from_frame) = if complete {
        (vf.read_slot(slot)?, None)
    } else {
        let (c, k, step) = vf.read_last_frame(slot)?;
        (c, Some((k, step)))
    };
    let (x, types) = (stored.x, stored.types);
    let write = write && from_frame.is_none();
    let (info, p, q) = {
        let f = vf.file;
        let int = |name: &str| -> Result<i64, InputError> {
            f.attr(name)
                .and_then(|a| a.read_scalar::<i64>())
                .map_err(|e| bad(path, format!("attribute {name}: {e}")))
        };
        let (p, q) = (int("mesh_p")?, int("mesh_q")?);
        if p < 0 || q < 0 || p + q == 0 || p + q > MAX_P_PLUS_Q as i64 {
            return Err(bad(
                path,
                format!("mesh_p, mesh_q = ({p}, {q}): not a mesh"),
            ));
        }
        let gamma = f.attr("gamma").and_then(|a| a.read_scalar::<f64>()).ok();
        let bend = read_attr_str(&f, "bend").ok();
        let theta_c_deg = f
            .attr("theta_c_deg")
            .and_then(|a| a.read_scalar::<f64>())
            .ok();
        (
            AnalysedRun {
                source: match from_frame {
                    None => path.display().to_string(),
                    Some((k, step)) => format!(
                        "{} (frame {k}, sweep {step}: the run is {}, not complete; nothing \
                         written)",
                        path.display(),
                        if vf.live.written {
                            "being written"
                        } else {
                            vf.status.as_str()
                        }
                    ),
                },
                slot,
                gamma,
                bend,
                theta_c_deg,
            },
            p as u32,
            q as u32,
        )
    };
    let mesh = Mesh::icosadeltahedron(p, q);
    if mesh.n_vertices() != x.len() {
        return Err(bad(
            path,
            format!(
                "the configuration has {} vertices; the ({p},{q}) mesh has {}",
                x.len(),
                mesh.n_vertices()
            ),
        ));
    }
    let report = analyze(&mesh, &x, &types, &info);
    if write {
        // Never into a file that a writer holds (it cannot be, once it is complete).
        crate::os::lock::refuse_if_held(path)?;
        write_report(path, &report).map_err(|e| bad(path, format!("writing /analysis: {e}")))?;
    }
    Ok(report)
}

/// Name of a slot's group under /analysis.
pub fn group_name(slot: usize) -> String {
    format!("slot{slot}")
}

/// Stores `report` in `/analysis/slot<K>` (K = report.slot), replacing that group.
/// Scalars and strings become attributes of the group, vectors datasets; `None` fields
/// are left out.
pub fn write_report(path: &Path, report: &Report) -> hdf5::Result<()> {
    let f = hdf5::File::open_rw(path)?;
    let top = match f.group("analysis") {
        Ok(g) => g,
        Err(_) => f.create_group("analysis")?,
    };
    let name = group_name(report.slot as usize);
    if top.link_exists(&name) {
        top.unlink(&name)?;
    }
    let g = top.create_group(&name)?;
    let value = serde_json::to_value(report).map_err(|e| hdf5::Error::from(e.to_string()))?;
    let serde_json::Value::Object(fields) = value else {
        unreachable!("a Report serializes to an object")
    };
    for (key, v) in fields {
        use serde_json::Value as J;
        match v {
            J::Null => {}
            J::Bool(b) => attr(&g, &key, b)?,
            J::String(s) => attr_str(&g, &key, &s)?,
            J::Number(x) => match x.as_u64() {
                Some(u) => attr(&g, &key, u)?,
                None => attr(&g, &key, x.as_f64().unwrap())?,
            },
            J::Array(items) => {
                let rows = items.len();
                let cols = match items.first() {
                    Some(J::Array(r)) => Some(r.len()),
                    _ => None,
                };
                let flat: Vec<&serde_json::Number> = items
                    .iter()
                    .flat_map(|i| match i {
                        J::Array(r) => r.iter().collect::<Vec<_>>(),
                        other => vec![other],
                    })
                    .map(|n| match n {
                        J::Number(n) => n,
                        _ => unreachable!("report vectors hold numbers"),
                    })
                    .collect();
                let shape: Vec<usize> = match cols {
                    Some(c) => vec![rows, c],
                    None => vec![rows],
                };
                // Integer vectors are stored as uint32 or uint64 by field type: the
                // integer fields are the defect indices (u32) and counts (u64).
                if !flat.is_empty() && flat.iter().all(|n| n.is_u64()) {
                    if key == "defect_indices" {
                        let d: Vec<u32> = flat.iter().map(|n| n.as_u64().unwrap() as u32).collect();
                        write_array(&g, &key, &shape, &d)?;
                    } else {
                        let d: Vec<u64> = flat.iter().map(|n| n.as_u64().unwrap()).collect();
                        write_array(&g, &key, &shape, &d)?;
                    }
                } else if flat.is_empty() && INTEGER_VECTORS.contains(&key.as_str()) {
                    write_array::<u64>(&g, &key, &shape, &[])?;
                } else {
                    let d: Vec<f64> = flat.iter().map(|n| n.as_f64().unwrap()).collect();
                    write_array(&g, &key, &shape, &d)?;
                }
            }
            J::Object(_) => unreachable!("the report is flat"),
        }
    }
    Ok(())
}

const INTEGER_VECTORS: &[&str] = &["defect_indices", "dihedral_counts", "facet_sizes"];

/// Reads back a report stored by [`write_report`] / [`analyze_file`].
pub fn read_report(path: &Path, slot: usize) -> Result<Report, InputError> {
    use hdf5::types::{TypeDescriptor as T, VarLenUnicode};
    use serde_json::Value as J;
    let (f, _) = crate::format::reader::open_read_only(path)
        .map_err(|e| bad(path, format!("cannot open as HDF5: {e}")))?;
    let name = format!("analysis/{}", group_name(slot));
    let g = f.group(&name).map_err(|_| {
        bad(
            path,
            format!("no /{name}: run `vesica analyze` with writing"),
        )
    })?;
    let err = |e: hdf5::Error| bad(path, format!("/{name}: {e}"));
    let mut obj = serde_json::Map::new();
    for key in g.attr_names().map_err(err)? {
        let a = g.attr(&key).map_err(err)?;
        let v = match a.dtype().and_then(|t| t.to_descriptor()).map_err(err)? {
            T::Boolean => J::Bool(a.read_scalar::<bool>().map_err(err)?),
            T::Unsigned(_) => J::from(a.read_scalar::<u64>().map_err(err)?),
            T::Integer(_) => J::from(a.read_scalar::<i64>().map_err(err)?),
            T::Float(_) => float(a.read_scalar::<f64>().map_err(err)?),
            T::VarLenUnicode => J::String(
                a.read_scalar::<VarLenUnicode>()
                    .map_err(err)?
                    .as_str()
                    .to_string(),
            ),
            other => {
                return Err(bad(
                    path,
                    format!("/{name}/{key}: unexpected type {other:?}"),
                ))
            }
        };
        obj.insert(key, v);
    }
    for key in g.member_names().map_err(err)? {
        let ds = g.dataset(&key).map_err(err)?;
        let shape = ds.shape();
        let values: Vec<J> = match ds.dtype().and_then(|t| t.to_descriptor()).map_err(err)? {
            T::Unsigned(_) | T::Integer(_) => ds
                .read_raw::<u64>()
                .map_err(err)?
                .into_iter()
                .map(J::from)
                .collect(),
            _ => ds
                .read_raw::<f64>()
                .map_err(err)?
                .into_iter()
                .map(float)
                .collect(),
        };
        let v = if shape.len() == 2 {
            J::Array(
                values
                    .chunks(shape[1].max(1))
                    .map(|c| J::Array(c.to_vec()))
                    .collect(),
            )
        } else {
            J::Array(values)
        };
        obj.insert(key, v);
    }
    serde_json::from_value(J::Object(obj)).map_err(|e| bad(path, format!("/{name}: {e}")))
}

fn float(x: f64) -> serde_json::Value {
    serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number)
}
