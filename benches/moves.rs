//! Attempted Monte Carlo moves per second on one core.
//!
//! cargo bench -p vesica-benches --bench moves
//! Reported as elements/s = attempted moves/s (one move = a displacement, plus a type
//! swap on multi-type shells). Each family in the random order (the names without an
//! order, as before) and in the sequential order, the default of scenes.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};

use vesica::mc::{SweepOrder, VesicleChain};
use vesica::mesh::Mesh;
use vesica::model::{
    Absent, Bend, Critical, LineTension, Material, Model, SeungNelson, Term, Typed, Uniform,
};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::spec::{place_types, TypeInfo};
use vesica::state::Shell;

fn chain<M: Material, B: Term<M>, L: Term<M>>(
    mesh: &Arc<Mesh>,
    m: M,
    b: B,
    l: L,
    soft: usize,
) -> VesicleChain<M, B, L, Absent> {
    let n = mesh.n_vertices();
    let types = [
        TypeInfo {
            name: "hard".into(),
            eps: 2.0,
            kappa: 0.1,
            count: n - soft,
        },
        TypeInfo {
            name: "soft".into(),
            eps: 2.0,
            kappa: 0.005,
            count: soft,
        },
    ];
    let mut rng = stream(1, 1);
    let t = if soft > 0 {
        place_types(&types, &mut rng)
    } else {
        vec![0; n]
    };
    let model = Arc::new(Model::new(mesh.clone(), m, b, l, Absent));
    let shell = Shell::new(mesh, mesh.positions.clone(), t);
    let mut c = VesicleChain::new(model, shell, if soft > 0 { 2 } else { 1 }, rng, 0.05);
    // A little thermalisation, so acceptance is typical of a run (~30%).
    for _ in 0..20 {
        c.sweep(1e-3);
    }
    c
}

fn bench(c: &mut Criterion) {
    let mesh = Arc::new(Mesh::icosadeltahedron(18, 10));
    let n = mesh.n_vertices() as u64;
    let mut g = c.benchmark_group("moves");
    g.throughput(Throughput::Elements(n));
    g.sample_size(30);

    for (order, suffix) in [
        (SweepOrder::Random, ""),
        (SweepOrder::Sequential, ", sequential order"),
    ] {
        let base =
            chain(&mesh, Uniform::new(2.0, 0.1), Bend(SeungNelson), Absent, 0).with_order(order);
        g.bench_function(
            format!("(18,10) stretch + seung-nelson: displacement sweep{suffix}"),
            |b| {
                b.iter_batched_ref(
                    || base_clone(&base),
                    |ch| ch.sweep(1e-3),
                    BatchSize::LargeInput,
                )
            },
        );
        let crit = chain(
            &mesh,
            Uniform::new(2.0, 0.1),
            Bend(Critical::from_degrees(14.0)),
            Absent,
            0,
        )
        .with_order(order);
        g.bench_function(
            format!("(18,10) stretch + critical angle: displacement sweep{suffix}"),
            |b| {
                b.iter_batched_ref(
                    || base_clone(&crit),
                    |ch| ch.sweep(1e-3),
                    BatchSize::LargeInput,
                )
            },
        );
        let two = chain(
            &mesh,
            Typed::new(&[(2.0, 0.1), (2.0, 0.005)]),
            Bend(SeungNelson),
            LineTension { gamma: 1e-3 },
            (n as usize) / 20,
        )
        .with_order(order);
        g.bench_function(
            format!("(18,10) two-component + line tension: displacement + swap sweep{suffix}"),
            |b| {
                b.iter_batched_ref(
                    || base_clone(&two),
                    |ch| ch.sweep(1e-3),
                    BatchSize::LargeInput,
                )
            },
        );
    }
    g.finish();
}

fn base_clone<M: Material, B: Term<M>, L: Term<M>>(
    c: &VesicleChain<M, B, L, Absent>,
) -> VesicleChain<M, B, L, Absent> {
    c.clone()
}

criterion_group!(benches, bench);
criterion_main!(benches);
