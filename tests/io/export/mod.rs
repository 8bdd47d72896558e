//! `vesica::export`: a small two-slot run made through the CLI, exported to VTK
//! (.vtp, .vtu, legacy .vtk, .pvd), PLY and XDMF, then every written file read back with
//! the parsers of this folder (written here, independent of the exporter) and compared
//! with the HDF5 datasets read with the hdf5 crate: coordinates bit for bit, triangles
//! and their orientation, types, defect flags, distances, frame steps. Here: the run,
//! what its file holds, and the check of one parsed configuration against it.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::common::{run_scene, Scene, Serial};

mod outside_readers;
mod ply;
mod readers;
mod refusals;
mod vtk;
mod xdmf;
mod xml;

/// N = 132 (p = 3, q = 1), two types 0.9/0.1, two tempering slots, frames at
/// 0, 75, 150, 225, 300.
fn scene() -> Scene {
    Scene::tempering()
        .seed(5)
        .mesh(3, 1)
        .unset("material.line_tension")
        .temper(300, 2, 1e-4, 1e-3)
        .sample_every(50)
        .frame_every(75)
}

/// HDF5 opens files without close-on-exec, so a run spawned by one test would inherit
/// (and keep locked) the files another test has open here: the tests of every file of
/// this folder run one at a time.
static SERIAL: Serial = Serial::new();

/// `vesica::export::export` with `--encoding ascii` for VTK and PLY (the text these
/// tests parse; binary is the default since, checked through meshio in `readers`).
pub(super) fn export_ascii(
    h5: &Path,
    format: vesica::export::Format,
    out: &Path,
    slot: usize,
    frame: Option<i64>,
    all: bool,
    force: bool,
) -> Result<Vec<PathBuf>, vesica::error::InputError> {
    use vesica::export::{export_with, Encoding, Format, Options};
    let opts = match format {
        Format::Vtk | Format::Ply => Options {
            encoding: Some(Encoding::Ascii),
            compress: false,
        },
        _ => Options::default(),
    };
    export_with(h5, format, out, slot, frame, all, force, opts)
}

/// Runs the scene through the CLI into `dir/run.h5`.
fn make_run(dir: &Path) -> PathBuf {
    run_scene(dir, "scene.toml", &scene(), "run.h5")
}

// ---------------------------------------------------------------------------------
// What the HDF5 file holds (read whole, with the hdf5 crate)

struct Truth {
    n: usize,
    r: usize,
    triangles: Vec<i32>,
    defects: Vec<i32>,
    final_x: Vec<f64>,
    final_t: Vec<u8>,
    final_step: i64,
    frames_x: Vec<f64>,
    frames_t: Vec<u8>,
    steps: Vec<i64>,
}

/// One configuration as stored.
struct Conf {
    x: Vec<f64>,
    types: Vec<u8>,
    step: i64,
}

impl Truth {
    fn read(file: &Path) -> Truth {
        let f = hdf5::File::open(file).unwrap();
        let ds = |n: &str| f.dataset(n).unwrap();
        let shape = ds("final/positions").shape();
        let (r, n) = (shape[0], shape[1]);
        let t = Truth {
            n,
            r,
            triangles: ds("mesh/triangles").read_raw().unwrap(),
            defects: ds("mesh/defects").read_raw().unwrap(),
            final_x: ds("final/positions").read_raw().unwrap(),
            final_t: ds("final/types").read_raw().unwrap(),
            final_step: f
                .group("final")
                .unwrap()
                .attr("step")
                .unwrap()
                .read_scalar()
                .unwrap(),
            frames_x: ds("frames/positions").read_raw().unwrap(),
            frames_t: ds("frames/types").read_raw().unwrap(),
            steps: ds("frames/step").read_raw().unwrap(),
        };
        assert_eq!(t.triangles.len(), 3 * 260);
        assert_eq!(t.defects.len(), 12);
        assert_eq!(t.frames_x.len(), t.steps.len() * r * n * 3);
        t
    }

    fn k(&self) -> usize {
        self.steps.len()
    }

    fn final_conf(&self, slot: usize) -> Conf {
        let n = self.n;
        Conf {
            x: self.final_x[3 * n * slot..3 * n * (slot + 1)].to_vec(),
            types: self.final_t[n * slot..n * (slot + 1)].to_vec(),
            step: self.final_step,
        }
    }

    fn frame(&self, k: usize, slot: usize) -> Conf {
        let (n, r) = (self.n, self.r);
        let row = k * r + slot;
        Conf {
            x: self.frames_x[3 * n * row..3 * n * (row + 1)].to_vec(),
            types: self.frames_t[n * row..n * (row + 1)].to_vec(),
            step: self.steps[k],
        }
    }

    fn defect_flags(&self) -> Vec<i64> {
        let mut d = vec![0; self.n];
        for &v in &self.defects {
            d[v as usize] = 1;
        }
        d
    }
}

// ---------------------------------------------------------------------------------
// What a viewer file holds, as parsed below

struct Parsed {
    x: Vec<f64>,
    triangles: Vec<i64>,
    types: Vec<i64>,
    defect: Vec<i64>,
    distance: Vec<f64>,
    /// VTK: the TimeValue field.
    time: Option<f64>,
}

/// The parsed file against the stored configuration.
fn check(p: &Parsed, t: &Truth, c: &Conf, what: &str) {
    let n = t.n;
    assert_eq!(p.x.len(), 3 * n, "{what}: coordinates");
    for (i, (a, b)) in p.x.iter().zip(&c.x).enumerate() {
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "{what}: coordinate {i} of vertex {}: {a:e} read back, {b:e} stored",
            i / 3
        );
    }
    assert_eq!(
        p.triangles.len(),
        t.triangles.len(),
        "{what}: number of triangles"
    );
    for (f, (a, b)) in p.triangles.chunks(3).zip(t.triangles.chunks(3)).enumerate() {
        let b: Vec<i64> = b.iter().map(|&v| v as i64).collect();
        assert_eq!(a, b, "{what}: triangle {f} (vertices and orientation)");
    }
    let types: Vec<i64> = c.types.iter().map(|&v| v as i64).collect();
    assert_eq!(p.types, types, "{what}: types");
    assert!(
        types.contains(&1) && types.contains(&0),
        "{what}: both types present"
    );
    assert_eq!(p.defect, t.defect_flags(), "{what}: defect flags");
    assert_eq!(p.defect.iter().sum::<i64>(), 12);
    // Distances from the centroid, recomputed here.
    let mut centroid = [0.0; 3];
    for v in c.x.chunks(3) {
        for k in 0..3 {
            centroid[k] += v[k] / n as f64;
        }
    }
    assert_eq!(p.distance.len(), n, "{what}: distances");
    for (i, v) in c.x.chunks(3).enumerate() {
        let d = ((v[0] - centroid[0]).powi(2)
            + (v[1] - centroid[1]).powi(2)
            + (v[2] - centroid[2]).powi(2))
        .sqrt();
        assert!(
            (p.distance[i] - d).abs() <= 1e-12 * d,
            "{what}: distance of vertex {i}: {} vs {d}",
            p.distance[i]
        );
    }
    // The orientation, geometrically: outward triangles enclose a positive volume.
    let at = |i: i64| &p.x[3 * i as usize..3 * i as usize + 3];
    let volume: f64 = p
        .triangles
        .chunks(3)
        .map(|f| {
            let (a, b, c) = (at(f[0]), at(f[1]), at(f[2]));
            a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum::<f64>()
        / 6.0;
    assert!(
        volume > 0.0,
        "{what}: enclosed volume {volume} (inward triangles?)"
    );
    if let Some(time) = p.time {
        assert_eq!(time, c.step as f64, "{what}: TimeValue");
    }
}

// ---------------------------------------------------------------------------------
// Helpers

fn files_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// The error, checked to be one line naming `file`.
fn refused(r: Result<Vec<PathBuf>, vesica::scene::InputError>, file: &Path, says: &str) -> String {
    let msg = match r {
        Ok(files) => panic!("expected a refusal ({says}), wrote {files:?}"),
        Err(e) => e.to_string(),
    };
    assert!(!msg.contains('\n'), "one line: {msg:?}");
    assert!(
        msg.starts_with(&format!("{}: ", file.display())),
        "names {}: {msg}",
        file.display()
    );
    assert!(msg.contains(says), "says {says:?}: {msg}");
    println!("refused: {msg}");
    msg
}

fn copy_run(h5: &Path, dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::copy(h5, &p).unwrap();
    p
}
