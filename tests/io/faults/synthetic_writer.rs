//! A synthetic run at the Writer API level (deterministic records, no engine) for the
//! writer-failure and full-disk tests, and the checks they share.

use std::path::Path;
use std::sync::Arc;

use super::fixture;
use crate::common::checkpoint::{self, Checkpoint};
use vesica::format::writer::{Final, Frame, RunInfo, Sample, Writer};
use vesica::model::Energies;

pub(super) const R: usize = 2;

pub(super) fn info() -> RunInfo {
    let mesh = Arc::new(vesica::mesh::Mesh::icosadeltahedron(4, 0));
    RunInfo {
        seed: 1,
        scene_toml: "seed = 1\n".into(),
        mesh,
        slots: R,
        terms: vec!["stretch", "bend"],
        gamma: 1.0,
        young_modulus: 1.0,
        bending_rigidity: 1.0,
        type_names: vec!["a".into()],
        type_eps: vec![2.0],
        type_kappa: vec![1.0],
        type_count: vec![162],
        line_tension: 0.0,
        bend: "seung-nelson".into(),
        theta_c_deg: f64::NAN,
        pressure: 0.0,
        sampler: "anneal".into(),
        tempering: false,
        hmc: false,
        step_adapt: false,
    }
}

fn n() -> usize {
    info().mesh.n_vertices()
}

/// Deterministic, poorly compressible values for record k.
fn value(k: u64, i: usize) -> f64 {
    let x = (k as f64 + 1.0) * 0.618_033_988_75 + i as f64 * 0.414_213_562;
    (x * 1e4).sin()
}

pub(super) fn sample(k: u64) -> Sample {
    Sample {
        step: k,
        temperature: vec![1e-3; R],
        energies: (0..R)
            .map(|s| Energies::from_values([value(k, s), value(k, s + 7), 0.0, 0.0]))
            .collect(),
        acceptance_displacement: vec![0.5; R],
        acceptance_swap: vec![0.0; R],
        acceptance_hmc: vec![],
        step_size: vec![],
        drift: vec![0.0; R],
        replica: (0..R as i32).collect(),
    }
}

pub(super) fn frame(k: u64) -> Frame {
    Frame {
        step: k,
        positions: (0..R * n() * 3).map(|i| value(k, i)).collect(),
        types: vec![0; R * n()],
    }
}

pub(super) fn final_record(k: u64) -> Final {
    Final {
        step: k,
        positions: (0..R * n() * 3).map(|i| value(k + 1000, i)).collect(),
        types: vec![0; R * n()],
        temperature: vec![1e-3; R],
        energies: vec![Energies::from_values([1.0, 2.0, 0.0, 0.0]); R],
        replica: (0..R as i32).collect(),
        exchange: None,
        exchange_every: 10,
        ladder: vec![1.0; R],
        quench: None,
        wall_seconds: 1.0,
        threads: 1,
        best: None,
        population: None,
    }
}

/// A checkpoint for the synthetic run: the fixture's, with the counters of record k.
pub(super) fn cp_at(k: u64, samples: u64, frames: u64) -> Checkpoint {
    let mut cp = checkpoint::decode(&fixture().bytes).unwrap();
    cp.done = k;
    cp.samples_written = samples;
    cp.frames_written = frames;
    cp
}

/// The synthetic run: a sample per step, a frame every 3rd, a checkpoint every 5th
/// (rows counted as the driver does). Sends steps `from..to`; returns (samples, frames)
/// of the last checkpoint sent.
pub(super) fn feed(w: &Writer, cp: &Path, from: u64, to: u64, rows: &mut (u64, u64)) {
    for k in from..to {
        w.sample(sample(k));
        rows.0 += 1;
        if k % 3 == 0 {
            w.frame(frame(k));
            rows.1 += 1;
        }
        if k % 5 == 0 {
            w.checkpoint(cp_at(k, rows.0, rows.1), cp.to_path_buf());
        }
    }
}

/// The disk reserved ahead of the file was given back when it closed.
pub(super) fn assert_no_reserve_left(path: &Path) {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(path).unwrap();
    assert!(
        m.blocks() * 512 <= m.len() + 64 * 1024,
        "{}: {} bytes allocated for {} bytes",
        path.display(),
        m.blocks() * 512,
        m.len()
    );
}

pub(super) fn assert_one_line(e: &str) {
    assert!(!e.contains('\n') && e.len() < 400, "one short line: {e}");
}
