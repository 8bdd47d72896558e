//! One chain on several threads (the colour order) against two independent chains
//! (`replicas = 2`), side by side: each variant runs a burst of sweeps in turn, round
//! after round, timed on the wall clock (threads are what is measured), so a change in
//! the machine's load hits every variant alike. Prints per variant the median moves per
//! wall second, and the medians of the per-round ratios:
//!
//! - colour on P threads / colour on the calling thread (the one chain's speed-up);
//! - two chains on 2 threads / two chains on 1 thread (the reference speed-up);
//! - colour on 1 thread / sequential (cost per move of the order itself);
//!
//! then the measured cost of one phase's synchronisation (an empty parallel loop over
//! ten chunks on the pool) and the efficiency that predicts for 4..64 threads.
//!
//! cargo bench -p vesica-benches --bench colour -- [ROUNDS [THREADS [FAMILY [P,Q ...]]]]
//!
//! THREADS is a comma list (default 2; e.g. 2,4,8,16 on a many-core machine), FAMILY
//! seung-nelson | critical | two-component | all.

#[path = "support/mod.rs"]
mod support;

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use vesica::mc::{SweepOrder, COLOUR_CHUNK};
use vesica::mesh::Mesh;

use support::{chain, tune_step, Family, Probe, T};

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn quartiles(v: &[f64]) -> (f64, f64) {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    (v[v.len() / 4], v[(3 * v.len()) / 4])
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Wall seconds of `sweeps` sweeps of `c` on `pool`.
fn time_one(c: &mut dyn Probe, pool: &rayon::ThreadPool, sweeps: usize) -> f64 {
    pool.install(|| {
        let t = Instant::now();
        for _ in 0..sweeps {
            c.sweep(T);
        }
        t.elapsed().as_secs_f64()
    })
}

/// Wall seconds of `sweeps` sweeps of each chain, the chains in parallel on `pool`.
fn time_pair(pair: &mut [Box<dyn Probe>], pool: &rayon::ThreadPool, sweeps: usize) -> f64 {
    pool.install(|| {
        let t = Instant::now();
        pair.par_iter_mut().for_each(|c| {
            for _ in 0..sweeps {
                c.sweep(T);
            }
        });
        t.elapsed().as_secs_f64()
    })
}

/// Busy work of about `ns` nanoseconds on the calling thread.
fn spin(ns: u64) {
    let t = Instant::now();
    while (t.elapsed().as_nanos() as u64) < ns {
        std::hint::spin_loop();
    }
}

/// What one phase costs in synchronisation alone: the median wall time of a parallel
/// loop over one 5-microsecond item per thread, less the 5 microseconds (every thread
/// must take part and the loop must wait for the last, as a colour phase does).
fn sync_cost(pool: &rayon::ThreadPool) -> f64 {
    let k = pool.current_num_threads();
    pool.install(|| {
        let mut t = Vec::new();
        for _ in 0..30 {
            let s = Instant::now();
            for _ in 0..200 {
                (0..k)
                    .into_par_iter()
                    .with_max_len(1)
                    .for_each(|_| spin(5_000));
            }
            t.push(s.elapsed().as_secs_f64() / 200.0 - 5e-6);
        }
        median(&t)
    })
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let rounds: usize = args.first().map_or(11, |s| s.parse().expect("ROUNDS"));
    let threads: Vec<usize> = args.get(1).map_or(vec![2], |s| {
        s.split(',').map(|x| x.parse().expect("THREADS")).collect()
    });
    let families: Vec<Family> = match args.get(2).map(String::as_str) {
        None | Some("all") => Family::ALL.to_vec(),
        Some(f) => vec![*Family::ALL.iter().find(|x| x.name() == f).expect("FAMILY")],
    };
    let mut sizes: Vec<(u32, u32)> = args
        .iter()
        .skip(3)
        .map(|s| {
            let (p, q) = s.split_once(',').expect("P,Q");
            (p.parse().unwrap(), q.parse().unwrap())
        })
        .collect();
    if sizes.is_empty() {
        sizes = vec![(7, 4), (12, 3), (18, 10), (100, 0)];
    }
    let one = pool(1);
    let pools: Vec<(usize, rayon::ThreadPool)> = threads.iter().map(|&k| (k, pool(k))).collect();
    let two = pool(2);
    let mut phase_costs = Vec::new();
    println!(
        "| family | N | colours, swap rounds | seq 1 thr (moves/s) | colour 1 thr / seq | {} two chains 2 thr / 1 thr | colour 2 thr speed-up / two-chain speed-up |",
        threads
            .iter()
            .map(|k| format!("colour {k} thr / colour 1 thr |"))
            .collect::<String>()
    );
    println!(
        "|---|---|---|---|---|{}---|---|",
        "---|".repeat(threads.len())
    );
    for &(p, q) in &sizes {
        let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
        let n = mesh.n_vertices();
        // About 0.1 s of one thread's work per burst.
        let sweeps = (1_000_000 / n).max(1);
        for &family in &families {
            let mut pilot = chain(&mesh, family, SweepOrder::Sequential);
            let step = tune_step(pilot.as_mut(), (2_000_000 / n).clamp(20, 400));
            let make = |order: SweepOrder| {
                let mut c = chain(&mesh, family, order);
                c.take_configuration(pilot.as_ref());
                *c.step() = step;
                c
            };
            let mut seq = make(SweepOrder::Sequential);
            let mut col = make(SweepOrder::Colour);
            let (colours, swap_rounds) = col.colour_phases();
            let mut pair = vec![make(SweepOrder::Sequential), make(SweepOrder::Sequential)];
            let mut seq_rate = Vec::new();
            let mut col_cost = Vec::new();
            let mut col_speedup: Vec<Vec<f64>> = vec![Vec::new(); threads.len()];
            let mut pair_speedup = Vec::new();
            let mut relative = Vec::new();
            let moves = (sweeps * n) as f64;
            for _ in 0..rounds {
                let t_seq = time_one(seq.as_mut(), &one, sweeps);
                col.set_parallel(false);
                let t_col1 = time_one(col.as_mut(), &one, sweeps);
                col.set_parallel(true);
                for (k, (_, pl)) in pools.iter().enumerate() {
                    let t = time_one(col.as_mut(), pl, sweeps);
                    col_speedup[k].push(t_col1 / t);
                }
                let t_pair1 = time_pair(&mut pair, &one, sweeps);
                let t_pair2 = time_pair(&mut pair, &two, sweeps);
                seq_rate.push(moves / t_seq);
                col_cost.push(t_col1 / t_seq);
                pair_speedup.push(t_pair1 / t_pair2);
                let k2 = threads.iter().position(|&k| k == 2).unwrap_or(0);
                relative.push(col_speedup[k2].last().unwrap() / (t_pair1 / t_pair2));
            }
            let cells: String = col_speedup
                .iter()
                .map(|s| {
                    let (a, b) = quartiles(s);
                    format!(" {:.2} [{a:.2}, {b:.2}] |", median(s))
                })
                .collect();
            let (ca, cb) = quartiles(&col_cost);
            let (pa, pb) = quartiles(&pair_speedup);
            let (ra, rb) = quartiles(&relative);
            println!(
                "| {} | {n} | {colours}, {swap_rounds} | {:.3e} | {:.3} [{ca:.3}, {cb:.3}] |{cells} {:.2} [{pa:.2}, {pb:.2}] | {:.2} [{ra:.2}, {rb:.2}] |",
                family.name(),
                median(&seq_rate),
                median(&col_cost),
                median(&pair_speedup),
                median(&relative),
            );
            // One move's cost on the calling thread, for the prediction below.
            let t = time_one(col.as_mut(), &one, sweeps);
            phase_costs.push((family, n, colours, swap_rounds, t / moves));
        }
    }
    // Synchronisation per phase, and the efficiency it predicts.
    let s1 = sync_cost(&one);
    let sync: Vec<(usize, f64)> = pools.iter().map(|(k, p)| (*k, sync_cost(p))).collect();
    println!(
        "\nOne phase's synchronisation (a parallel loop of one 5 us item per thread, less 5 us): 1 thread {:.2} us, {}",
        s1 * 1e6,
        sync.iter()
            .map(|(k, s)| format!("{k} threads {:.2} us", s * 1e6))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let s_big = sync.iter().map(|x| x.1).fold(s1, f64::max);
    let k_big = sync.iter().map(|x| x.0).max().unwrap_or(1).max(2) as f64;
    println!(
        "\nPredicted efficiency on P threads (perfect balance of chunks of {COLOUR_CHUNK}, \
         sync cost growing like log2 P from the largest measured, {:.2} us at {k_big} threads):",
        s_big * 1e6
    );
    print!("| family | N | move (ns) | phases |");
    let ps = [4usize, 8, 16, 32, 64];
    for p in ps {
        print!(" P = {p} |");
    }
    println!();
    println!("|---|---|---|---|{}", "---|".repeat(ps.len()));
    for (family, n, colours, rounds, per_move) in phase_costs {
        let phases = colours + 2 * rounds;
        print!(
            "| {} | {n} | {:.0} | {phases} |",
            family.name(),
            per_move * 1e9
        );
        for p in ps {
            let work = per_move * n as f64;
            // Chunks per class are whole units: a class of c chunks takes ceil(c / P).
            let chunks = (n / colours).div_ceil(COLOUR_CHUNK) as f64;
            let balance = chunks / ((chunks / p as f64).ceil() * p as f64);
            let sync = phases as f64 * s_big * (p as f64).log2() / k_big.log2();
            let eff = (work / p as f64) / (work / p as f64 / balance + sync);
            print!(" {:.2} |", eff);
        }
        println!();
    }
}
