//! Hybrid Monte Carlo: the leapfrog integrator (reversibility, dt^2 energy error), the
//! sampled distribution (equipartition, agreement with the local moves under the
//! non-smooth critical-angle bending), exact downhill acceptance at T = 0, and
//! bit-for-bit continuation from a checkpointed state.

use std::sync::Arc;

use vesica::mc::hmc::{draw_momenta, kinetic, leapfrog};
use vesica::mc::{ChainState, HmcParams, VesicleChain};
use vesica::mesh::{Mesh, Vec3};
use vesica::minimize::{quench, QuenchOptions};
use vesica::model::{Absent, Bend, BendLaw, Critical, Material, Model, SeungNelson, Term, Uniform};
use vesica::sampler::Chain;
use vesica::setup::stream;
use vesica::state::Shell;

type SmoothModel = Model<Uniform, Bend<SeungNelson>, Absent, Absent>;

fn model<L: BendLaw>(p: u32, q: u32, eps: f64, kappa: f64, law: L) -> Arc<Model<Uniform, Bend<L>, Absent, Absent>> {
    let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
    Arc::new(Model::new(mesh, Uniform::new(eps, kappa), Bend(law), Absent, Absent))
}

fn sphere<M: Material, B: Term<M>>(model: &Model<M, B, Absent, Absent>) -> Shell {
    let mesh = &model.mesh;
    Shell::new(mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()])
}

/// The shell quenched to its minimum, and the minimum energy.
fn minimum(model: &SmoothModel) -> (Shell, f64) {
    let mut shell = sphere(model);
    let q = quench(
        model,
        &mut shell,
        &QuenchOptions {
            force_tolerance: 1e-11,
            max_iterations: 200_000,
        },
    );
    assert!(q.converged, "{q:?}");
    (shell, q.energy_after.total())
}

fn params(steps: u32, dt: f64) -> HmcParams {
    HmcParams {
        every: 1,
        steps,
        dt,
        target_acceptance: 0.7,
        adapt_sweeps: 0,
    }
}

/// Mean and batch-means standard error of a series (`batches` equal batches).
fn batch_mean(xs: &[f64], batches: usize) -> (f64, f64) {
    let len = xs.len() / batches;
    let means: Vec<f64> = (0..batches)
        .map(|b| xs[b * len..(b + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    let m = means.iter().sum::<f64>() / batches as f64;
    let var = means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (batches - 1) as f64;
    (m, (var / batches as f64).sqrt())
}

/// A generic, slightly thermal shape: the sphere after a few local sweeps at t.
fn thermal<M: Material, B: Term<M>>(m: &Arc<Model<M, B, Absent, Absent>>, t: f64, seed: u64) -> Shell {
    let mut chain = VesicleChain::new(m.clone(), sphere(m), 1, stream(seed, 1), 1.2 * t.sqrt());
    for _ in 0..50 {
        chain.sweep(t);
    }
    chain.shell
}

fn max_distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
}

/// Forward, momenta reversed, the same steps back: the start again, to rounding.
fn check_reversible<B: Term<Uniform>>(m: &Arc<Model<Uniform, B, Absent, Absent>>) {
    let t = 1e-2;
    let mut s = thermal(m, t, 7);
    let x0 = s.x.clone();
    let n = x0.len();
    let mut p = vec![Vec3::zeros(); n];
    draw_momenta(&mut stream(7, 2), &mut p, t);
    let (mut g, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
    leapfrog(m, &mut s, &mut p, &mut g, &mut scratch, 100, 0.05);
    let moved = max_distance(&s.x, &x0);
    p.iter_mut().for_each(|v| *v = -*v);
    leapfrog(m, &mut s, &mut p, &mut g, &mut scratch, 100, 0.05);
    let back = max_distance(&s.x, &x0);
    println!("{}: moved {moved:.3e}, returned to {back:.3e}", B::NAME);
    assert!(moved > 0.05, "the trajectory hardly moved: {moved}");
    // Edge length 1: the bound is relative to it.
    assert!(back < 1e-9, "leapfrog not reversible: {back:e}");
    assert!(s.normal_cache_error(&m.mesh) == 0.0);
}

#[test]
fn leapfrog_is_reversible() {
    check_reversible(&model(4, 0, 2.0, 1.0, SeungNelson));
    // The kink of the critical angle does not spoil it (the gradient is a function of x).
    check_reversible(&model(4, 0, 2.0, 1.0, Critical::from_degrees(12.0)));
}

#[test]
fn energy_error_shrinks_like_dt_squared() {
    let m = model(4, 0, 2.0, 1.0, SeungNelson);
    let t = 1e-3;
    let s0 = thermal(&m, t, 11);
    let n = s0.x.len();
    let total_time = 1.6;
    let mut errors = Vec::new();
    for dt in [0.04, 0.02, 0.01] {
        let steps = (total_time / dt as f64).round() as u32;
        let mut sum = 0.0;
        for j in 0..4 {
            let mut s = s0.clone();
            let mut p = vec![Vec3::zeros(); n];
            draw_momenta(&mut stream(11, 10 + j), &mut p, t);
            let h0 = m.energies(&s).total() + kinetic(&p);
            let (mut g, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
            leapfrog(&m, &mut s, &mut p, &mut g, &mut scratch, steps, dt);
            sum += (m.energies(&s).total() + kinetic(&p) - h0).abs();
        }
        println!("dt {dt}: sum |dH| = {sum:.4e}");
        errors.push(sum);
    }
    for k in 0..2 {
        let ratio = errors[k] / errors[k + 1];
        assert!((2.5..=6.0).contains(&ratio), "halving dt divided |dH| by {ratio}");
    }
}
