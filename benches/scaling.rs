//! Attempted moves per second against mesh size, for each sweep order and model family
//! (criterion medians of the thread's CPU time, see `support::ThreadCpu`; one sweep per
//! iteration, elements = N attempted moves).
//!
//! cargo bench -p vesica-benches --bench scaling                       # everything (~10 min on a quiet core)
//! cargo bench -p vesica-benches --bench scaling -- 'seung-nelson/'    # a criterion filter
//! VESICA_BENCH_SIZES="18,10 100,0" cargo bench -p vesica-benches --bench scaling
//!
//! `random-noprefetch` (on meshes of at least `mc::LOOKAHEAD_MIN_VERTICES` vertices) and
//! `random-prefetch` (below) are the random order with its lookahead prefetch the other
//! way round from the default: the same trajectory, so each pair is a side-by-side
//! measure of what the prefetch is worth, or costs, at that size.

#[path = "support/mod.rs"]
mod support;

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};

use vesica::mc::{SweepOrder, LOOKAHEAD_MIN_VERTICES};
use vesica::mesh::Mesh;

use support::{chain, tune_step, Family, ThreadCpu, SIZES, T};

fn sizes() -> Vec<(u32, u32)> {
    match std::env::var("VESICA_BENCH_SIZES") {
        Ok(s) => s
            .split_whitespace()
            .map(|pq| {
                let (p, q) = pq.split_once(',').expect("VESICA_BENCH_SIZES: P,Q P,Q ...");
                (p.parse().expect("P"), q.parse().expect("Q"))
            })
            .collect(),
        Err(_) => SIZES.to_vec(),
    }
}

/// The criterion filter given on the command line, if any: chains are built (and their
/// step tuned, which on the largest mesh costs more than the benchmark) only for the
/// benchmarks it selects.
fn filter() -> Option<String> {
    std::env::args().skip(1).find(|a| !a.starts_with('-'))
}

fn bench(c: &mut Criterion<ThreadCpu>) {
    let filter = filter();
    let wanted = |id: &str| filter.as_ref().is_none_or(|f| id.contains(f.as_str()));
    for (p, q) in sizes() {
        let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
        let n = mesh.n_vertices();
        let mut g = c.benchmark_group(format!("scaling/N={n}"));
        g.throughput(Throughput::Elements(n as u64));
        g.sampling_mode(SamplingMode::Flat);
        g.sample_size(10);
        // Short: the table has 72 entries and the machine may be shared.
        g.warm_up_time(std::time::Duration::from_secs(1));
        g.measurement_time(std::time::Duration::from_secs(3));
        // About 2e6 moves of step tuning, at least 20 sweeps.
        let tune = (2_000_000 / n).max(20);
        for family in Family::ALL {
            let group = format!("scaling/N={n}/{}/", family.name());
            if !wanted(&group)
                && !SweepOrder::ALL
                    .iter()
                    .any(|o| wanted(&format!("{group}{}", o.name())))
            {
                continue;
            }
            let mut pilot = chain(&mesh, family, SweepOrder::Random);
            let step = tune_step(pilot.as_mut(), tune);
            let mut variants: Vec<(String, SweepOrder, bool)> = SweepOrder::ALL
                .iter()
                .map(|&o| (o.name().to_string(), o, true))
                .collect();
            // The random order with its lookahead prefetch the other way round.
            let on = n >= LOOKAHEAD_MIN_VERTICES;
            variants[0].2 = on;
            variants.push((
                if on {
                    "random-noprefetch"
                } else {
                    "random-prefetch"
                }
                .into(),
                SweepOrder::Random,
                !on,
            ));
            for (name, order, lookahead) in variants {
                if !wanted(&format!("{group}{name}")) {
                    continue;
                }
                let mut ch = chain(&mesh, family, order);
                *ch.step() = step;
                ch.set_lookahead(lookahead);
                for _ in 0..5 {
                    ch.sweep(T);
                }
                g.bench_function(format!("{}/{name}", family.name()), |b| {
                    b.iter(|| ch.sweep(T))
                });
            }
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = bench
}
criterion_main!(benches);
