//! The colour order (`sampler.order = "colour"`) beyond what tests/physics/orders.rs
//! checks for every order (Rugh's temperature, equipartition, the exact type
//! distribution, resume from a saved state):
//!
//! 1. One chain gives bitwise the same trajectory on 1, 2 and 3 threads and on the
//!    calling thread alone, for a one-type Seung-Nelson shell, a critical-angle shell
//!    and a two-component shell with line tension; a state saved after sweeps on 2
//!    threads continues bitwise on 1.
//! 2. The parallel phases are exact: a colour sweep equals the same moves made one at a
//!    time (a serial replay of its draws through the model's own `propose` / `swap_delta`),
//!    so no move saw another's half-done work.
//! 3. The swap phase changes the type counts of colour classes (pairs are not confined
//!    to one class) and conserves the totals.
//! 4. Whole runs through the library's driver (anneal, tempering, population annealing)
//!    write bitwise the same datasets on 1, 2 and 3 threads.

use std::path::Path;
use std::sync::Arc;

use vesica::mc::{ChainState, SweepOrder, VesicleChain};
use vesica::mesh::Mesh;
use vesica::model::Uniform;
use vesica::model::{Absent, Bend, Critical, Material, Model, SeungNelson, Term};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

use crate::common::{datasets, Scene, Type};
use crate::support::{typed_chain, LtChain};

/// Large enough that classes and swap rounds span several chunks (of 16): the phases
/// really split across threads.
const P: u32 = 10;
const Q: u32 = 5;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn one_type_chain() -> VesicleChain<Uniform, Bend<SeungNelson>, Absent, Absent> {
    let mesh = Arc::new(Mesh::icosadeltahedron(P, Q));
    let n = mesh.n_vertices();
    let model = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(2.0, 0.5),
        Bend(SeungNelson),
        Absent,
        Absent,
    ));
    let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    VesicleChain::new(model, shell, 1, stream(5, 1), 0.05).with_order(SweepOrder::Colour)
}

fn critical_chain() -> VesicleChain<Uniform, Bend<Critical>, Absent, Absent> {
    let mesh = Arc::new(Mesh::icosadeltahedron(P, Q));
    let n = mesh.n_vertices();
    let model = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(2.0, 0.2),
        Bend(Critical::from_degrees(3.0)),
        Absent,
        Absent,
    ));
    let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    VesicleChain::new(model, shell, 1, stream(6, 1), 0.05).with_order(SweepOrder::Colour)
}

fn two_component_chain(seed: u64) -> LtChain {
    let mesh = Arc::new(Mesh::icosadeltahedron(P, Q));
    let n = mesh.n_vertices();
    typed_chain(
        mesh,
        &[(2.0, 0.5, n - n / 3), (1.0, 0.05, n / 3)],
        seed,
        SweepOrder::Colour,
    )
}

/// The saved state as JSON text (what a checkpoint stores): equal text, equal bits.
fn saved<M: Material, B: Term<M>, L: Term<M>, Pr: Term<M>>(
    c: &VesicleChain<M, B, L, Pr>,
) -> String {
    serde_json::to_string(&c.state()).unwrap()
}

/// Sweeps on `threads` threads (0: the calling thread, the pool unused).
fn run<M: Material, B: Term<M>, L: Term<M>, Pr: Term<M>>(
    chain: &mut VesicleChain<M, B, L, Pr>,
    threads: usize,
    sweeps: usize,
    t: f64,
) {
    chain.set_parallel(threads > 0);
    pool(threads.max(1)).install(|| {
        for _ in 0..sweeps {
            chain.sweep(t);
        }
    });
}

fn same_on_any_thread_count<M: Material, B: Term<M>, L: Term<M>, Pr: Term<M>>(
    name: &str,
    make: impl Fn() -> VesicleChain<M, B, L, Pr>,
    t: f64,
) {
    let sweeps = 12;
    let mut reference = make();
    run(&mut reference, 1, sweeps, t);
    let want = saved(&reference);
    assert!(
        reference.stats.displacement.accepted > 0,
        "{name}: nothing moved"
    );
    for threads in [0, 2, 3] {
        let mut c = make();
        run(&mut c, threads, sweeps, t);
        assert!(saved(&c) == want, "{name}: {threads} threads differ from 1");
    }
    // Saved after half the sweeps on 2 threads, continued on 1: the same.
    let mut c = make();
    run(&mut c, 2, sweeps / 2, t);
    let text = saved(&c);
    let st: ChainState = serde_json::from_str(&text).unwrap();
    let mut resumed = VesicleChain::from_state(c.model.clone(), st);
    assert_eq!(resumed.order(), SweepOrder::Colour);
    run(&mut resumed, 1, sweeps - sweeps / 2, t);
    assert!(
        saved(&resumed) == want,
        "{name}: resumed on 1 thread differs"
    );
    let (_, drift) = resumed.resync();
    assert!(
        drift.abs() < 1e-9,
        "{name}: running energy drifted by {drift}"
    );
    // A different seed is a different chain (the test could fail).
    let mut other = make();
    other.rng = stream(999, 1);
    run(&mut other, 1, sweeps, t);
    assert!(saved(&other) != want, "{name}: the seed changed nothing");
}

#[test]
fn one_type_shell_is_bitwise_the_same_on_any_thread_count() {
    same_on_any_thread_count("one type", one_type_chain, 1e-3);
}

#[test]
fn critical_angle_shell_is_bitwise_the_same_on_any_thread_count() {
    same_on_any_thread_count("critical", critical_chain, 1e-3);
}

#[test]
fn two_component_shell_is_bitwise_the_same_on_any_thread_count() {
    same_on_any_thread_count("two types", || two_component_chain(7), 2e-3);
    let c = two_component_chain(7);
    let (rounds, candidates) = c.colour_swap_rounds().unwrap();
    assert!(
        rounds >= 2 && candidates > 4 * vesica::mc::COLOUR_CHUNK,
        "{rounds} rounds of {candidates}"
    );
}

/// Type counts per colour class.
fn class_counts(mesh: &Mesh, types: &[u8]) -> Vec<usize> {
    let col = mesh.colouring();
    (0..col.n_colours())
        .map(|c| {
            col.class(c)
                .iter()
                .filter(|&&v| types[v as usize] == 1)
                .count()
        })
        .collect()
}

#[test]
fn swaps_move_types_between_colour_classes_and_conserve_the_totals() {
    let mut c = two_component_chain(8);
    let mesh = c.model.mesh.clone();
    let before = class_counts(&mesh, &c.shell.types);
    let total: usize = c.shell.types.iter().filter(|&&t| t == 1).count();
    run(&mut c, 2, 20, 2e-3);
    let after = class_counts(&mesh, &c.shell.types);
    assert_eq!(c.shell.types.iter().filter(|&&t| t == 1).count(), total);
    assert_ne!(before, after, "no class changed its composition");
    assert!(c.stats.swap.accepted > 0);
    // Attempts per sweep: the unlike pairs kept, about a third to a half of N here.
    let per_sweep = c.stats.swap.tried as f64 / 20.0;
    let n = mesh.n_vertices() as f64;
    assert!(
        per_sweep > 0.2 * n && per_sweep < n,
        "{per_sweep} swap attempts per sweep"
    );
}

/// A colour sweep replayed one move at a time, serially, from a copy of the starting
/// chain: each displacement of class c (in class order) through `propose` with the same
/// draws, then each swap. The parallel sweep must give the same configuration and the
/// same running energy, so no move read another's half-done work.
#[test]
fn a_parallel_sweep_equals_its_moves_made_one_at_a_time() {
    use vesica::mc::metropolis_with;
    use vesica::model::Displacement;
    use vesica::rng::philox::{philox4x64, unit};
    let t = 1e-3;
    let mut chain = one_type_chain();
    run(&mut chain, 3, 3, t);
    let start = chain.clone();
    run(&mut chain, 3, 1, t);
    // The replay.
    let mut rng = start.rng.clone();
    use rand::RngCore;
    let key = [rng.next_u64(), rng.next_u64()];
    let model = start.model.clone();
    let mesh = model.mesh.clone();
    let mut shell = start.shell.clone();
    let mut energy = start.energy.total();
    let mut mv = Displacement::default();
    let col = mesh.colouring();
    for c in 0..col.n_colours() {
        for &v in col.class(c) {
            let v = v as usize;
            let w = philox4x64([v as u64, 0, 1, 0], key);
            let z = start.step;
            let d = vesica::mesh::Vec3::new(
                z * (2.0 * unit(w[0]) - 1.0),
                z * (2.0 * unit(w[1]) - 1.0),
                z * (2.0 * unit(w[2]) - 1.0),
            );
            let de = model.propose(&shell, v, shell.x[v] + d, &mut mv);
            if metropolis_with(de.total(), t, unit(w[3])) {
                model.apply(&mut shell, &mv);
                energy += de.total();
            }
        }
    }
    assert_eq!(
        shell.x, chain.shell.x,
        "positions differ from the serial replay"
    );
    assert_eq!(shell.normals, chain.shell.normals);
    let rel = (energy - chain.energy.total()).abs() / energy.abs();
    assert!(
        rel < 1e-12,
        "running energy {} against {energy}",
        chain.energy.total()
    );
}

// ---- Whole runs through the driver ----

// Each scene here is a material, a sampler and the output, composed.

fn one_type(s: Scene) -> Scene {
    s.mesh(8, 4).material(2.0, 800.0)
}

fn critical(s: Scene) -> Scene {
    one_type(s)
        .set("energy.bend", "critical")
        .set("energy.theta_c_deg", 8.0)
}

fn two_types(s: Scene) -> Scene {
    s.mesh(8, 4).line_tension(0.004).types(
        &[Type::new("hard", 2.0, 0.3), Type::new("soft", 1.0, 0.01)],
        &[0.7, 0.3],
    )
}

fn output(s: Scene) -> Scene {
    s.sample_every(10).frame_every(20).checkpoint_every(20)
}

fn anneal(s: Scene) -> Scene {
    s.seed(3)
        .set("sampler.kind", "anneal")
        .set("sampler.order", "colour")
        .sweeps(60)
        .schedule("linear", 1e-3, 1e-4)
}

fn tempering(s: Scene) -> Scene {
    s.seed(4)
        .set("sampler.order", "colour")
        .temper(60, 3, 1e-4, 1e-3)
        .exchange_every(5)
}

fn population(s: Scene) -> Scene {
    s.seed(5)
        .set("sampler.kind", "population")
        .set("sampler.order", "colour")
        .sweeps(60)
        .replicas(3)
        .schedule("linear", 1e-3, 1e-4)
        .set("sampler.population.ess_fraction", 0.95)
        .set("sampler.population.every", 10)
}

fn run_file(dir: &Path, name: &str, text: &str, threads: usize) -> std::path::PathBuf {
    let scene_path = dir.join(format!("{name}.toml"));
    std::fs::write(&scene_path, text).unwrap();
    let loaded = vesica::scene::parse(&scene_path, text, &[]).unwrap();
    let out = dir.join(format!("{name}_{threads}.h5"));
    let opts = vesica::driver::RunOptions::new(
        out.clone(),
        true,
        vesica::driver::progress::Progress::Quiet,
    );
    pool(threads)
        .install(|| vesica::driver::run(&loaded, &opts))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    out
}

#[test]
fn runs_write_bitwise_the_same_file_on_one_two_and_three_threads() {
    let dir = tempfile::tempdir().unwrap();
    type Part = fn(Scene) -> Scene;
    for (material, mname) in [
        (one_type as Part, "one"),
        (critical, "critical"),
        (two_types, "two"),
    ] {
        for (sampler, sname) in [
            (anneal as Part, "anneal"),
            (tempering, "tempering"),
            (population, "population"),
        ] {
            let name = format!("{mname}_{sname}");
            let text = output(material(sampler(Scene::new()))).text();
            let files: Vec<_> = [1, 2, 3]
                .iter()
                .map(|&k| datasets(&run_file(dir.path(), &name, &text, k)))
                .collect();
            assert!(files[0].iter().any(|(n, _)| n == "/final/positions"));
            assert!(
                files[0].iter().any(|(n, _)| n == "/mesh/colour"),
                "{name}: no /mesh/colour"
            );
            for (k, other) in files[1..].iter().enumerate() {
                let names =
                    |d: &Vec<(String, Vec<u8>)>| d.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
                assert_eq!(names(&files[0]), names(other), "{name}");
                for (a, b) in files[0].iter().zip(other) {
                    assert!(a.1 == b.1, "{name}: {} differs on {} threads", a.0, k + 2);
                }
            }
        }
    }
}
