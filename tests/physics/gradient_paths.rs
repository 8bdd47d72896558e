//! The gradient's evaluation paths give the same bits, so HMC may evaluate on the rayon
//! pool without changing a trajectory: the HMC gradient (`Model::gradient`) against the
//! quench's one-pass evaluation (sequential and on the pool), a leapfrog trajectory on
//! the pool against the sequential one, and an HMC chain above the pool's threshold on
//! 1 against 3 threads.

use std::sync::Arc;

use rand::Rng;
use vesica::mc::hmc::{draw_momenta, leapfrog, leapfrog_on};
use vesica::mc::{HmcParams, VesicleChain};
use vesica::mesh::{Mesh, Vec3};
use vesica::model::{
    Absent, Bend, Critical, LineTension, Material, Model, Pressure, SeungNelson, Term, Typed,
    Uniform, PAR_MIN_VERTICES,
};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

/// The mesh's sphere, every vertex moved at random by up to 0.025 per coordinate.
fn rough(mesh: &Mesh, types: Vec<u8>) -> Shell {
    let mut rng = stream(7, 1);
    let mut d = || 0.05 * (rng.random::<f64>() - 0.5);
    let x = mesh
        .positions
        .iter()
        .map(|p| p + Vec3::new(d(), d(), d()))
        .collect();
    Shell::new(mesh, x, types)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// `Model::gradient` against `energy_gradient_smoothed(w = 0)` and its pool version on
/// 3 threads: the number of vertices whose gradient differs in any bit (must be 0).
fn differing<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    m: &Model<M, B, L, P>,
    types: Vec<u8>,
) -> (usize, usize) {
    let s = rough(&m.mesh, types);
    let n = s.x.len();
    let (mut hmc, mut one, mut par) = (
        vec![Vec3::zeros(); n],
        vec![Vec3::zeros(); n],
        vec![Vec3::zeros(); n],
    );
    m.gradient(&s, &mut hmc, &mut vec![]);
    m.energy_gradient_smoothed(&s, 0.0, &mut one, &mut vec![]);
    pool(3).install(|| m.energy_gradient_smoothed_par(&s, 0.0, &mut par, &mut vec![]));
    let count = |a: &[Vec3]| hmc.iter().zip(a).filter(|(x, y)| x != y).count();
    (count(&one), count(&par))
}

#[test]
fn the_hmc_gradient_is_the_one_pass_gradient_to_the_bit() {
    let mesh = Arc::new(Mesh::icosadeltahedron(7, 4));
    let n = mesh.n_vertices();
    let sn = Model::new(
        mesh.clone(),
        Uniform::new(1.0, 0.1),
        Bend(SeungNelson),
        Absent,
        Absent,
    );
    assert_eq!(differing(&sn, vec![0; n]), (0, 0), "Seung-Nelson");
    let critical = Model::new(
        mesh.clone(),
        Uniform::new(1.0, 0.1),
        Bend(Critical::from_degrees(10.0)),
        Absent,
        Pressure { p: 0.1 },
    );
    assert_eq!(
        differing(&critical, vec![0; n]),
        (0, 0),
        "critical angle, pressure"
    );
    let two = Model::new(
        mesh.clone(),
        Typed::new(&[(1.0, 0.1), (2.0, 0.3)]),
        Bend(Critical::from_degrees(5.0)),
        LineTension { gamma: 0.3 },
        Absent,
    );
    let types: Vec<u8> = (0..n).map(|i| u8::from(i % 3 == 0)).collect();
    assert_eq!(differing(&two, types), (0, 0), "two types, line tension");
}

#[test]
fn a_leapfrog_trajectory_on_the_pool_is_the_sequential_one() {
    let mesh = Arc::new(Mesh::icosadeltahedron(7, 4));
    let m = Model::new(
        mesh.clone(),
        Uniform::new(1.0, 0.05),
        Bend(Critical::from_degrees(8.0)),
        Absent,
        Absent,
    );
    let n = mesh.n_vertices();
    let start = rough(&mesh, vec![0; n]);
    let mut p0 = vec![Vec3::zeros(); n];
    draw_momenta(&mut stream(3, 2), &mut p0, 0.01);
    let run = |on_pool: bool| {
        let (mut s, mut p) = (start.clone(), p0.clone());
        let mut g = vec![Vec3::zeros(); n];
        if on_pool {
            pool(3)
                .install(|| leapfrog_on(&m, &mut s, &mut p, &mut g, &mut vec![], 20, 0.02, true));
        } else {
            leapfrog(&m, &mut s, &mut p, &mut g, &mut vec![], 20, 0.02);
        }
        (s.x, s.normals, p, g)
    };
    let (seq, par) = (run(false), run(true));
    assert!(seq.0 != start.x, "the trajectory moved");
    assert!(
        seq == par,
        "the pool's trajectory differs from the sequential one"
    );
}

#[test]
fn an_hmc_chain_above_the_pools_threshold_is_the_same_on_1_and_3_threads() {
    // (45,0): N = 20 252, the smallest full shell at or above the threshold.
    let mesh = Arc::new(Mesh::icosadeltahedron(45, 0));
    assert!(mesh.n_vertices() >= PAR_MIN_VERTICES);
    let m = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(1.0, 0.01),
        Bend(Critical::from_degrees(6.0)),
        Absent,
        Absent,
    ));
    let n = mesh.n_vertices();
    let hmc = HmcParams {
        every: 1,
        steps: 5,
        dt: 0.01,
        target_acceptance: 0.7,
        adapt_sweeps: 0,
    };
    let run = |threads: usize| {
        pool(threads).install(|| {
            let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
            let mut c = VesicleChain::new(m.clone(), shell, 1, stream(5, 1), 0.02).with_hmc(hmc);
            for _ in 0..2 {
                c.sweep(1e-3);
            }
            (
                c.shell.x.clone(),
                c.energy().to_bits(),
                c.stats.hmc.tried,
                c.stats.hmc.accepted,
            )
        })
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.2, 2, "one trajectory a sweep");
    assert!(one == three, "1 and 3 threads differ");
}
