//! Parallel efficiency of the tempering engine and the cost of an exchange round.
//!
//! cargo bench -p vesica-benches --bench tempering
//! "1 replica, 1 thread" and "2 replicas, 2 threads" report attempted moves/s; the
//! parallel efficiency is thrpt(2 replicas, 2 threads) / (2 thrpt(1 replica, 1 thread)).

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use vesica::mc::VesicleChain;
use vesica::mesh::Mesh;
use vesica::model::{Absent, Bend, Model, SeungNelson, Uniform};
use vesica::rng::stream;
use vesica::sampler::Tempering;
use vesica::state::Shell;

type Chain = VesicleChain<Uniform, Bend<SeungNelson>, Absent, Absent>;

fn chains(mesh: &Arc<Mesh>, r: usize) -> Vec<Chain> {
    let model = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(2.0, 0.05),
        Bend(SeungNelson),
        Absent,
        Absent,
    ));
    (0..r)
        .map(|k| {
            let shell = Shell::new(mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()]);
            VesicleChain::new(model.clone(), shell, 1, stream(1, k as u64 + 1), 0.05)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mesh = Arc::new(Mesh::icosadeltahedron(12, 3));
    let n = mesh.n_vertices() as u64;
    let sweeps = 20u64;
    let mut g = c.benchmark_group("tempering");
    g.sample_size(20);
    for (r, threads) in [(1usize, 1usize), (2, 2)] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let ladder: Vec<f64> = (0..r).map(|k| 1e-4 * (1.0 + 0.03 * k as f64)).collect();
        let mut engine = Tempering::new(chains(&mesh, r), ladder.clone(), stream(1, 0));
        g.throughput(Throughput::Elements(n * sweeps * r as u64));
        let mut first = 0;
        g.bench_function(
            format!("{r} replica(s), {threads} thread(s): {sweeps} sweeps of (12,3)"),
            |b| {
                b.iter(|| {
                    pool.install(|| engine.run_sweeps(first, sweeps, |s, _| ladder[s]));
                    first += sweeps;
                })
            },
        );
    }
    let ladder: Vec<f64> = (0..8).map(|k| 1e-4 * (1.0 + 0.03 * k as f64)).collect();
    let mut engine = Tempering::new(chains(&mesh, 8), ladder.clone(), stream(1, 0));
    g.throughput(Throughput::Elements(1));
    g.bench_function("one exchange round, 8 replicas", |b| {
        b.iter(|| engine.exchange(&ladder))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
