//! The mixing table of lab/performance.md: for each mesh, model family and sweep order,
//! the attempted moves per CPU second, the integrated autocorrelation time of the energy
//! and the independent energy samples per CPU second (what a faster sweep must win),
//! with the bytes per vertex of the data a run holds.
//!
//! cargo bench -p vesica-benches --bench efficiency -- [SWEEPS [BURN [FAMILY [ORDER [P,Q ...]]]]]
//!
//! Per mesh and family: the step is tuned (random order, 200 sweeps) to acceptance 0.4,
//! the shell thermalised for BURN sweeps (default 4000), and every order then starts
//! from that configuration and is measured for SWEEPS sweeps (default 20000). FAMILY
//! and ORDER may be `all`. CPU time is the thread's own (CLOCK_THREAD_CPUTIME_ID), so a
//! loaded machine slows the run but changes the figures less than it would change
//! wall-clock rates. The `drift` column compares the mean energy of the two halves of
//! the series, in standard errors: far above 3, the series is not stationary and its
//! tau_int is a lower bound.

#[path = "support/mod.rs"]
mod support;

use std::sync::Arc;

use vesica::mc::SweepOrder;
use vesica::mesh::Mesh;

use support::{chain, thread_cpu_seconds, tune_step, Family, SIZES, T};

/// Integrated autocorrelation time (in samples) with Sokal's automatic window
/// (smallest W with W >= c tau(W), c = 6), and its standard error
/// tau sqrt(2 (2W + 1) / n). None when no window up to n / 10 qualifies.
pub fn tau_int(e: &[f64]) -> Option<(f64, f64)> {
    let n = e.len();
    let mean = e.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = e.iter().map(|x| x - mean).collect();
    let c0 = d.iter().map(|x| x * x).sum::<f64>() / n as f64;
    let mut tau = 0.5;
    for t in 1..n / 10 {
        let ct = d[..n - t]
            .iter()
            .zip(&d[t..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / n as f64;
        tau += ct / c0;
        if t as f64 >= 6.0 * tau {
            return Some((tau, tau * (2.0 * (2 * t + 1) as f64 / n as f64).sqrt()));
        }
    }
    None
}

/// Difference of the two halves' means in units of its standard error (with tau).
fn drift(e: &[f64], tau: f64) -> f64 {
    let h = e.len() / 2;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (a, b) = (mean(&e[..h]), mean(&e[h..]));
    let m = mean(e);
    let var = e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / e.len() as f64;
    (b - a) / (2.0 * var * 2.0 * tau / h as f64).sqrt()
}

fn pick<T: Copy>(arg: Option<&String>, all: &[T], name: impl Fn(T) -> &'static str) -> Vec<T> {
    match arg.map(String::as_str) {
        None | Some("all") => all.to_vec(),
        Some(a) => vec![*all.iter().find(|&&x| name(x) == a).expect("unknown name")],
    }
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let sweeps: usize = args.first().map_or(20_000, |s| s.parse().expect("SWEEPS"));
    let burn: usize = args.get(1).map_or(4000, |s| s.parse().expect("BURN"));
    let families = pick(args.get(2), &Family::ALL, Family::name);
    let orders = pick(args.get(3), &SweepOrder::ALL, SweepOrder::name);
    let sizes: Vec<(u32, u32)> = if args.len() > 4 {
        args[4..]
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
         drift | independent samples / CPU s | mesh B/vertex | chain B/vertex |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &(p, q) in &sizes {
        let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
        let n = mesh.n_vertices();
        for &family in &families {
            let mut pilot = chain(&mesh, family, SweepOrder::Random);
            let step = tune_step(pilot.as_mut(), 200);
            for _ in 0..burn {
                pilot.sweep(T);
            }
            for &order in &orders {
                let mut c = chain(&mesh, family, order);
                c.take_configuration(pilot.as_ref());
                *c.step() = step;
                let (tried0, acc0) = c.counts();
                let mut e = Vec::with_capacity(sweeps);
                let t0 = thread_cpu_seconds();
                for _ in 0..sweeps {
                    c.sweep(T);
                    e.push(c.energy());
                }
                let cpu = thread_cpu_seconds() - t0;
                let (tried, acc) = c.counts();
                let acceptance = (acc - acc0) as f64 / (tried - tried0) as f64;
                let per_sweep = cpu / sweeps as f64;
                let (mesh_b, chain_b) = c.bytes();
                let (tau, eff) = match tau_int(&e) {
                    Some((tau, err)) => (
                        format!("{tau:.2} +- {err:.2} | {:.1}", drift(&e, tau)),
                        format!("{:.3e}", 1.0 / (2.0 * tau * per_sweep)),
                    ),
                    None => (format!("> {} | -", sweeps / 60), "-".into()),
                };
                println!(
                    "| {} | ({p},{q}) | {n} | {} | {step:.4} | {:.3e} | {acceptance:.3} | {tau} | {eff} | {} | {} |",
                    family.name(),
                    order.name(),
                    (sweeps * n) as f64 / cpu,
                    mesh_b / n,
                    chain_b / n,
                );
            }
        }
    }
}
