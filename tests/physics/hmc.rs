//! Hybrid Monte Carlo: the leapfrog integrator (reversibility, dt^2 energy error), the
//! sampled distribution (equipartition, agreement with the local moves under the
//! non-smooth critical-angle bending), exact downhill acceptance at T = 0, and
//! bit-for-bit continuation from a checkpointed state.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use vesica::mc::hmc::{draw_momenta, kinetic, leapfrog};
use vesica::mc::{ChainState, HmcParams, VesicleChain};
use vesica::mesh::{Mesh, Vec3};
use vesica::model::{Absent, Bend, BendLaw, Critical, Material, Model, SeungNelson, Term, Uniform};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

use crate::support::quench_to_minimum;

type SmoothModel = Model<Uniform, Bend<SeungNelson>, Absent, Absent>;

fn model<L: BendLaw>(
    p: u32,
    q: u32,
    eps: f64,
    kappa: f64,
    law: L,
) -> Arc<Model<Uniform, Bend<L>, Absent, Absent>> {
    let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
    Arc::new(Model::new(
        mesh,
        Uniform::new(eps, kappa),
        Bend(law),
        Absent,
        Absent,
    ))
}

fn sphere<M: Material, B: Term<M>>(model: &Model<M, B, Absent, Absent>) -> Shell {
    let mesh = &model.mesh;
    Shell::new(mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()])
}

/// The shell quenched to its minimum, and the minimum energy.
fn minimum(model: &SmoothModel) -> (Shell, f64) {
    let mut shell = sphere(model);
    let e = quench_to_minimum(model, &mut shell);
    (shell, e)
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
fn thermal<M: Material, B: Term<M>>(
    m: &Arc<Model<M, B, Absent, Absent>>,
    t: f64,
    seed: u64,
) -> Shell {
    let mut chain = VesicleChain::new(m.clone(), sphere(m), 1, stream(seed, 1), 1.2 * t.sqrt());
    for _ in 0..50 {
        chain.sweep(t);
    }
    chain.shell
}

fn max_distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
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
    let total_time: f64 = 1.6;
    let mut errors = Vec::new();
    for dt in [0.04, 0.02, 0.01] {
        let steps = (total_time / dt).round() as u32;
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
        assert!(
            (2.5..=6.0).contains(&ratio),
            "halving dt divided |dH| by {ratio}"
        );
    }
}

/// <E - E_min> / ((3N - 6) T / 2) and its batch-means standard error over `samples`
/// trajectories after a burn-in, `trajectory` doing one trajectory and returning E.
fn equipartition_ratio(
    n: usize,
    t: f64,
    e_min: f64,
    samples: usize,
    mut trajectory: impl FnMut() -> f64,
) -> (f64, f64) {
    for _ in 0..200 {
        trajectory();
    }
    let xs: Vec<f64> = (0..samples).map(|_| trajectory() - e_min).collect();
    let (m, se) = batch_mean(&xs, 40);
    let expected = (3 * n - 6) as f64 * t / 2.0;
    (m / expected, se / expected)
}

#[test]
fn hmc_alone_follows_equipartition() {
    let m = model(3, 0, 2.0, 1.0, SeungNelson);
    let (shell, e_min) = minimum(&m);
    let n = shell.x.len();
    let t = 1e-6;
    let (steps, dt) = (20, 0.15);
    let mut chain = VesicleChain::new(m.clone(), shell.clone(), 1, stream(3, 1), 0.0)
        .with_hmc(params(steps, dt));
    let (ratio, se) = equipartition_ratio(n, t, e_min, 4000, || {
        chain.hmc_trajectory(t);
        chain.energy.total()
    });
    let acc = chain.stats.hmc.rate();
    println!("HMC: ratio {ratio:.4} +- {se:.4}, acceptance {acc:.3}");
    assert!((0.5..0.98).contains(&acc), "acceptance {acc}");
    assert!(
        (ratio - 1.0).abs() < 4.0 * se && se < 0.02,
        "ratio {ratio} +- {se}"
    );
    let (_, drift) = chain.resync();
    assert!(drift.abs() < 1e-12, "{drift}");

    // The same trajectories accepted on dE alone (dK dropped), from the equilibrated
    // configuration: they sample the wrong law (they drift down to the minimum).
    let mut s = chain.shell.clone();
    let mut rng = stream(3, 2);
    let (mut p, mut g, mut scratch) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n], Vec::new());
    let mut e = m.energies(&s).total();
    let (wrong, wrong_se) = equipartition_ratio(n, t, e_min, 4000, || {
        let keep = s.clone();
        draw_momenta(&mut rng, &mut p, t);
        leapfrog(&m, &mut s, &mut p, &mut g, &mut scratch, steps, dt);
        let e1 = m.energies(&s).total();
        if vesica::mc::metropolis(e1 - e, t, &mut rng) {
            e = e1;
        } else {
            s = keep;
        }
        e
    });
    println!("dK dropped: ratio {wrong:.4} +- {wrong_se:.4}");
    assert!(
        (wrong - 1.0).abs() > 10.0 * wrong_se.max(se),
        "a wrong acceptance passed: {wrong} +- {wrong_se}"
    );
}

/// Batch means of the stretch and bend energies over `count` steps after `burn`.
fn stretch_and_bend(
    chain: &mut CritChain,
    burn: usize,
    count: usize,
    mut step: impl FnMut(&mut CritChain),
) -> [(f64, f64); 2] {
    for _ in 0..burn {
        step(chain);
    }
    let (mut s, mut b) = (Vec::with_capacity(count), Vec::with_capacity(count));
    for _ in 0..count {
        step(chain);
        s.push(chain.energy.stretch);
        b.push(chain.energy.bend);
    }
    [batch_mean(&s, 20), batch_mean(&b, 20)]
}

#[test]
fn hmc_and_local_moves_agree_with_critical_angle_bending() {
    // (2,0), theta_c = 12 deg: at T = 0.01 about a quarter of the edges are past the
    // kink at any time, at T = 0.02 about nine in ten (the shell crumples in between,
    // where both samplers mix too slowly for a short test).
    let m = model(2, 0, 2.0, 1.0, Critical::from_degrees(12.0));
    let mut means = Vec::new();
    for (k, t) in [0.01f64, 0.02].into_iter().enumerate() {
        let seed = 20 + k as u64;
        // A common equilibrated start and an adapted dt, from the mixed chain.
        let mut mixed = VesicleChain::new(m.clone(), sphere(&m), 1, stream(seed, 1), t.sqrt())
            .with_hmc(HmcParams {
                adapt_sweeps: 1000,
                ..params(20, 0.1)
            });
        for _ in 0..2000 {
            mixed.sweep(t);
        }
        let dt = mixed.hmc_dt().unwrap();
        let mut local =
            VesicleChain::new(m.clone(), mixed.shell.clone(), 1, stream(seed, 2), t.sqrt());
        let mut hmc = VesicleChain::new(m.clone(), mixed.shell.clone(), 1, stream(seed, 3), 0.0)
            .with_hmc(params(20, dt));
        let by_local = stretch_and_bend(&mut local, 5000, 100_000, |c| c.sweep(t));
        let by_hmc = stretch_and_bend(&mut hmc, 1000, 20_000, |c| {
            c.hmc_trajectory(t);
        });
        assert_eq!(hmc.stats.displacement.tried, 0);
        let acc = hmc.stats.hmc.rate();
        assert!((0.4..0.95).contains(&acc), "HMC acceptance {acc}");
        for (name, l, h) in [
            ("stretch", by_local[0], by_hmc[0]),
            ("bend", by_local[1], by_hmc[1]),
        ] {
            let se = (l.1 * l.1 + h.1 * h.1).sqrt();
            println!(
                "T = {t}: {name} local {:.5} +- {:.5}, HMC {:.5} +- {:.5} ({:.1} se), acceptance {acc:.2}, dt {dt:.3}",
                l.0, l.1, h.0, h.1, (l.0 - h.0) / se
            );
            assert!(
                (l.0 - h.0).abs() < 5.0 * se,
                "T = {t}: {name} {l:?} (local) vs {h:?} (HMC)"
            );
        }
        means.push([by_local, by_hmc]);
    }
    // Both samplers resolve the temperature: the two temperatures differ by far more.
    for term in 0..2 {
        for sampler in 0..2 {
            let (a, b) = (means[0][sampler][term], means[1][sampler][term]);
            let se = (a.1 * a.1 + b.1 * b.1).sqrt();
            assert!((b.0 - a.0).abs() > 50.0 * se, "term {term}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn zero_temperature_accepts_only_downhill() {
    let m = model(3, 0, 2.0, 1.0, Critical::from_degrees(12.0));
    let start = thermal(&m, 1e-2, 5);
    let mut chain =
        VesicleChain::new(m.clone(), start, 1, stream(5, 2), 0.0).with_hmc(params(10, 0.1));
    let mut e = chain.energy.total();
    let e_start = e;
    for _ in 0..200 {
        let before = chain.shell.clone();
        let tr = chain.hmc_trajectory(0.0);
        let now = chain.energy.total();
        assert!(now <= e, "the energy rose from {e} to {now} at T = 0");
        if tr.accepted {
            assert!(tr.delta_e <= 0.0);
            assert_eq!(now, m.energies(&chain.shell).total());
        } else {
            // Restored bit for bit.
            assert_eq!(chain.shell, before);
        }
        e = now;
    }
    let s = chain.stats.hmc;
    println!(
        "T = 0: E {e_start:.5} -> {e:.5}, accepted {} of {}",
        s.accepted, s.tried
    );
    assert!(s.accepted > 10 && e < e_start);
}

type CritChain = VesicleChain<Uniform, Bend<Critical>, Absent, Absent>;

fn same_bits(a: &ChainState, b: &ChainState) -> bool {
    let bits = |s: &ChainState| -> Vec<u64> { s.x.iter().flatten().map(|v| v.to_bits()).collect() };
    a == b && bits(a) == bits(b)
}

#[test]
fn checkpointed_chain_continues_bit_for_bit() {
    let m = model(3, 0, 2.0, 1.0, Critical::from_degrees(12.0));
    let t = 1e-2;
    let hp = HmcParams {
        every: 3,
        steps: 10,
        dt: 0.05,
        target_acceptance: 0.7,
        adapt_sweeps: 60,
    };
    let mut a: CritChain =
        VesicleChain::new(m.clone(), sphere(&m), 1, stream(9, 1), 0.1).with_hmc(hp);
    for _ in 0..40 {
        a.sweep(t);
    }
    // Mid-adaptation, through the checkpoint's JSON.
    let json = serde_json::to_string(&a.state()).unwrap();
    let mut b: CritChain =
        VesicleChain::from_state(m.clone(), serde_json::from_str(&json).unwrap());
    assert!(same_bits(&a.state(), &b.state()));
    let mut dts = Vec::new();
    for _ in 0..80 {
        a.sweep(t);
        b.sweep(t);
        dts.push(a.hmc_dt().unwrap());
    }
    assert!(
        same_bits(&a.state(), &b.state()),
        "the rebuilt chain diverged"
    );
    assert_eq!(a.sweeps, 120);
    assert_eq!(a.stats.hmc.tried, 40);
    let h = a.hmc().unwrap();
    assert!(h.frozen && h.adaptation.count == 20, "{h:?}");
    // Frozen after sweep 60 (index 19 of dts): dt constant from there on.
    assert!(dts[19..].iter().all(|&d| d == dts[19]), "{dts:?}");
    assert_ne!(dts[19], hp.dt);
}

#[test]
fn checkpoints_without_hmc_fields_still_load() {
    let m = model(2, 0, 2.0, 1.0, Critical::from_degrees(12.0));
    let mut a: CritChain = VesicleChain::new(m.clone(), sphere(&m), 1, stream(4, 1), 0.1);
    for _ in 0..5 {
        a.sweep(1e-2);
    }
    let mut v = serde_json::to_value(a.state()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("sweeps").unwrap();
    o.remove("hmc").unwrap();
    o.get_mut("stats")
        .unwrap()
        .as_object_mut()
        .unwrap()
        .remove("hmc")
        .unwrap();
    let st: ChainState = serde_json::from_value(v).unwrap();
    assert_eq!(st.sweeps, 0);
    assert!(st.hmc.is_none());
    let mut b: CritChain = VesicleChain::from_state(m, st);
    a.sweeps = 0;
    a.sweep(1e-2);
    b.sweep(1e-2);
    assert!(same_bits(&a.state(), &b.state()));
}

#[test]
fn burn_in_adapts_dt_towards_the_target_then_freezes() {
    let m = model(3, 0, 2.0, 1.0, SeungNelson);
    let t = 1e-3;
    for (dt0, target) in [(0.005, 0.7), (0.5, 0.8)] {
        let hp = HmcParams {
            every: 1,
            steps: 10,
            dt: dt0,
            target_acceptance: target,
            adapt_sweeps: 400,
        };
        let mut chain: VesicleChain<_, _, _, _> = VesicleChain::new(
            m.clone(),
            thermal(&m, t, 3),
            1,
            stream(3, 4),
            1.2 * t.sqrt(),
        )
        .with_hmc(hp);
        for _ in 0..400 {
            chain.sweep(t);
        }
        let dt = chain.hmc_dt().unwrap();
        assert!(chain.hmc().unwrap().frozen);
        let before = chain.stats.hmc;
        let mut sum_a = 0.0;
        for _ in 0..400 {
            sum_a += chain.hmc_trajectory(t).acceptance;
        }
        assert_eq!(chain.hmc_dt(), Some(dt));
        let rate = chain.stats.hmc.since(&before).rate();
        println!(
            "dt {dt0} -> {dt:.4}: acceptance {rate:.3} (mean probability {:.3}), target {target}",
            sum_a / 400.0
        );
        assert!(
            (sum_a / 400.0 - target).abs() < 0.1,
            "mean acceptance {} for target {target}",
            sum_a / 400.0
        );
    }
}

/// Slow (about 30 s): the burn-in reaches its target on the large shell too, and
/// reports the adapted dt (for `[sampler.hmc]` defaults).
/// cargo test --release --test physics hmc::adapted_dt -- --ignored --nocapture
#[test]
#[ignore]
fn adapted_dt_at_n_6042() {
    let m = model(18, 10, 2.0, 0.696, Critical::from_degrees(4.0));
    let t = 1e-3;
    for steps in [20, 100] {
        let hp = HmcParams {
            every: 1,
            steps,
            dt: 0.02,
            target_acceptance: 0.7,
            adapt_sweeps: 100,
        };
        let mut chain: CritChain =
            VesicleChain::new(m.clone(), sphere(&m), 1, stream(1, 1), 0.05).with_hmc(hp);
        for _ in 0..100 {
            chain.sweep(t);
        }
        let before = chain.stats.hmc;
        for _ in 0..50 {
            chain.sweep(t);
        }
        let rate = chain.stats.hmc.since(&before).rate();
        println!(
            "(18,10) critical 4 deg, T = {t}, {steps} steps: adapted dt {:.4}, acceptance {rate:.2}",
            chain.hmc_dt().unwrap(),
        );
        assert!(
            (rate - 0.7).abs() < 0.2,
            "acceptance {rate} after the burn-in"
        );
    }
}

/// A fixed workload for counting instructions (a leapfrog step against a sweep at
/// N = 6042), repeatable on a loaded machine, unlike seconds; it checks only that H is
/// conserved to a fraction of T over the 20 steps:
/// valgrind --tool=callgrind --callgrind-out-file=cg.out target/release/deps/hmc-HASH \
///   --ignored --exact instruction_probe; callgrind_annotate --inclusive=yes cg.out
#[test]
#[ignore]
fn instruction_probe() {
    let m = model(18, 10, 2.0, 0.1, Critical::from_degrees(4.0));
    let n = m.mesh.n_vertices();
    let mut chain: CritChain = VesicleChain::new(m.clone(), sphere(&m), 1, stream(1, 1), 0.05);
    for _ in 0..5 {
        chain.sweep(1e-3);
    }
    let mut s = chain.shell.clone();
    let mut p = vec![Vec3::zeros(); n];
    draw_momenta(&mut stream(1, 2), &mut p, 1e-3);
    let (mut g, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
    let h0 = m.energies(&s).total() + kinetic(&p);
    leapfrog(&m, &mut s, &mut p, &mut g, &mut scratch, 20, 0.01);
    let dh = m.energies(&s).total() + kinetic(&p) - h0;
    assert!(dh.abs() < 1e-3, "dH = {dh} over 20 steps at T = 1e-3");
}

#[test]
fn trajectories_keep_types_and_the_running_energy_of_every_term() {
    // Two types with line tension and pressure: HMC moves positions only, and the
    // running energy it leaves is the fresh one, term by term, alongside local moves.
    use vesica::model::{LineTension, Pressure, Typed};
    use vesica::spec::{place_types, TypeInfo};
    let mesh = Arc::new(Mesh::icosadeltahedron(3, 0));
    let n = mesh.n_vertices();
    let info = |name: &str, eps, kappa, count| TypeInfo {
        name: name.into(),
        eps,
        kappa,
        count,
    };
    let types = [info("hard", 2.0, 1.0, n - 30), info("soft", 1.0, 0.2, 30)];
    let mut rng = stream(8, 1);
    let placed = place_types(&types, &mut rng);
    let m = Arc::new(Model::new(
        mesh.clone(),
        Typed::new(&[(2.0, 1.0), (1.0, 0.2)]),
        Bend(Critical::from_degrees(12.0)),
        LineTension { gamma: 0.05 },
        Pressure { p: 0.01 },
    ));
    let shell = Shell::new(&mesh, mesh.positions.clone(), placed);
    let t = 5e-3;
    let mut chain = VesicleChain::new(m.clone(), shell, 2, rng, 0.05).with_hmc(HmcParams {
        adapt_sweeps: 50,
        ..params(10, 0.05)
    });
    for _ in 0..100 {
        chain.sweep(t);
        let before = chain.shell.types.clone();
        chain.hmc_trajectory(t);
        assert_eq!(chain.shell.types, before, "a trajectory changed the types");
    }
    let s = chain.stats;
    assert!(s.hmc.accepted > 20 && s.swap.accepted > 0, "{s:?}");
    assert_eq!(chain.shell.normal_cache_error(&mesh), 0.0);
    let running = chain.energy;
    let (fresh, drift) = chain.resync();
    for k in 0..4 {
        let (r, f) = (running.values()[k], fresh.values()[k]);
        assert!(
            (r - f).abs() <= 1e-9 * f.abs().max(1.0),
            "term {k}: running {r} vs fresh {f}"
        );
    }
    assert!(
        fresh.line_tension > 0.0 && fresh.pressure != 0.0,
        "{fresh:?}"
    );
    assert!(drift.abs() < 1e-9);
}
