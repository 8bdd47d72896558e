//! Variants of the sweep side by side: one sweep of each in turn, round after round,
//! each timed in the thread's CPU time, so that a change in the machine's load between
//! one variant and the next hits all of them alike. Prints, per variant, the median
//! attempted moves per CPU second and the median of its per-round ratio to the first
//! variant (with the quartiles of that ratio).
//!
//! cargo bench -p vesica-benches --bench side_by_side -- [ROUNDS [FAMILY [P,Q ...]]]
//!
//! Variants: the random order with the lookahead prefetch on and off (chains with type
//! swaps never prefetch: both rows are then the same code), sequential, and blocked.

#[path = "support/mod.rs"]
mod support;

use std::sync::Arc;

use vesica::mc::SweepOrder;
use vesica::mesh::Mesh;

use support::{chain, thread_cpu_seconds, tune_step, Family, Probe, T};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let rounds: usize = args.first().map_or(20, |s| s.parse().expect("ROUNDS"));
    let families: Vec<Family> = match args.get(1).map(String::as_str) {
        None | Some("all") => Family::ALL.to_vec(),
        Some(f) => vec![*Family::ALL.iter().find(|x| x.name() == f).expect("FAMILY")],
    };
    let sizes: Vec<(u32, u32)> = args
        .iter()
        .skip(2)
        .map(|s| {
            let (p, q) = s.split_once(',').expect("P,Q");
            (p.parse().unwrap(), q.parse().unwrap())
        })
        .collect();
    println!("| family | N | variant | moves/s (CPU, median) | ratio to the first (median) | quartiles |");
    println!("|---|---|---|---|---|---|");
    for (p, q) in sizes {
        let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
        let n = mesh.n_vertices();
        for &family in &families {
            let mut pilot = chain(&mesh, family, SweepOrder::Random);
            let step = tune_step(pilot.as_mut(), (2_000_000 / n).max(20));
            let mut variants: Vec<(String, Box<dyn Probe>)> = Vec::new();
            let mut make = |name: String, order: SweepOrder, lookahead: bool| {
                let mut c = chain(&mesh, family, order);
                c.take_configuration(pilot.as_ref());
                *c.step() = step;
                c.set_lookahead(lookahead);
                variants.push((name, c));
            };
            make("random, prefetch".into(), SweepOrder::Random, true);
            make("random, no prefetch".into(), SweepOrder::Random, false);
            make("sequential".into(), SweepOrder::Sequential, false);
            make("blocked".into(), SweepOrder::Blocked, false);
            let k = variants.len();
            let mut times = vec![Vec::with_capacity(rounds); k];
            for r in 0..rounds {
                // Alternate the direction, so no variant always follows the same one.
                let idx: Vec<usize> = if r % 2 == 0 {
                    (0..k).collect()
                } else {
                    (0..k).rev().collect()
                };
                for i in idx {
                    let t0 = thread_cpu_seconds();
                    variants[i].1.sweep(T);
                    times[i].push(thread_cpu_seconds() - t0);
                }
            }
            for i in 0..k {
                let mut rate: Vec<f64> = times[i].iter().map(|t| n as f64 / t).collect();
                let mut ratio: Vec<f64> =
                    times[0].iter().zip(&times[i]).map(|(a, b)| a / b).collect();
                let med = median(&mut ratio);
                let (lo, hi) = (ratio[ratio.len() / 4], ratio[3 * ratio.len() / 4]);
                println!(
                    "| {} | {n} | {} | {:.3e} | {med:.3} | {lo:.3} - {hi:.3} |",
                    family.name(),
                    variants[i].0,
                    median(&mut rate)
                );
            }
        }
    }
}
