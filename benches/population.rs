//! Parallel speed-up of population annealing, and the cost of one temperature step.
//!
//! cargo bench -p vesica-benches --bench population -- --warm-up-time 1 --measurement-time 3
//! The population is 8 replicas of a two-type (7,4) shell (N = 932, line tension,
//! critical-angle bending: swap lists and every cache are cloned at a resampling). One
//! iteration = one temperature step (reweight, ESS, resample: with ess_fraction = 1 every
//! step with unequal weights resamples) then 5 sweeps of every replica. The speed-up on 2
//! threads is median(1 thread) / median(2 threads) of "step + 5 sweeps".

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};

use vesica::mc::VesicleChain;
use vesica::mesh::Mesh;
use vesica::model::{Absent, Bend, Critical, LineTension, Model, Typed};
use vesica::rng::stream;
use vesica::sampler::{Population, PopulationOptions, Resampling};
use vesica::spec::{place_types, Continuum, TypeInfo};
use vesica::state::Shell;

type Chain = VesicleChain<Typed, Bend<Critical>, LineTension, Absent>;

const SEED: u64 = 1;
const R: usize = 8;
const SWEEPS: u64 = 5;
/// The two temperatures an iteration steps between (alternately down and up).
const T: [f64; 2] = [1.0e-4, 0.97e-4];

fn population(mesh: &Arc<Mesh>) -> Population<Chain> {
    let n = mesh.n_vertices();
    let kappa = Continuum::kappa_for_gamma(2.0, 800.0, mesh.radius);
    let types = [
        TypeInfo {
            name: "hard".into(),
            eps: 2.0,
            kappa,
            count: n - 3 * n / 10,
        },
        TypeInfo {
            name: "soft".into(),
            eps: 0.5,
            kappa: 0.1 * kappa,
            count: 3 * n / 10,
        },
    ];
    let model = Arc::new(Model::new(
        mesh.clone(),
        Typed::new(&types.iter().map(|t| (t.eps, t.kappa)).collect::<Vec<_>>()),
        Bend(Critical::from_degrees(4.0)),
        LineTension { gamma: 0.05 },
        Absent,
    ));
    let chains = (0..R)
        .map(|r| {
            let mut rng = stream(SEED, r as u64 + 1);
            let t = place_types(&types, &mut rng);
            let shell = Shell::new(mesh, mesh.positions.clone(), t);
            VesicleChain::new(model.clone(), shell, types.len(), rng, 0.05)
        })
        .collect();
    let opts = PopulationOptions {
        ess_fraction: 1.0,
        resampling: Resampling::Systematic,
    };
    let mut pop = Population::new(chains, stream(SEED, 0), opts, SEED);
    pop.run_sweeps(20, T[0]);
    pop
}

fn bench(c: &mut Criterion) {
    let mesh = Arc::new(Mesh::icosadeltahedron(7, 4));
    let n = mesh.n_vertices() as u64;
    let mut g = c.benchmark_group("population");
    g.sample_size(20);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut pop = population(&mesh);
        let mut k = 0usize;
        // Attempted moves: a sweep is N displacement and N swap attempts.
        g.throughput(Throughput::Elements(2 * n * SWEEPS * R as u64));
        g.bench_function(
            format!("{threads} thread(s): step + {SWEEPS} sweeps, {R} replicas of (7,4)"),
            |b| {
                b.iter(|| {
                    let (a, t) = (T[k % 2], T[(k + 1) % 2]);
                    pool.install(|| {
                        pop.step(a, t);
                        pop.run_sweeps(SWEEPS, t);
                    });
                    k += 1;
                })
            },
        );
        let resampled = pop.history().iter().filter(|r| r.resampled).count();
        println!(
            "    {threads} thread(s): {} steps, {resampled} resampled, {} clones",
            pop.history().len(),
            pop.clones()
        );
    }
    // The serial part alone: one step from a population of 8 distinct replicas (so it
    // resamples), clones included; the population is rebuilt outside the timing.
    let pop = population(&mesh);
    let (chains, state) = (pop.chains.clone(), pop.state());
    g.throughput(Throughput::Elements(1));
    g.bench_function(format!("one step with resampling, {R} replicas"), |b| {
        b.iter_batched(
            || Population::from_state(chains.clone(), state.clone()),
            |mut p| {
                assert!(p.step(T[0], T[1]).resampled);
                p
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
