//! The cost of hybrid Monte Carlo against local moves at N = 6042 ((18,10)).
//!
//! cargo bench -p vesica-benches --bench hmc -- --warm-up-time 1 --measurement-time 3
//! "sweep" is one sweep of N displacement moves; "leapfrog step" is one step of the
//! integrator (kick, drift, normals, one gradient); "trajectory / 20" is a whole
//! `hmc_trajectory` of 20 steps (momenta, 21 gradients, two energies, copies,
//! Metropolis) reported per step. A step's cost in sweep-equivalents is its time over
//! the sweep's.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};

use vesica::mc::{HmcParams, VesicleChain};
use vesica::mesh::{Mesh, Vec3};
use vesica::model::{Absent, Bend, BendLaw, Critical, Model, SeungNelson, Uniform};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

const STEPS: u32 = 20;

fn chain<L: BendLaw>(mesh: &Arc<Mesh>, law: L) -> VesicleChain<Uniform, Bend<L>, Absent, Absent> {
    let n = mesh.n_vertices();
    let model = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(2.0, 0.1),
        Bend(law),
        Absent,
        Absent,
    ));
    let shell = Shell::new(mesh, mesh.positions.clone(), vec![0; n]);
    let mut c = VesicleChain::new(model, shell, 1, stream(1, 1), 0.05).with_hmc(HmcParams {
        every: 1_000_000,
        steps: STEPS,
        dt: 0.02,
        target_acceptance: 0.7,
        adapt_sweeps: 0,
    });
    for _ in 0..20 {
        c.sweep(1e-3);
    }
    c
}

fn bench_law<L: BendLaw>(c: &mut Criterion, mesh: &Arc<Mesh>, law: L, name: &str) {
    let base = chain(mesh, law);
    let n = mesh.n_vertices();
    let mut g = c.benchmark_group(format!("hmc (18,10) {name}"));
    g.sample_size(30);
    g.bench_function("sweep", |b| {
        b.iter_batched_ref(|| base.clone(), |ch| ch.sweep(1e-3), BatchSize::LargeInput)
    });
    let model = base.model.clone();
    let (mut shell, dt) = (base.shell.clone(), 0.02);
    let mut p = vec![Vec3::zeros(); n];
    vesica::mc::hmc::draw_momenta(&mut stream(1, 2), &mut p, 1e-3);
    let mut grad = vec![Vec3::zeros(); n];
    let mut scratch = vec![Vec3::zeros(); mesh.triangles.len()];
    model.gradient(&shell, &mut grad, &mut scratch);
    g.bench_function("leapfrog step", |b| {
        b.iter(|| {
            for ((x, pv), gv) in shell.x.iter_mut().zip(p.iter_mut()).zip(&grad) {
                *pv -= dt * gv;
                *x += dt * *pv;
            }
            shell.refresh_normals(&model.mesh);
            model.gradient(&shell, &mut grad, &mut scratch);
            // Walk back and forth so the shell stays put over many iterations.
            p.iter_mut().for_each(|v| *v = -*v);
        })
    });
    g.bench_function(format!("trajectory / {STEPS}"), |b| {
        b.iter_batched_ref(
            || base.clone(),
            |ch| ch.hmc_trajectory(1e-3),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    let mesh = Arc::new(Mesh::icosadeltahedron(18, 10));
    bench_law(c, &mesh, SeungNelson, "seung-nelson");
    bench_law(c, &mesh, Critical::from_degrees(4.0), "critical 4 deg");
}

criterion_group!(benches, bench);
criterion_main!(benches);
