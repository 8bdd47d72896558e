//! Reading a run's datasets and recomputing energies from its stored configurations
//! (the code behind `vesica energy`), and the check of `/best` against them.

use std::path::Path;
use std::sync::Arc;

use vesica::format::reader::{Configuration, Stored, VesicaFile};
use vesica::mesh::{Mesh, Vec3};
use vesica::scene::Scene;

pub(super) fn read<T: hdf5::H5Type>(f: &hdf5::File, name: &str) -> Vec<T> {
    f.dataset(name)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .read_raw::<T>()
        .unwrap()
}

pub(super) fn shape(f: &hdf5::File, name: &str) -> Vec<usize> {
    f.dataset(name).unwrap().shape()
}

pub(super) fn attr_f64(f: &hdf5::File, group: &str, name: &str) -> f64 {
    f.group(group)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar::<f64>()
        .unwrap()
}

pub(super) fn attr_i64(f: &hdf5::File, group: &str, name: &str) -> i64 {
    f.group(group)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar::<i64>()
        .unwrap()
}

pub(super) fn scene_of(file: &Path) -> Scene {
    VesicaFile::open(file)
        .unwrap()
        .loaded_scene()
        .unwrap()
        .scene
}

pub(super) fn vecs(flat: &[f64]) -> Vec<Vec3> {
    flat.chunks(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The total energy of configurations under a scene's Hamiltonian, recomputed by the
/// code behind `vesica energy`.
pub(super) fn totals(scene: &Scene, file: &Path, shells: Vec<(Vec<Vec3>, Vec<u8>)>) -> Vec<f64> {
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    // Exactly this scene's Hamiltonian for every shell (recompute would otherwise give
    // shell k the ladder's value k).
    let mut scene = scene.clone();
    scene.sampler.parameter_ladder = None;
    let stored = Stored {
        scene,
        mesh,
        shells: shells
            .into_iter()
            .map(|(x, types)| Configuration { x, types })
            .collect(),
        energy: vec![],
    };
    vesica::commands::recompute(&stored, file)
        .unwrap()
        .iter()
        .map(|row| row[4])
        .collect()
}

pub(super) fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// `/best` is a configuration whose stored energy its positions and types give, seen at
/// a sample of the run, no higher than any target slot's energy at any sample (it is the
/// lowest of them); its quenched copy is what its quenched positions give; and
/// `lowest_total` is the lower of that and the target slots' final energies.
pub(super) fn check_best(file: &Path, targets: usize) {
    let scene = scene_of(file);
    let f = hdf5::File::open(file).unwrap();
    let n = shape(&f, "best/positions")[0];
    let x = vecs(&read::<f64>(&f, "best/positions"));
    let t = read::<u8>(&f, "best/types");
    let stored = read::<f64>(&f, "best/energy/total")[0];
    let fresh = totals(&scene, file, vec![(x, t.clone())])[0];
    assert!(
        rel(stored, fresh) < 1e-12,
        "best: stored {stored}, recomputed {fresh}"
    );
    let step = attr_i64(&f, "best", "step");
    let slot = attr_i64(&f, "best", "slot") as usize;
    let steps = read::<i64>(&f, "samples/step");
    let row = steps
        .iter()
        .position(|&s| s == step)
        .unwrap_or_else(|| panic!("best/step {step} is not a sample step"));
    assert!(
        slot < targets,
        "best from slot {slot}, beyond the {targets} target slots"
    );
    let r = shape(&f, "samples/energy/total")[1];
    let e = read::<f64>(&f, "samples/energy/total");
    assert_eq!(
        e[row * r + slot],
        stored,
        "best is the sample it was taken at"
    );
    let lowest_sample = (0..steps.len())
        .flat_map(|k| (0..targets).map(move |s| (k, s)))
        .map(|(k, s)| e[k * r + s])
        .fold(f64::INFINITY, f64::min);
    assert_eq!(stored, lowest_sample, "best is the lowest target sample");
    // The composition of the best configuration is the run's.
    let counts = f.attr("type_count").unwrap().read_raw::<i64>().unwrap();
    for (k, &c) in counts.iter().enumerate() {
        let have = t.iter().filter(|&&v| v as usize == k).count() as i64;
        assert_eq!(have, c, "best has {have} vertices of type {k}, the run {c}");
    }
    assert_eq!(t.len(), n);
    let fin = read::<f64>(&f, "final/energy/total");
    if !scene.sampler.quench {
        assert!(f.dataset("best/quenched_positions").is_err());
        let lowest = fin[..targets].iter().copied().fold(stored, f64::min);
        assert_eq!(attr_f64(&f, "best", "lowest_total"), lowest);
        return;
    }
    // Quenched copy and lowest_total.
    let q = read::<f64>(&f, "best/quenched_energy/total")[0];
    let qx = vecs(&read::<f64>(&f, "best/quenched_positions"));
    let qfresh = totals(&scene, file, vec![(qx, t)])[0];
    assert!(
        rel(q, qfresh) < 1e-12,
        "best quenched: stored {q}, recomputed {qfresh}"
    );
    assert!(
        q <= stored,
        "a quench does not raise the energy: {q} > {stored}"
    );
    let lowest = fin[..targets].iter().copied().fold(q, f64::min);
    assert_eq!(attr_f64(&f, "best", "lowest_total"), lowest);
}
