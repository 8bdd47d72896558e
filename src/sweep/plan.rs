//! Planning the points: the size of the sweep (the product of the axis lengths,
//! bounded by [`MAX_POINTS`]), point `i`'s values computed from `i` alone (the grid is
//! never expanded), and point `i`'s scene, parsed and validated on demand.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::file::{self, Axes, SweepFile};
use super::Point;
use crate::error::InputError;
use crate::mesh::Mesh;

/// The largest number of points a sweep may have (a grid beyond it is refused before
/// anything is parsed; split it into several sweep files).
pub const MAX_POINTS: usize = 1_000_000;

/// A sweep file, read and sized; its points are made on demand by [`Sweep::point`].
#[derive(Debug)]
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// The base scene (resolved against the sweep file's directory).
    pub base: PathBuf,
    /// The varied keys, in the file's order (the summary's grid columns).
    pub keys: Vec<String>,
    /// The `[set]` overrides, as `key=value`.
    pub set: Vec<String>,
    n_points: usize,
    src: SweepFile,
    grid_sets_seed: bool,
    /// Point 0's seed (the base scene's after `[set]`), unless the grid gives `seed`.
    first_seed: u64,
    /// Meshes built so far, by (p, q), for the type-count and `[initial]` checks.
    meshes: Mutex<HashMap<(u32, u32), Arc<Mesh>>>,
}

/// A value as the text after `key=` (TOML, which `scene::apply_override` reads back).
pub(super) fn override_text(v: &toml::Value) -> String {
    v.to_string()
}

/// `point_007.h5`: at least three digits, more if the sweep needs them.
pub fn point_file_name(index: usize, n_points: usize) -> String {
    let width = n_points.saturating_sub(1).to_string().len().max(3);
    format!("point_{index:0width$}.h5")
}

/// `1000000` up to 1e9, `3.000e12` beyond.
fn compact(n: u128) -> String {
    if n <= 1_000_000_000 {
        n.to_string()
    } else {
        format!("{:.3e}", n as f64)
    }
}

impl Sweep {
    fn new(src: SweepFile) -> Result<Sweep, InputError> {
        let n_points = match &src.axes {
            Axes::Grid(lists) => {
                let n = lists
                    .iter()
                    .fold(1u128, |n, l| n.saturating_mul(l.len() as u128));
                if n > MAX_POINTS as u128 {
                    let dims: Vec<String> = lists.iter().map(|l| l.len().to_string()).collect();
                    return Err(InputError::at(
                        &src.file,
                        "grid",
                        format!(
                            "{} = {} points, more than the {MAX_POINTS} a sweep may have: split it into several sweep files",
                            dims.join(" x "),
                            compact(n)
                        ),
                    ));
                }
                n as usize
            }
            Axes::List(rows) => {
                if rows.len() > MAX_POINTS {
                    return Err(InputError::at(
                        &src.file,
                        "points",
                        format!(
                            "{} points, more than the {MAX_POINTS} a sweep may have: split it into several sweep files",
                            rows.len()
                        ),
                    ));
                }
                rows.len()
            }
        };
        Ok(Sweep {
            file: src.file.clone(),
            base: src.base.clone(),
            keys: src.keys.clone(),
            set: src
                .set
                .iter()
                .map(|(k, v)| format!("{k}={}", override_text(v)))
                .collect(),
            n_points,
            grid_sets_seed: src.keys.iter().any(|k| k == "seed"),
            first_seed: 0,
            src,
            meshes: Mutex::new(HashMap::new()),
        })
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.n_points
    }

    /// Never true: a sweep has at least one point.
    pub fn is_empty(&self) -> bool {
        self.n_points == 0
    }

    /// Point `i`'s value of each of `keys` (row-major over a grid: the last key
    /// fastest). Panics unless `i < len()`.
    pub fn values(&self, i: usize) -> Vec<toml::Value> {
        assert!(i < self.n_points, "point {i} of {}", self.n_points);
        match &self.src.axes {
            Axes::Grid(lists) => {
                let mut row = vec![toml::Value::Boolean(false); lists.len()];
                let mut rest = i;
                for (j, l) in lists.iter().enumerate().rev() {
                    row[j] = l[rest % l.len()].clone();
                    rest /= l.len();
                }
                row
            }
            Axes::List(rows) => rows[i].clone(),
        }
    }

    /// Point `i`'s seed, without parsing its scene: the grid's `seed` value, or the base
    /// seed (after `[set]`) + i.
    pub fn seed(&self, i: usize) -> u64 {
        if self.grid_sets_seed {
            let j = self.keys.iter().position(|k| k == "seed").unwrap();
            // Validated as a scene's seed: a non-negative integer.
            self.values(i)[j].as_integer().map_or(0, |s| s as u64)
        } else {
            self.first_seed.wrapping_add(i as u64)
        }
    }

    /// The output file's name of point `i` inside the sweep directory.
    pub fn file_name(&self, i: usize) -> String {
        point_file_name(i, self.n_points)
    }

    /// Point `i` with its fully resolved scene, validated as `vesica run` would before
    /// creating anything (values, type counts, an `[initial]` file). Panics unless
    /// `i < len()`.
    pub fn point(&self, i: usize) -> Result<Point, InputError> {
        let values = self.values(i);
        let label = self
            .keys
            .iter()
            .zip(&values)
            .map(|(k, v)| format!("{k}={}", override_text(v)))
            .collect::<Vec<_>>();
        let file = &self.file;
        let at_point = |e: InputError| {
            InputError(format!(
                "{}: point {i} ({}): {}",
                file.display(),
                label.join(", "),
                e.0
            ))
        };
        let base = &self.base;
        let text = &self.src.base_text;
        let mut overrides = self.set.clone();
        overrides.extend(label.iter().cloned());
        let mut loaded = crate::scene::parse(base, text, &overrides).map_err(at_point)?;
        if !self.grid_sets_seed {
            let seed = loaded.scene.seed.checked_add(i as u64).ok_or_else(|| {
                at_point(InputError::at(base, "seed", "seed + point index overflows"))
            })?;
            overrides.push(format!("seed={seed}"));
            loaded = crate::scene::parse(base, text, &overrides).map_err(at_point)?;
        }
        if loaded.scene.output.checkpoint.is_some() {
            return Err(at_point(InputError::at(
                base,
                "output.checkpoint",
                "not allowed in a sweep: every point keeps its checkpoint beside its output",
            )));
        }
        // What `run` checks once it has built the mesh: type counts and `[initial]`.
        let (p, q) = (loaded.scene.mesh.p, loaded.scene.mesh.q);
        let mesh = {
            let mut m = self.meshes.lock().unwrap_or_else(|e| e.into_inner());
            m.entry((p, q))
                .or_insert_with(|| Arc::new(Mesh::icosadeltahedron(p, q)))
                .clone()
        };
        let types = crate::spec::resolve_types(&loaded.scene, &mesh, base).map_err(at_point)?;
        crate::spec::load_initial(&loaded, &mesh, &types).map_err(at_point)?;
        Ok(Point {
            index: i,
            values,
            overrides,
            seed: loaded.scene.seed,
            scene: loaded,
            file_name: self.file_name(i),
        })
    }

    /// The points at which every value of every key appears first, in index order, and
    /// the last point: for a grid, each value of each axis with the other axes at their
    /// first value (the sum of the axis lengths, not their product).
    pub fn first_occurrences(&self) -> Vec<usize> {
        let mut out = vec![0, self.n_points - 1];
        match &self.src.axes {
            Axes::Grid(lists) => {
                let mut stride = 1usize;
                for l in lists.iter().rev() {
                    out.extend((1..l.len()).map(|k| k * stride));
                    stride *= l.len();
                }
            }
            Axes::List(rows) => {
                let mut seen: Vec<HashSet<String>> = vec![HashSet::new(); self.keys.len()];
                for (i, row) in rows.iter().enumerate() {
                    let mut new = false;
                    for (j, v) in row.iter().enumerate() {
                        new |= seen[j].insert(override_text(v));
                    }
                    if new {
                        out.push(i);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Validates the points of `indices` in order: the first bad one is the error.
    pub fn check(&self, indices: impl IntoIterator<Item = usize>) -> Result<(), InputError> {
        for i in indices {
            self.point(i)?;
        }
        Ok(())
    }
}

/// Reads a sweep file and sizes it without expanding the grid; validates the scenes of
/// [`Sweep::first_occurrences`] (every value of every key, at its first point), so a
/// bad value is found at once, whatever the size of the grid.
pub fn open(file: &Path) -> Result<Sweep, InputError> {
    let mut sweep = Sweep::new(file::read(file)?)?;
    sweep.check(sweep.first_occurrences())?;
    sweep.first_seed = sweep.point(0)?.seed;
    Ok(sweep)
}

/// [`open`], then every point's scene validated (values, type counts, an `[initial]`
/// file), in index order; builds nothing and writes nothing.
pub fn load(file: &Path) -> Result<Sweep, InputError> {
    let sweep = open(file)?;
    sweep.check(0..sweep.len())?;
    Ok(sweep)
}

/// The number of points of a sweep file, e.g. to size a SLURM job array
/// `--array=0-(count-1)`: the product of the grid's axis lengths (or the number of
/// `[[points]]`), never expanding the grid; the scenes are checked as by [`open`].
pub fn point_count(file: &Path) -> Result<usize, InputError> {
    Ok(open(file)?.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep_of(axes: Axes, keys: &[&str]) -> Sweep {
        Sweep::new(SweepFile {
            file: "s.toml".into(),
            base: "b.toml".into(),
            base_text: String::new(),
            keys: keys.iter().map(|k| k.to_string()).collect(),
            set: vec![],
            axes,
        })
        .unwrap()
    }

    fn ints(n: i64) -> Vec<toml::Value> {
        (0..n).map(toml::Value::Integer).collect()
    }

    #[test]
    fn values_are_row_major_without_expanding() {
        let s = sweep_of(
            Axes::Grid(vec![ints(2), ints(3), ints(4)]),
            &["a", "b", "c"],
        );
        assert_eq!(s.len(), 24);
        let mut i = 0;
        for a in 0..2 {
            for b in 0..3 {
                for c in 0..4 {
                    let v: Vec<i64> = s
                        .values(i)
                        .iter()
                        .map(|v| v.as_integer().unwrap())
                        .collect();
                    assert_eq!(v, [a, b, c], "point {i}");
                    i += 1;
                }
            }
        }
        // Every value of every axis at its first point, and the last point.
        assert_eq!(
            s.first_occurrences(),
            [0, 1, 2, 3, 4, 8, 12, 23],
            "c at 1..3, b at 4 and 8, a at 12"
        );
        for i in s.first_occurrences() {
            let v = s.values(i);
            let others_first = v.iter().filter(|x| x.as_integer() != Some(0)).count() <= 1;
            assert!(others_first || i == 23, "point {i}: {v:?}");
        }
    }

    #[test]
    fn a_million_points_are_counted_and_one_more_is_refused() {
        let s = sweep_of(Axes::Grid(vec![ints(1000), ints(1000)]), &["a", "b"]);
        assert_eq!(s.len(), 1_000_000);
        assert_eq!(s.first_occurrences().len(), 1 + 999 + 999 + 1);
        let v = s.values(999_999);
        assert_eq!(
            (v[0].as_integer(), v[1].as_integer()),
            (Some(999), Some(999))
        );
        assert_eq!(s.file_name(7), "point_000007.h5");

        let e = Sweep::new(SweepFile {
            file: "s.toml".into(),
            base: "b.toml".into(),
            base_text: String::new(),
            keys: vec!["a".into(), "b".into(), "c".into()],
            set: vec![],
            axes: Axes::Grid(vec![ints(1000), ints(1000), ints(3)]),
        })
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "s.toml: `grid`: 1000 x 1000 x 3 = 3000000 points, more than the 1000000 a sweep may have: split it into several sweep files"
        );
        // A product past u64 does not wrap around.
        let huge = vec![ints(100_000); 5];
        let e = Sweep::new(SweepFile {
            file: "s.toml".into(),
            base: "b.toml".into(),
            base_text: String::new(),
            keys: (0..5).map(|k| k.to_string()).collect(),
            set: vec![],
            axes: Axes::Grid(huge),
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("= 1.000e25 points"), "{e}");
    }

    #[test]
    fn a_list_is_probed_at_each_new_value() {
        let rows = vec![
            vec![toml::Value::Float(1.0), toml::Value::Integer(5)],
            vec![toml::Value::Float(1.0), toml::Value::Integer(5)],
            vec![toml::Value::Float(2.0), toml::Value::Integer(5)],
            vec![toml::Value::Float(2.0), toml::Value::Integer(6)],
            vec![toml::Value::Float(1.0), toml::Value::Integer(6)],
            vec![toml::Value::Float(1.0), toml::Value::Integer(5)],
        ];
        let s = sweep_of(Axes::List(rows), &["x", "seed"]);
        assert_eq!(s.len(), 6);
        assert_eq!(s.first_occurrences(), [0, 2, 3, 5]);
        assert_eq!(s.values(3)[1].as_integer(), Some(6));
    }

    #[test]
    fn point_file_names_have_at_least_three_digits() {
        assert_eq!(point_file_name(0, 1), "point_000.h5");
        assert_eq!(point_file_name(999, 1000), "point_999.h5");
        assert_eq!(point_file_name(5, 1001), "point_0005.h5");
    }
}
