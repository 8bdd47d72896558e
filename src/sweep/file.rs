//! Reading the sweep file: its TOML, the `[grid]` or `[[points]]`, `[set]`, and the
//! base scene's text. Nothing here expands the grid or parses a point's scene
//! (`super::plan` does that).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::InputError;

/// The points' values before expansion: a cartesian grid (one list per key, the last
/// key fastest) or an explicit list of points (one row per point).
#[derive(Debug, Clone)]
pub(super) enum Axes {
    Grid(Vec<Vec<toml::Value>>),
    List(Vec<Vec<toml::Value>>),
}

/// A sweep file, read but not expanded.
#[derive(Debug, Clone)]
pub(super) struct SweepFile {
    pub file: PathBuf,
    pub base: PathBuf,
    pub base_text: String,
    pub keys: Vec<String>,
    pub set: Vec<(String, toml::Value)>,
    pub axes: Axes,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    base: String,
    // toml's `preserve_order` feature: a table keeps the document order of its keys.
    grid: Option<toml::Table>,
    points: Option<Vec<toml::Table>>,
    set: Option<toml::Table>,
}

/// Dotted key paths to leaf values, depth first in document order. An empty table is
/// a value (it sets an empty table).
fn flatten(
    file: &Path,
    prefix: &str,
    table: toml::Table,
    out: &mut Vec<(String, toml::Value)>,
) -> Result<(), InputError> {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if !t.is_empty() => flatten(file, &key, t, out)?,
            v => {
                if contains_datetime(&v) {
                    return Err(InputError::at(
                        file,
                        &key,
                        "dates and times are not scene values",
                    ));
                }
                out.push((key, v))
            }
        }
    }
    Ok(())
}

fn contains_datetime(v: &toml::Value) -> bool {
    match v {
        toml::Value::Datetime(_) => true,
        toml::Value::Array(a) => a.iter().any(contains_datetime),
        toml::Value::Table(t) => t.values().any(contains_datetime),
        _ => false,
    }
}

fn flat(file: &Path, t: toml::Table) -> Result<Vec<(String, toml::Value)>, InputError> {
    let mut out = Vec::new();
    flatten(file, "", t, &mut out)?;
    Ok(out)
}

fn duplicate_check(file: &Path, what: &str, keys: &[&String]) -> Result<(), InputError> {
    for (i, k) in keys.iter().enumerate() {
        if keys[..i].contains(k) {
            return Err(InputError::at(file, k, format!("given twice in {what}")));
        }
    }
    Ok(())
}

/// Reads a sweep file and its base scene's text; checks the file's own structure (not
/// the points' scenes).
pub(super) fn read(file: &Path) -> Result<SweepFile, InputError> {
    let text = crate::os::input::read_text(file)
        .map_err(|e| InputError(format!("{}: cannot read sweep file: {e}", file.display())))?;
    let raw: Raw = toml::from_str(&text).map_err(|e: toml::de::Error| {
        let at = e.span().map(|sp| {
            let before = &text[..sp.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!(" at line {line}, column {col}")
        });
        InputError(format!(
            "{}: not a valid sweep file{}: {}",
            file.display(),
            at.unwrap_or_default(),
            e.message().trim().replace('\n', " ")
        ))
    })?;
    let here = file.parent().unwrap_or(Path::new(""));
    let base = here.join(&raw.base);
    let base_text = crate::os::input::read_text(&base).map_err(|e| {
        InputError::at(
            file,
            "base",
            format!("cannot read scene {}: {e}", base.display()),
        )
    })?;

    let set = match raw.set {
        Some(t) => flat(file, t)?,
        None => Vec::new(),
    };
    duplicate_check(file, "[set]", &set.iter().map(|x| &x.0).collect::<Vec<_>>())?;

    let (keys, axes) = match (raw.grid, raw.points) {
        (Some(_), Some(_)) => {
            return Err(InputError::at(
                file,
                "points",
                "give either [grid] or [[points]], not both",
            ))
        }
        (None, None) => {
            return Err(InputError(format!(
                "{}: give a [grid] of key = [values] or a list of [[points]]",
                file.display()
            )))
        }
        (Some(grid), None) => {
            let grid = flat(file, grid)?;
            if grid.is_empty() {
                return Err(InputError::at(file, "grid", "names no key"));
            }
            let mut keys = Vec::new();
            let mut lists = Vec::new();
            for (k, v) in grid {
                match v {
                    toml::Value::Array(a) if !a.is_empty() => {
                        keys.push(k);
                        lists.push(a);
                    }
                    toml::Value::Array(_) => {
                        return Err(InputError::at(file, &format!("grid.{k}"), "empty list"))
                    }
                    other => {
                        return Err(InputError::at(
                            file,
                            &format!("grid.{k}"),
                            format!(
                            "expected a list of values, found {} (a single value goes in [set])",
                            other.type_str()
                        ),
                        ))
                    }
                }
            }
            duplicate_check(file, "[grid]", &keys.iter().collect::<Vec<_>>())?;
            (keys, Axes::Grid(lists))
        }
        (None, Some(points)) => {
            if points.is_empty() {
                return Err(InputError::at(file, "points", "the list is empty"));
            }
            let mut keys: Vec<String> = Vec::new();
            let mut rows = Vec::with_capacity(points.len());
            for (i, p) in points.into_iter().enumerate() {
                let p = flat(file, p)?;
                let pk: Vec<&String> = p.iter().map(|x| &x.0).collect();
                duplicate_check(file, &format!("point {i}"), &pk)?;
                if i == 0 {
                    if p.is_empty() {
                        return Err(InputError::at(file, "points[0]", "names no key"));
                    }
                    keys = p.iter().map(|x| x.0.clone()).collect();
                }
                if let Some(k) = keys.iter().find(|k| !pk.contains(k)) {
                    return Err(InputError::at(
                        file,
                        &format!("points[{i}].{k}"),
                        "missing: every point gives the same keys",
                    ));
                }
                if let Some(k) = pk.iter().find(|k| !keys.contains(k)) {
                    return Err(InputError::at(
                        file,
                        &format!("points[{i}].{k}"),
                        "not given by point 0: every point gives the same keys",
                    ));
                }
                let mut row = Vec::with_capacity(keys.len());
                for k in &keys {
                    row.push(p.iter().find(|x| &x.0 == k).unwrap().1.clone());
                }
                rows.push(row);
            }
            (keys, Axes::List(rows))
        }
    };
    if let Some(k) = keys.iter().find(|k| set.iter().any(|s| &s.0 == *k)) {
        return Err(InputError::at(
            file,
            &format!("set.{k}"),
            "also varied by the sweep: give it in one place",
        ));
    }
    Ok(SweepFile {
        file: file.to_path_buf(),
        base,
        base_text,
        keys,
        set,
        axes,
    })
}
