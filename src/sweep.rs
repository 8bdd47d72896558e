//! Parameter sweeps: one base scene run over a grid of scene keys (e.g. the paper's
//! Fig. 6, FvK number x critical angle), one output file per point, and a summary
//! table (`summary.csv`, `summary.h5`) of the final energies.
//!
//! The sweep file (TOML, unknown keys are errors):
//!
//! ```toml
//! base = "critical_angle.toml"           # the base scene, relative to the sweep file
//! [grid]                                  # cartesian product, keys in the order written:
//! "material.fvk" = [50.0, 200.0, 1000.0]  #   the first key varies slowest,
//! "energy.theta_c_deg" = [2.0, 5.0, 14.0] #   the last one fastest
//! # ... or instead of [grid], an explicit list of points (every point gives the same keys):
//! # [[points]]
//! # "material.fvk" = 50.0
//! # "energy.theta_c_deg" = 2.0
//! [set]                                   # optional: fixed overrides for every point
//! "sampler.sweeps" = 20000
//! ```
//!
//! A key is any scene key path, as for `vesica run --set` (`material.types.1.fraction`);
//! a quoted dotted key, a bare dotted key and a sub-table (`[grid.material] fvk = [...]`)
//! mean the same. A table value in `[set]` or a point is merged key by key.
//!
//! Point `i` (row-major over the grid) runs the base scene with the overrides `[set]`,
//! then its grid values, then `seed = S + i` where S is the seed of the base scene after
//! `[set]`, unless the grid or the points give `seed` themselves. Its output is
//! `DIR/point_<i>.h5`, `i` zero-padded to at least three digits.
//!
//! Key order is the file's order: the deserializer walks the document in order (toml's
//! parser keeps tables as insertion-ordered maps; `toml::Table` itself would sort keys,
//! since the crate's `preserve_order` feature is off, so the sweep file is never read
//! through it). `tests/sweep.rs` pins this. One consequence of TOML itself: bare dotted
//! keys sharing a first segment belong to one table, so `material.fvk`, `energy.x`,
//! `material.eps` order as material.fvk, material.eps, energy.x; quoted keys
//! (`"material.fvk"`) always keep their place.
//!
//! While it runs, `run_sweep` prints one line per finished point to stderr (the points
//! themselves run quiet).
//!
//! Existing outputs (see [`run_sweep`]): a complete point made by the same scene is
//! skipped; a complete point made by another scene is an input error (the sweep file
//! changed: use `--force` or another directory); an incomplete point whose checkpoint
//! is there and whose stored scene is the point's is resumed (`crate::run::resume`: the
//! result is bitwise that of an uninterrupted run); any other incomplete or unreadable
//! output is removed with its checkpoint and run afresh.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use hdf5::types::VarLenUnicode;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use crate::io::checkpoint;
use crate::io::h5::{attr, attr_str, attr_vec, read_attr_str, write_array};
use crate::mesh::Mesh;
use crate::model::TERM_NAMES;
use crate::run::{Progress, RunError, RunOptions};
use crate::scene::{InputError, LoadedScene, Scene};

/// The format attribute of `summary.h5`.
pub const SUMMARY_FORMAT: &str = "vesica-sweep-summary";

/// A sweep file, read and every point's scene validated.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// The base scene (resolved against the sweep file's directory).
    pub base: PathBuf,
    /// The varied keys, in the file's order (the summary's grid columns).
    pub keys: Vec<String>,
    /// The `[set]` overrides, as `key=value`.
    pub set: Vec<String>,
    pub points: Vec<Point>,
}

/// One point of a sweep.
#[derive(Debug, Clone)]
pub struct Point {
    pub index: usize,
    /// The point's value of each of `Sweep::keys`.
    pub values: Vec<toml::Value>,
    /// What is passed to `crate::scene::parse` for the base scene: `[set]`, the point's
    /// values, then `seed=...` (unless a key of the grid is `seed`).
    pub overrides: Vec<String>,
    pub seed: u64,
    /// The point's fully resolved, validated scene.
    pub scene: LoadedScene,
    /// The output file's name inside the sweep directory (`point_007.h5`).
    pub file_name: String,
}

impl Point {
    /// `material.fvk=50.0, energy.theta_c_deg=2.0`: the point's own values.
    pub fn label(&self, keys: &[String]) -> String {
        keys.iter()
            .zip(&self.values)
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What `run_sweep` did with a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Run from the start (no output, or a stale incomplete one removed, or --force).
    Ran,
    /// Continued from its checkpoint.
    Resumed,
    /// Already complete, made by the same scene: left alone.
    Skipped,
    /// Not this invocation's point (`task_index` names another).
    NotMine,
    /// Its run failed (the error is in `PointReport::error`).
    Failed,
}

/// One row of the summary: what the point's output file says.
#[derive(Debug, Clone)]
pub struct PointReport {
    pub index: usize,
    /// The grid values, as in `Point::values`.
    pub values: Vec<toml::Value>,
    pub seed: u64,
    pub output: PathBuf,
    pub action: Action,
    /// The file's `status` attribute (`complete`, `running`, `interrupted`), or
    /// `missing`, `unreadable`, `busy` (being written by another process), `other-scene`
    /// (complete, but made by another scene).
    pub status: String,
    /// Final total energy per vertex of slot 0 (NaN unless complete).
    pub energy_per_vertex: f64,
    /// Final energy of each term per vertex, slot 0, in `crate::model::TERM_NAMES`
    /// order (0 for a term the scene leaves out; NaN unless complete).
    pub terms_per_vertex: [f64; 4],
    /// The run's `wall_seconds` attribute (NaN unless complete).
    pub wall_seconds: f64,
    /// The shape class from `crate::analysis` (empty until that module exists).
    pub shape_class: String,
    /// Why the point's run failed, if it did.
    pub error: Option<String>,
}

impl PointReport {
    pub fn complete(&self) -> bool {
        self.status == "complete"
    }
}

/// What `run_sweep` reports.
#[derive(Debug, Clone)]
pub struct SweepReport {
    pub file: PathBuf,
    pub dir: PathBuf,
    pub keys: Vec<String>,
    /// Every point of the sweep, in index order (also those of other tasks).
    pub points: Vec<PointReport>,
    /// `DIR/summary.csv` and `DIR/summary.h5`, if written by this call.
    pub summary: Option<(PathBuf, PathBuf)>,
    /// Wall-clock seconds of this call.
    pub wall_seconds: f64,
}

impl SweepReport {
    pub fn count(&self, a: Action) -> usize {
        self.points.iter().filter(|p| p.action == a).count()
    }
}

impl fmt::Display for SweepReport {
    /// One line per point run or resumed by this call, then a totals line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for p in &self.points {
            if matches!(p.action, Action::Ran | Action::Resumed | Action::Failed) {
                let label = self
                    .keys
                    .iter()
                    .zip(&p.values)
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                match &p.error {
                    Some(e) => writeln!(f, "  point {} ({label}): FAILED: {e}", p.index)?,
                    None => writeln!(
                        f,
                        "  point {} ({label}): {}{}, E/N = {:.8}, {:.1} s",
                        p.index,
                        p.status,
                        if p.action == Action::Resumed {
                            " (resumed)"
                        } else {
                            ""
                        },
                        p.energy_per_vertex,
                        p.wall_seconds
                    )?,
                }
            }
        }
        let complete = self.points.iter().filter(|p| p.complete()).count();
        write!(
            f,
            "{}: {} points: {} run, {} resumed, {} skipped, {} failed; {complete} complete; {:.1} s",
            self.file.display(),
            self.points.len(),
            self.count(Action::Ran),
            self.count(Action::Resumed),
            self.count(Action::Skipped),
            self.count(Action::Failed),
            self.wall_seconds
        )?;
        match &self.summary {
            Some((csv, h5)) => write!(f, "\nsummary: {} and {}", csv.display(), h5.display()),
            None => write!(
                f,
                "\nno summary yet: {} of {} points complete",
                complete,
                self.points.len()
            ),
        }
    }
}

// ----------------------------------------------------------------------------------
// The sweep file.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: String,
    grid: Option<Ordered>,
    points: Option<Vec<Ordered>>,
    set: Option<Ordered>,
}

/// A TOML table with its keys in document order.
struct Ordered(Vec<(String, Node)>);

/// A value whose nested tables keep their keys' order.
enum Node {
    Leaf(toml::Value),
    Table(Vec<(String, Node)>),
}

impl<'de> Deserialize<'de> for Ordered {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match Node::deserialize(d)? {
            Node::Table(t) => Ok(Ordered(t)),
            Node::Leaf(v) => Err(de::Error::custom(format!(
                "expected a table, found {}",
                v.type_str()
            ))),
        }
    }
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a TOML value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
                Ok(Node::Leaf(toml::Value::Boolean(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
                Ok(Node::Leaf(toml::Value::Integer(v)))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Node, E> {
                i64::try_from(v)
                    .map(|v| Node::Leaf(toml::Value::Integer(v)))
                    .map_err(|_| E::custom(format!("integer {v} is too large")))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
                Ok(Node::Leaf(toml::Value::Float(v)))
            }
            fn visit_str<E>(self, v: &str) -> Result<Node, E> {
                Ok(Node::Leaf(toml::Value::String(v.to_string())))
            }
            fn visit_string<E>(self, v: String) -> Result<Node, E> {
                Ok(Node::Leaf(toml::Value::String(v)))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<toml::Value>()? {
                    out.push(v);
                }
                Ok(Node::Leaf(toml::Value::Array(out)))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = map.next_key::<String>()? {
                    if k.starts_with("$__toml_private") {
                        return Err(de::Error::custom("dates and times are not scene values"));
                    }
                    let v: Node = map.next_value()?;
                    out.push((k, v));
                }
                Ok(Node::Table(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// Dotted key paths to leaf values, depth first in document order. An empty table is
/// a value (it sets an empty table).
fn flatten(prefix: &str, table: Vec<(String, Node)>, out: &mut Vec<(String, toml::Value)>) {
    for (k, node) in table {
        let key = if prefix.is_empty() {
            k
        } else {
            format!("{prefix}.{k}")
        };
        match node {
            Node::Leaf(v) => out.push((key, v)),
            Node::Table(t) if t.is_empty() => {
                out.push((key, toml::Value::Table(Default::default())))
            }
            Node::Table(t) => flatten(&key, t, out),
        }
    }
}

fn flat(o: Ordered) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    flatten("", o.0, &mut out);
    out
}

/// A value as the text after `key=` (TOML, which `scene::apply_override` reads back).
fn override_text(v: &toml::Value) -> String {
    v.to_string()
}

/// A value as a table cell: strings bare, everything else as TOML.
fn cell_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn duplicate_check(file: &Path, what: &str, keys: &[&String]) -> Result<(), InputError> {
    for (i, k) in keys.iter().enumerate() {
        if keys[..i].contains(k) {
            return Err(InputError::at(file, k, format!("given twice in {what}")));
        }
    }
    Ok(())
}

/// `point_007.h5`: at least three digits, more if the sweep needs them.
pub fn point_file_name(index: usize, n_points: usize) -> String {
    let width = n_points.saturating_sub(1).to_string().len().max(3);
    format!("point_{index:0width$}.h5")
}

/// Reads a sweep file and validates every point's scene (values, type counts, an
/// `[initial]` file), building nothing and writing nothing.
pub fn load(file: &Path) -> Result<Sweep, InputError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| InputError(format!("{}: cannot read sweep file: {e}", file.display())))?;
    let sf: SweepFile = toml::from_str(&text).map_err(|e: toml::de::Error| {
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
    let base = here.join(&sf.base);
    let base_text = std::fs::read_to_string(&base).map_err(|e| {
        InputError::at(
            file,
            "base",
            format!("cannot read scene {}: {e}", base.display()),
        )
    })?;

    let set: Vec<(String, toml::Value)> = sf.set.map(flat).unwrap_or_default();
    duplicate_check(file, "[set]", &set.iter().map(|x| &x.0).collect::<Vec<_>>())?;

    // The points' values, row-major over the grid (the last key fastest).
    let (keys, rows): (Vec<String>, Vec<Vec<toml::Value>>) = match (sf.grid, sf.points) {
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
            let grid = flat(grid);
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
            let n: usize = lists.iter().map(|l| l.len()).product();
            let rows = (0..n)
                .map(|mut i| {
                    let mut row = vec![toml::Value::Boolean(false); lists.len()];
                    for (j, l) in lists.iter().enumerate().rev() {
                        row[j] = l[i % l.len()].clone();
                        i /= l.len();
                    }
                    row
                })
                .collect();
            (keys, rows)
        }
        (None, Some(points)) => {
            if points.is_empty() {
                return Err(InputError::at(file, "points", "the list is empty"));
            }
            let mut keys: Vec<String> = Vec::new();
            let mut rows = Vec::new();
            for (i, p) in points.into_iter().enumerate() {
                let p = flat(p);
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
            (keys, rows)
        }
    };
    if let Some(k) = keys.iter().find(|k| set.iter().any(|s| &s.0 == *k)) {
        return Err(InputError::at(
            file,
            &format!("set.{k}"),
            "also varied by the sweep: give it in one place",
        ));
    }
    let set_overrides: Vec<String> = set
        .iter()
        .map(|(k, v)| format!("{k}={}", override_text(v)))
        .collect();
    let grid_sets_seed = keys.iter().any(|k| k == "seed");

    let n = rows.len();
    let mut meshes: HashMap<(u32, u32), Arc<Mesh>> = HashMap::new();
    let mut points = Vec::with_capacity(n);
    for (i, values) in rows.into_iter().enumerate() {
        let label = keys
            .iter()
            .zip(&values)
            .map(|(k, v)| format!("{k}={}", override_text(v)))
            .collect::<Vec<_>>();
        let at_point = |e: InputError| {
            InputError(format!(
                "{}: point {i} ({}): {}",
                file.display(),
                label.join(", "),
                e.0
            ))
        };
        let mut overrides = set_overrides.clone();
        overrides.extend(label.iter().cloned());
        let mut loaded = crate::scene::parse(&base, &base_text, &overrides).map_err(at_point)?;
        if !grid_sets_seed {
            let seed = loaded.scene.seed.checked_add(i as u64).ok_or_else(|| {
                at_point(InputError::at(
                    &base,
                    "seed",
                    "seed + point index overflows",
                ))
            })?;
            overrides.push(format!("seed={seed}"));
            loaded = crate::scene::parse(&base, &base_text, &overrides).map_err(at_point)?;
        }
        if loaded.scene.output.checkpoint.is_some() {
            return Err(at_point(InputError::at(
                &base,
                "output.checkpoint",
                "not allowed in a sweep: every point keeps its checkpoint beside its output",
            )));
        }
        // What `run` checks once it has built the mesh: type counts and `[initial]`.
        let (p, q) = (loaded.scene.mesh.p, loaded.scene.mesh.q);
        let mesh = meshes
            .entry((p, q))
            .or_insert_with(|| Arc::new(Mesh::icosadeltahedron(p, q)))
            .clone();
        let types = crate::setup::resolve_types(&loaded.scene, &mesh, &base).map_err(at_point)?;
        crate::run::load_initial(&loaded, &mesh, &types).map_err(at_point)?;
        points.push(Point {
            index: i,
            values,
            overrides,
            seed: loaded.scene.seed,
            scene: loaded,
            file_name: point_file_name(i, n),
        });
    }
    Ok(Sweep {
        file: file.to_path_buf(),
        base,
        keys,
        set: set_overrides,
        points,
    })
}

/// The number of points of a sweep file (every point's scene is validated), e.g. to
/// size a SLURM job array `--array=0-(count-1)`.
pub fn point_count(file: &Path) -> Result<usize, InputError> {
    Ok(load(file)?.points.len())
}

// ----------------------------------------------------------------------------------
// Existing outputs.

/// What is on disk for a point.
enum OnDisk {
    Missing,
    /// Opened: its status, and whether its stored scene is the point's.
    File {
        status: String,
        same_scene: bool,
    },
    Unreadable,
    /// Locked by another process writing it (a running task of the same sweep?).
    Busy,
}

fn inspect(path: &Path, scene: &Scene) -> OnDisk {
    if !path.exists() {
        return OnDisk::Missing;
    }
    let f = match hdf5::File::open(path) {
        Ok(f) => f,
        // HDF5's file lock: another process has the file open for writing.
        Err(e) if e.to_string().contains("unable to lock file") => return OnDisk::Busy,
        Err(_) => return OnDisk::Unreadable,
    };
    if read_attr_str(&f, "format").ok().as_deref() != Some(crate::io::writer::FORMAT) {
        return OnDisk::Unreadable;
    }
    let status = read_attr_str(&f, "status").unwrap_or_default();
    let same_scene = read_attr_str(&f, "scene")
        .ok()
        .and_then(|t| crate::scene::parse(path, &t, &[]).ok())
        .is_some_and(|s| &s.scene == scene);
    OnDisk::File { status, same_scene }
}

/// The summary row of a point, from its output file.
fn read_row(p: &Point, dir: &Path, action: Action) -> PointReport {
    let output = dir.join(&p.file_name);
    let mut row = PointReport {
        index: p.index,
        values: p.values.clone(),
        seed: p.seed,
        output: output.clone(),
        action,
        status: String::new(),
        energy_per_vertex: f64::NAN,
        terms_per_vertex: [f64::NAN; 4],
        wall_seconds: f64::NAN,
        shape_class: String::new(),
        error: None,
    };
    row.status = match inspect(&output, &p.scene.scene) {
        OnDisk::Missing => "missing".into(),
        OnDisk::Unreadable => "unreadable".into(),
        OnDisk::Busy => "busy".into(),
        OnDisk::File { status, same_scene } if status == "complete" && !same_scene => {
            "other-scene".into()
        }
        OnDisk::File { status, .. } => status,
    };
    if row.complete() {
        match read_energies(&output) {
            Ok((e, terms, wall)) => {
                row.energy_per_vertex = e;
                row.terms_per_vertex = terms;
                row.wall_seconds = wall;
                row.shape_class = shape_class(&output);
            }
            Err(e) => {
                row.status = "unreadable".into();
                row.error = Some(format!("{}: {e}", output.display()));
            }
        }
    }
    row
}

/// The shape class of a point's final state (slot 0): read from the file's /analysis
/// when an earlier pass stored it, else measured now and stored (once, so a later pass
/// leaves the file untouched). Empty if the analysis fails.
fn shape_class(output: &Path) -> String {
    crate::io::analysis::read_report(output, 0)
        .or_else(|_| crate::io::analysis::analyze_file(output, 0, true))
        .map(|r| r.shape_class.to_string())
        .unwrap_or_default()
}

/// Slot 0's final total energy and each term's, per vertex, and the wall time.
fn read_energies(path: &Path) -> hdf5::Result<(f64, [f64; 4], f64)> {
    let f = hdf5::File::open(path)?;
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

fn remove_stale(output: &Path) -> Result<(), RunError> {
    for p in [output.to_path_buf(), checkpoint::path_for(output, None)] {
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| {
                RunError::Failed(format!("{}: cannot remove stale file: {e}", p.display()))
            })?;
        }
    }
    Ok(())
}

// ----------------------------------------------------------------------------------
// Running.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    Fresh,
    Resume,
    Skip,
}

/// Runs a sweep: every point (or, with `task_index = Some(i)`, only point i, for a SLURM
/// job array) into `dir/point_<i>.h5`, `jobs` points at a time, each through
/// `crate::run::run` (quiet).
///
/// Before anything runs or is created, every point's scene is validated (an error names
/// the sweep file, the point and the key: `RunError::Input`, exit code 2) and the
/// existing outputs of the points to run are looked at: a complete one made by the same
/// scene is skipped, a complete one made by another scene is an input error (unless
/// `force`), an incomplete one is resumed from its checkpoint when it has one and its
/// scene is the point's, otherwise removed (with its checkpoint) and run afresh. With
/// `force` every point to run is run afresh. A resume refused by `crate::run::resume`
/// (a damaged checkpoint) falls back to a fresh run. An output that another process
/// has open for writing (HDF5's file lock: a task still running) is an input error,
/// even with `force`: it is never removed under a running writer.
///
/// Then `dir/summary.csv` and `dir/summary.h5` are written (atomically: a temporary file
/// renamed), one row per point: always without `task_index`; with it, only once every
/// point of the sweep is complete (so the last task of a job array writes it).
///
/// A point that fails does not stop the others; the summary is still written (the
/// point's status says what its file holds) and the call returns `RunError::Failed`
/// naming the failed points. On SIGINT/SIGTERM the running points checkpoint, no new
/// point starts, no summary is written, and the first `RunError::Interrupted` is
/// returned: running the same sweep again resumes them.
pub fn run_sweep(
    file: &Path,
    dir: &Path,
    task_index: Option<usize>,
    jobs: usize,
    force: bool,
) -> Result<SweepReport, RunError> {
    let started = Instant::now();
    if jobs == 0 {
        return Err(InputError("--jobs: must be >= 1".into()).into());
    }
    let sweep = load(file)?;
    let n = sweep.points.len();
    let mine: Vec<usize> = match task_index {
        None => (0..n).collect(),
        Some(i) if i < n => vec![i],
        Some(i) => {
            return Err(InputError(format!(
                "{}: --task-index {i}: the sweep has {n} points (0 to {})",
                file.display(),
                n - 1
            ))
            .into())
        }
    };
    if dir.exists() && !dir.is_dir() {
        return Err(InputError(format!("{}: not a directory", dir.display())).into());
    }

    // Decide every point before touching anything.
    let mut plans: Vec<(usize, Plan)> = Vec::with_capacity(mine.len());
    for &i in &mine {
        let p = &sweep.points[i];
        let output = dir.join(&p.file_name);
        let plan = match inspect(&output, &p.scene.scene) {
            // Even --force never removes a file another process is writing.
            OnDisk::Busy => {
                return Err(InputError(format!(
                    "{}: point {i} ({}): {} is open for writing in another process \
                         (a task of this sweep still running?): wait for it or stop it",
                    file.display(),
                    p.label(&sweep.keys),
                    output.display()
                ))
                .into())
            }
            _ if force => Plan::Fresh,
            OnDisk::Missing | OnDisk::Unreadable => Plan::Fresh,
            OnDisk::File { status, same_scene } if status == "complete" => {
                if !same_scene {
                    return Err(InputError(format!(
                        "{}: point {i} ({}): {} is complete but was made by another scene \
                             (was the sweep or its base scene changed?); use --force to re-run, \
                             or another output directory",
                        file.display(),
                        p.label(&sweep.keys),
                        output.display()
                    ))
                    .into());
                }
                Plan::Skip
            }
            OnDisk::File { same_scene, .. } => {
                if same_scene && checkpoint::path_for(&output, None).exists() {
                    Plan::Resume
                } else {
                    Plan::Fresh
                }
            }
        };
        plans.push((i, plan));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| InputError(format!("{}: cannot create directory: {e}", dir.display())))?;

    let mut actions: Vec<Action> = vec![Action::NotMine; n];
    let mut errors: Vec<(usize, RunError)> = Vec::new();
    let queue: Vec<(usize, Plan)> = plans
        .iter()
        .copied()
        .filter(|(i, plan)| {
            if *plan == Plan::Skip {
                actions[*i] = Action::Skipped;
            }
            *plan != Plan::Skip
        })
        .collect();
    let next = AtomicUsize::new(0);
    let interrupted = AtomicBool::new(false);
    let results: Mutex<Vec<(usize, Result<Action, RunError>)>> = Mutex::new(Vec::new());
    let done_count = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(queue.len()) {
            s.spawn(|| loop {
                if interrupted.load(Ordering::SeqCst) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&(i, plan)) = queue.get(k) else {
                    break;
                };
                let p = &sweep.points[i];
                let t0 = Instant::now();
                let r = run_point(p, &dir.join(&p.file_name), plan);
                let d = done_count.fetch_add(1, Ordering::SeqCst) + 1;
                match &r {
                    Ok(a) => eprintln!(
                        "vesica sweep: point {i} ({}) {} in {:.1} s [{d}/{}]",
                        p.label(&sweep.keys),
                        if *a == Action::Resumed {
                            "resumed and complete"
                        } else {
                            "complete"
                        },
                        t0.elapsed().as_secs_f64(),
                        queue.len()
                    ),
                    Err(RunError::Interrupted { .. }) => {
                        interrupted.store(true, Ordering::SeqCst);
                    }
                    Err(e) => eprintln!(
                        "vesica sweep: point {i} ({}) FAILED: {} [{d}/{}]",
                        p.label(&sweep.keys),
                        e.to_string().replace('\n', " "),
                        queue.len()
                    ),
                }
                results.lock().unwrap().push((i, r));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|r| r.0);
    for (i, r) in results {
        match r {
            Ok(a) => actions[i] = a,
            Err(e) => {
                actions[i] = Action::Failed;
                errors.push((i, e));
            }
        }
    }
    if let Some(pos) = errors
        .iter()
        .position(|(_, e)| matches!(e, RunError::Interrupted { .. }))
    {
        return Err(errors.swap_remove(pos).1);
    }

    let mut rows: Vec<PointReport> = sweep
        .points
        .iter()
        .map(|p| read_row(p, dir, actions[p.index]))
        .collect();
    for (i, e) in &errors {
        rows[*i].error = Some(e.to_string().replace('\n', " "));
    }
    let all_complete = rows.iter().all(|r| r.complete());
    let summary = if task_index.is_none() || all_complete {
        Some(write_summary(&sweep, dir, &rows)?)
    } else {
        None
    };
    let report = SweepReport {
        file: file.to_path_buf(),
        dir: dir.to_path_buf(),
        keys: sweep.keys.clone(),
        points: rows,
        summary,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    if !errors.is_empty() {
        let list = errors
            .iter()
            .map(|(i, e)| format!("point {i}: {}", e.to_string().replace('\n', " ")))
            .collect::<Vec<_>>()
            .join("; ");
        let msg = format!(
            "{}: {} of {} points failed ({list}){}",
            file.display(),
            errors.len(),
            mine.len(),
            if report.summary.is_some() {
                "; the summary lists every point's status"
            } else {
                ""
            }
        );
        // An input error found only while running (rare: validation is up front) keeps
        // its exit code.
        return Err(
            if errors.iter().all(|(_, e)| matches!(e, RunError::Input(_))) {
                InputError(msg).into()
            } else {
                RunError::Failed(msg)
            },
        );
    }
    Ok(report)
}

fn run_point(p: &Point, output: &Path, plan: Plan) -> Result<Action, RunError> {
    if plan == Plan::Resume {
        match crate::run::resume(output, Progress::Quiet) {
            Ok(_) => return Ok(Action::Resumed),
            // A checkpoint that cannot be continued: start the point again.
            Err(RunError::Input(_)) => {}
            Err(e) => return Err(e),
        }
    }
    remove_stale(output)?;
    let opts = RunOptions {
        output: output.to_path_buf(),
        force: false,
        progress: Progress::Quiet,
    };
    crate::run::run(&p.scene, &opts).map(|_| Action::Ran)
}

// ----------------------------------------------------------------------------------
// The summary.

/// The fixed columns after the grid keys (the CSV header and the HDF5 dataset names).
pub const SUMMARY_COLUMNS: [&str; 10] = [
    "output",
    "status",
    "energy_per_vertex",
    "stretch_per_vertex",
    "bend_per_vertex",
    "line_tension_per_vertex",
    "pressure_per_vertex",
    "wall_seconds",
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

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

fn output_name(r: &PointReport) -> String {
    r.output
        .file_name()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned())
}

/// A unique temporary name beside `path`, so that concurrent writers (the tasks of a
/// job array finishing together) never write the same file; the rename is atomic.
fn temp_beside(path: &Path) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".tmp-{}-{nanos}", std::process::id()));
    PathBuf::from(s)
}

fn write_summary(
    sweep: &Sweep,
    dir: &Path,
    rows: &[PointReport],
) -> Result<(PathBuf, PathBuf), RunError> {
    let csv = dir.join("summary.csv");
    let h5 = dir.join("summary.h5");
    let fail = |p: &Path, e: &dyn fmt::Display| {
        RunError::Failed(format!("{}: cannot write the summary: {e}", p.display()))
    };
    let seed_col = !sweep.keys.iter().any(|k| k == "seed");

    // CSV.
    let mut text = summary_columns(&sweep.keys)
        .iter()
        .map(|c| csv_cell(c))
        .collect::<Vec<_>>()
        .join(",");
    text.push('\n');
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
        cells.push(r.shape_class.clone());
        cells.push(r.error.clone().unwrap_or_default());
        text.push_str(
            &cells
                .iter()
                .map(|c| csv_cell(c))
                .collect::<Vec<_>>()
                .join(","),
        );
        text.push('\n');
    }
    let tmp = temp_beside(&csv);
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, &csv))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            fail(&csv, &e)
        })?;

    // HDF5: one dataset per column, at the root.
    let tmp = temp_beside(&h5);
    write_summary_h5(&tmp, sweep, rows, seed_col)
        .map_err(|e| fail(&h5, &e))
        .and_then(|_| std::fs::rename(&tmp, &h5).map_err(|e| fail(&h5, &e)))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })?;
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

fn write_summary_h5(
    path: &Path,
    sweep: &Sweep,
    rows: &[PointReport],
    seed_col: bool,
) -> hdf5::Result<()> {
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
    write_strings(
        &f,
        "output",
        &rows.iter().map(output_name).collect::<Vec<_>>(),
    )?;
    write_strings(
        &f,
        "status",
        &rows.iter().map(|r| r.status.clone()).collect::<Vec<_>>(),
    )?;
    let e: Vec<f64> = rows.iter().map(|r| r.energy_per_vertex).collect();
    write_array(&f, "energy_per_vertex", &[n], &e)?;
    for (k, name) in TERM_NAMES.iter().enumerate() {
        let t: Vec<f64> = rows.iter().map(|r| r.terms_per_vertex[k]).collect();
        write_array(&f, &format!("{name}_per_vertex"), &[n], &t)?;
    }
    let w: Vec<f64> = rows.iter().map(|r| r.wall_seconds).collect();
    write_array(&f, "wall_seconds", &[n], &w)?;
    // From `vesica analyze` of each point (see `shape_class`).
    write_strings(
        &f,
        "shape_class",
        &rows
            .iter()
            .map(|r| r.shape_class.clone())
            .collect::<Vec<_>>(),
    )?;
    write_strings(
        &f,
        "error",
        &rows
            .iter()
            .map(|r| r.error.clone().unwrap_or_default())
            .collect::<Vec<_>>(),
    )?;
    f.flush()?;
    Ok(())
}
