//! The table of docs/performance.md: for each mesh, model family and sweep order, the
//! attempted moves per CPU second, the integrated autocorrelation time of the energy
//! and the independent energy samples per CPU second (what a faster sweep must win),
//! with the bytes per vertex of the data a run holds.
//!
//! cargo bench --bench efficiency [-- SWEEPS [FAMILY [ORDER [P,Q ...]]]]
//!
//! SWEEPS (default 2000) is the length of the measured stretch on the smallest mesh;
//! larger meshes use fewer (at least 200) so each point costs about the same CPU time.
//! CPU time is the thread's own (CLOCK_THREAD_CPUTIME_ID), so a loaded machine slows
//! the run but changes the figures less than it would change wall-clock rates.

#[path = "support/mod.rs"]
mod support;

use std::sync::Arc;

use vesica::mc::SweepOrder;
use vesica::mesh::Mesh;

use support::{chain, thread_cpu_seconds, tune_step, Family, SIZES, T};

/// Integrated autocorrelation time (in samples) with Sokal's automatic window
/// (smallest W with W >= c tau(W), c = 6), and its standard error
/// tau sqrt(2 (2W + 1) / n).
pub fn tau_int(e: &[f64]) -> (f64, f64, usize) {
    let n = e.len();
    let mean = e.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = e.iter().map(|x| x - mean).collect();
    let c0 = d.iter().map(|x| x * x).sum::<f64>() / n as f64;
    let mut tau = 0.5;
    let mut w = 0;
    for t in 1..n / 2 {
        let ct = d[..n - t]
            .iter()
            .zip(&d[t..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / n as f64;
        tau += ct / c0;
        w = t;
        if t as f64 >= 6.0 * tau {
            break;
        }
    }
    (tau, tau * (2.0 * (2 * w + 1) as f64 / n as f64).sqrt(), w)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let sweeps: usize = args.first().map_or(2000, |s| s.parse().expect("SWEEPS"));
    let families: Vec<Family> = match args.get(1).map(String::as_str) {
        None | Some("all") => Family::ALL.to_vec(),
        Some(f) => vec![*Family::ALL.iter().find(|x| x.name() == f).expect("FAMILY")],
    };
    let orders: Vec<SweepOrder> = match args.get(2).map(String::as_str) {
        None | Some("all") => SweepOrder::ALL.to_vec(),
        Some(o) => vec![*SweepOrder::ALL
            .iter()
            .find(|x| x.name() == o)
            .expect("ORDER")],
    };
    let sizes: Vec<(u32, u32)> = if args.len() > 3 {
        args[3..]
            .iter()
            .map(|s| {
                let (p, q) = s.split_once(',').expect("P,Q");
                (p.parse().unwrap(), q.parse().unwrap())
            })
            .collect()
    } else {
        SIZES.to_vec()
    };
    println!(
        "| family | (p,q) | N | order | step | moves/s (CPU) | acceptance | tau_int(E) [sweeps] | \
         independent samples / CPU s | mesh B/vertex | chain B/vertex |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for &(p, q) in &sizes {
        let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
        let n = mesh.n_vertices();
        // About the same number of moves per point: 2000 sweeps of N = 752 ~ 1.5e6 moves.
        let measured = (sweeps * 752 / n).max(200);
        let burn = (measured / 4).max(100);
        for &family in &families {
            // The step is tuned once (random order), then every order runs with it.
            let mut pilot = chain(&mesh, family, SweepOrder::Random);
            let step = tune_step(pilot.as_mut(), burn);
            for &order in &orders {
                let mut c = chain(&mesh, family, order);
                *c.step() = step;
                for _ in 0..burn {
                    c.sweep(T);
                }
                let (tried0, acc0) = c.counts();
                let mut e = Vec::with_capacity(measured);
                let t0 = thread_cpu_seconds();
                for _ in 0..measured {
                    c.sweep(T);
                    e.push(c.energy());
                }
                let cpu = thread_cpu_seconds() - t0;
                let (tried, acc) = c.counts();
                let acceptance = (acc - acc0) as f64 / (tried - tried0) as f64;
                let (tau, err, _) = tau_int(&e);
                let per_sweep = cpu / measured as f64;
                let (mesh_b, chain_b) = c.bytes();
                println!(
                    "| {} | ({p},{q}) | {n} | {} | {step:.4} | {:.3e} | {:.3} | {tau:.2} +- {err:.2} | {:.3e} | {} | {} |",
                    family.name(),
                    order.name(),
                    (measured * n) as f64 / cpu,
                    acceptance,
                    1.0 / (2.0 * tau * per_sweep),
                    mesh_b / n,
                    chain_b / n,
                );
            }
        }
    }
}
