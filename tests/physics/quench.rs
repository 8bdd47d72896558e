//! The quench (L-BFGS, with smoothing on kinked energies, and FIRE): it never raises the
//! energy, it converges on a buckled shell, what it finds is a local minimum (kicked and
//! re-quenched, it comes back; no direction lowers a critical-angle minimum), the two
//! methods agree on a smooth energy, and every stop is recorded with its criterion.

use std::sync::{Arc, OnceLock};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use vesica::mesh::{centroid, Mesh, Vec3};
use vesica::minimize::{
    quench, quench_watched, QuenchMethod, QuenchOptions, QuenchReport, StopCriterion,
};
use vesica::model::{
    Absent, Bend, Critical, LineTension, Material, Model, Pressure, SeungNelson, Term, Typed,
    Uniform,
};
use vesica::spec::Continuum;
use vesica::state::Shell;

/// `x` plus uniform noise in [-noise, noise) per component.
fn perturbed(x: &[Vec3], rng: &mut ChaCha8Rng, noise: f64) -> Vec<Vec3> {
    x.iter()
        .map(|p| {
            p + Vec3::new(
                rng.random_range(-noise..noise),
                rng.random_range(-noise..noise),
                rng.random_range(-noise..noise),
            )
        })
        .collect()
}

fn noisy_shell(mesh: &Mesh, seed: u64, noise: f64, n_types: u8) -> Shell {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = perturbed(&mesh.positions, &mut rng, noise);
    let t = (0..mesh.n_vertices())
        .map(|_| rng.random_range(0..n_types))
        .collect();
    Shell::new(mesh, x, t)
}

/// <(R_i - <R>)^2> / <R>^2 of the vertex distances from the centroid.
fn asphericity(x: &[Vec3]) -> f64 {
    let c = centroid(x);
    let r: Vec<f64> = x.iter().map(|v| (v - c).norm()).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    r.iter().map(|ri| (ri - mean) * (ri - mean)).sum::<f64>() / r.len() as f64 / (mean * mean)
}

/// Quenches a copy of `s` with the given budget and checks the report against the shell.
fn checked_quench<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    s: &Shell,
    opts: &QuenchOptions,
) -> (Shell, QuenchReport) {
    let mut q = s.clone();
    let r = quench(model, &mut q, opts);
    assert_eq!(q.types, s.types, "the quench moves positions only");
    assert_eq!(
        q.normal_cache_error(&model.mesh),
        0.0,
        "normals must be in sync on return"
    );
    assert_eq!(r.energy_before, model.energies(s));
    assert_eq!(
        r.energy_after,
        model.energies(&q),
        "reported energy is the returned shell's"
    );
    assert!(r.iterations <= opts.max_iterations);
    assert_eq!(r.converged, r.criterion != StopCriterion::Cap);
    if matches!(
        r.criterion,
        StopCriterion::Force | StopCriterion::Subgradient
    ) {
        assert!(r.max_subgradient <= opts.force_tolerance, "{r:?}");
    }
    if r.criterion == StopCriterion::Force {
        assert_eq!(r.max_subgradient, r.max_force);
    }
    if opts.method == QuenchMethod::Fire || !model.kinked() {
        assert_eq!(r.max_subgradient, r.max_force, "{r:?}");
    }
    assert!(
        r.energy_after.total() <= r.energy_before.total(),
        "quench raised the energy: {} -> {} after {} iterations",
        r.energy_before.total(),
        r.energy_after.total(),
        r.iterations
    );
    (q, r)
}

/// Short budgets (stopping mid-flight, possibly uphill) and a long one.
fn never_raises<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    s: &Shell,
    what: &str,
) {
    for method in [QuenchMethod::Fire, QuenchMethod::Lbfgs] {
        never_raises_by(model, s, &format!("{what}, {}", method.name()), method);
    }
}

fn never_raises_by<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    s: &Shell,
    what: &str,
    method: QuenchMethod,
) {
    let mut last = f64::INFINITY;
    for max_iterations in [0, 1, 3, 7, 20, 60, 200, 3000] {
        let opts = QuenchOptions {
            method,
            force_tolerance: 1e-7,
            max_iterations,
            ..QuenchOptions::default()
        };
        let (_, r) = checked_quench(model, s, &opts);
        if max_iterations == 0 {
            assert_eq!(r.energy_after, r.energy_before);
        }
        if max_iterations == 3000 {
            println!(
                "{what}: E {:.6} -> {:.6}, max force {:.2e}, {} iterations",
                r.energy_before.total(),
                r.energy_after.total(),
                r.max_force,
                r.iterations
            );
            assert!(r.energy_after.total() < r.energy_before.total());
            assert!(r.energy_after.total() <= last);
        }
        last = r.energy_after.total();
    }
}

#[test]
fn quench_never_raises_the_energy() {
    let mesh = Arc::new(Mesh::icosadeltahedron(4, 2));
    let two = Typed::new(&[(2.0, 0.5), (0.7, 0.05)]);
    for seed in 1..4 {
        let s1 = noisy_shell(&mesh, seed, 0.1, 1);
        let s2 = noisy_shell(&mesh, seed, 0.1, 2);
        let u = Uniform::new(2.0, 0.3);
        never_raises(
            &Model::new(mesh.clone(), u.clone(), Bend(SeungNelson), Absent, Absent),
            &s1,
            &format!("seed {seed} SN"),
        );
        never_raises(
            &Model::new(
                mesh.clone(),
                u.clone(),
                Bend(Critical::from_degrees(10.0)),
                Absent,
                Pressure { p: 0.02 },
            ),
            &s1,
            &format!("seed {seed} critical + pressure"),
        );
        never_raises(
            &Model::new(
                mesh.clone(),
                two.clone(),
                Bend(SeungNelson),
                LineTension { gamma: 0.5 },
                Absent,
            ),
            &s2,
            &format!("seed {seed} two types + line tension"),
        );
    }
}

/// Two types (2, 0.5) and (0.7, 0.05) with a strong line tension (0.5).
fn two_types(mesh: Arc<Mesh>) -> Model<Typed, Bend<SeungNelson>, LineTension, Absent> {
    Model::new(
        mesh,
        Typed::new(&[(2.0, 0.5), (0.7, 0.05)]),
        Bend(SeungNelson),
        LineTension { gamma: 0.5 },
        Absent,
    )
}

/// Every budget from 0 to 400 steps on a small shell, so that some stop just after
/// FIRE has stepped uphill (the case the best-configuration tracking is for).
#[test]
fn fire_never_raises_the_energy_whatever_the_budget() {
    let mesh = Arc::new(Mesh::icosadeltahedron(3, 2));
    let s = noisy_shell(&mesh, 5, 0.1, 2);
    let model = two_types(mesh);
    // The trajectory is the same whatever the budget, so the best configuration seen
    // within a budget can only improve as the budget grows.
    let mut last = f64::INFINITY;
    for max_iterations in 0..400 {
        let (_, r) = checked_quench(
            &model,
            &s,
            &QuenchOptions {
                method: QuenchMethod::Fire,
                force_tolerance: 1e-9,
                max_iterations,
                energy_tolerance: 0.0,
                ..QuenchOptions::default()
            },
        );
        assert!(
            r.energy_after.total() <= last,
            "budget {max_iterations}: {} after {last}",
            r.energy_after.total()
        );
        last = r.energy_after.total();
    }
}

#[test]
fn quench_is_bitwise_deterministic() {
    let mesh = Arc::new(Mesh::icosadeltahedron(3, 2));
    let s = noisy_shell(&mesh, 9, 0.1, 2);
    let model = two_types(mesh);
    for method in [QuenchMethod::Fire, QuenchMethod::Lbfgs] {
        for kinked in [false, true] {
            let opts = QuenchOptions {
                method,
                force_tolerance: 1e-9,
                max_iterations: 500,
                ..QuenchOptions::default()
            };
            let (a, ra, b, rb) = if kinked {
                let m = Model::new(
                    model.mesh.clone(),
                    model.material.clone(),
                    Bend(Critical::from_degrees(8.0)),
                    LineTension { gamma: 0.5 },
                    Absent,
                );
                let (a, ra) = checked_quench(&m, &s, &opts);
                let (b, rb) = checked_quench(&m, &s, &opts);
                (a, ra, b, rb)
            } else {
                let (a, ra) = checked_quench(&model, &s, &opts);
                let (b, rb) = checked_quench(&model, &s, &opts);
                (a, ra, b, rb)
            };
            assert_eq!(a, b);
            assert_eq!(ra, rb);
        }
    }
}

/// A watcher that says stop gives None at once; one that only watches changes nothing.
#[test]
fn a_watched_quench_stops_when_told_and_is_otherwise_unchanged() {
    let mesh = Arc::new(Mesh::icosadeltahedron(3, 2));
    let s = noisy_shell(&mesh, 4, 0.1, 1);
    let model = Model::new(
        mesh,
        Uniform::new(2.0, 0.3),
        Bend(Critical::from_degrees(6.0)),
        Absent,
        Absent,
    );
    for method in [QuenchMethod::Fire, QuenchMethod::Lbfgs] {
        let opts = QuenchOptions {
            method,
            max_iterations: 2000,
            ..QuenchOptions::default()
        };
        let (plain, r) = checked_quench(&model, &s, &opts);
        let mut calls = 0u64;
        let mut w = s.clone();
        let watched = quench_watched(&model, &mut w, &opts, |_, f| {
            calls += 1;
            assert!(f.is_finite());
            true
        })
        .unwrap();
        assert_eq!((w, watched), (plain, r));
        assert!(calls >= 2, "{calls} calls");
        for stop_at in [1u64, 2, 10] {
            let mut n = 0;
            let mut w = s.clone();
            let out = quench_watched(&model, &mut w, &opts, |_, _| {
                n += 1;
                n < stop_at
            });
            assert!(
                out.is_none(),
                "{}: not stopped at call {stop_at}",
                method.name()
            );
            assert_eq!(n, stop_at);
        }
    }
}

type Buckling = Model<Uniform, Bend<SeungNelson>, Absent, Absent>;

/// The (12,3) shell at FvK number 3500, quenched from a barely perturbed sphere
/// (computed once, shared by the tests that need it).
fn buckled() -> &'static (Buckling, Shell, Shell, QuenchReport) {
    static CELL: OnceLock<(Buckling, Shell, Shell, QuenchReport)> = OnceLock::new();
    CELL.get_or_init(|| {
        let mesh = Arc::new(Mesh::icosadeltahedron(12, 3));
        let kappa = Continuum::kappa_for_gamma(2.0, 3500.0, mesh.radius);
        let model = Model::new(mesh.clone(), Uniform::new(2.0, kappa), Bend(SeungNelson), Absent, Absent);
        let mut rng = ChaCha8Rng::seed_from_u64(3500);
        let start = Shell::new(&mesh, perturbed(&mesh.positions, &mut rng, 1e-3), vec![0; mesh.n_vertices()]);
        let opts = QuenchOptions { force_tolerance: 1e-6, max_iterations: 200_000, ..QuenchOptions::default() };
        let t = Instant::now();
        let (q, r) = checked_quench(&model, &start, &opts);
        println!(
            "(12,3) N = {}, kappa~ = {kappa:.5}: E {:.6} -> {:.6} (stretch {:.6}, bend {:.6}; {:.3e} per vertex), \
             max force {:.2e}, {} iterations, {:.2} s",
            mesh.n_vertices(),
            r.energy_before.total(),
            r.energy_after.total(),
            r.energy_after.stretch,
            r.energy_after.bend,
            r.energy_after.total() / mesh.n_vertices() as f64,
            r.max_force,
            r.iterations,
            t.elapsed().as_secs_f64()
        );
        (model, start, q, r)
    })
}

#[test]
fn quench_converges_to_a_buckled_shell() {
    let (model, start, q, r) = buckled();
    assert!(
        r.converged,
        "max force {:.3e} after {} iterations",
        r.max_force, r.iterations
    );
    assert!(r.max_force <= 1e-6);
    assert!(r.energy_after.total() < r.energy_before.total());
    let (a0, a1) = (asphericity(&start.x), asphericity(&q.x));
    let sphere = asphericity(&model.mesh.positions);
    println!("asphericity: sphere {sphere:.3e}, start {a0:.3e}, quenched {a1:.3e}");
    assert!(
        a1 > 1e-4 && a1 > 10.0 * sphere,
        "not buckled: asphericity {a1:.3e} (sphere {sphere:.3e})"
    );
}

/// Kicked by 1e-3 and re-quenched, the shell comes back to the same energy. Compared at
/// a force tolerance of 1e-9: at 1e-6 the soft collective modes are still ~2e-9 (relative)
/// above the bottom, which would swamp a tight comparison.
#[test]
fn quenched_shell_is_a_local_minimum() {
    const REL_TOL: f64 = 1e-10;
    let (model, _, q, r) = buckled();
    let opts = QuenchOptions {
        force_tolerance: 1e-9,
        max_iterations: 200_000,
        ..QuenchOptions::default()
    };
    let (bottom, rb) = checked_quench(model, q, &opts);
    assert!(rb.converged);
    let e_min = rb.energy_after.total();
    let rel_1e6 = (r.energy_after.total() - e_min) / e_min.abs();
    println!(
        "refined to 1e-9: E {e_min:.15}, {} iterations; the 1e-6 result was {rel_1e6:+.2e} above",
        rb.iterations
    );
    assert!(
        (0.0..1e-8).contains(&rel_1e6),
        "the 1e-6 quench was not at the minimum: {rel_1e6:e}"
    );
    for seed in 1..4 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let kicked = Shell::new(
            &model.mesh,
            perturbed(&bottom.x, &mut rng, 1e-3),
            bottom.types.clone(),
        );
        let (_, rk) = checked_quench(model, &kicked, &opts);
        let e = rk.energy_after.total();
        let rel = (e - e_min) / e_min.abs();
        println!(
            "kick {seed}: E {:.15} -> {e:.15} (relative to the minimum {rel:+.2e}), max force {:.2e}, {} iterations",
            rk.energy_before.total(),
            rk.max_force,
            rk.iterations
        );
        assert!(rk.converged);
        assert!(
            rk.energy_before.total() > e_min,
            "a kick must cost energy at a minimum"
        );
        assert!(
            rel.abs() <= REL_TOL,
            "came back to {e}, not {e_min} (relative {rel:e})"
        );
    }
}

/// FIRE and L-BFGS on the (12,3) Seung-Nelson shell at gamma 3500 from the same start:
/// the same minimum to 1e-10 relative (the bar the FIRE quench was held to).
#[test]
fn fire_and_lbfgs_find_the_same_smooth_minimum() {
    let (model, _, q, _) = buckled();
    let tight = |method| QuenchOptions {
        method,
        force_tolerance: 1e-9,
        max_iterations: 200_000,
        ..QuenchOptions::default()
    };
    let (_, rl) = checked_quench(model, q, &tight(QuenchMethod::Lbfgs));
    let (_, rf) = checked_quench(model, q, &tight(QuenchMethod::Fire));
    let (el, ef) = (rl.energy_after.total(), rf.energy_after.total());
    println!(
        "L-BFGS {el:.15} ({} evaluations, {}), FIRE {ef:.15} ({} steps)",
        rl.iterations,
        rl.criterion.name(),
        rf.iterations
    );
    assert!(rl.converged && rf.converged);
    assert!((el - ef).abs() <= 1e-10 * ef.abs(), "{el} vs {ef}");
}

/// A small critical-angle shell (gamma 800, theta_c 4 degrees, the benchmark's), buckled
/// from noisy spheres: the smoothing L-BFGS quench stops by a rule that means a minimum,
/// never above FIRE's result, and kicked and re-quenched it comes back no higher (to
/// 1e-7 relative): what it returns is a minimum of the exact energy, not a point on the
/// way.
#[test]
fn critical_angle_quench_reaches_a_minimum_no_higher_than_fire() {
    let mesh = Arc::new(Mesh::icosadeltahedron(5, 2));
    let kappa = Continuum::kappa_for_gamma(2.0, 800.0, mesh.radius);
    let model = Model::new(
        mesh.clone(),
        Uniform::new(2.0, kappa),
        Bend(Critical::from_degrees(4.0)),
        Absent,
        Absent,
    );
    for seed in 1..4 {
        let s = noisy_shell(&mesh, seed, 0.08, 1);
        let fire = QuenchOptions {
            method: QuenchMethod::Fire,
            max_iterations: 100_000,
            energy_tolerance: 0.0,
            ..QuenchOptions::default()
        };
        let (_, rf) = checked_quench(&model, &s, &fire);
        let (q, rl) = checked_quench(&model, &s, &QuenchOptions::default());
        let (el, ef) = (rl.energy_after.total(), rf.energy_after.total());
        println!(
            "seed {seed}: E {:.6e} -> L-BFGS {el:.8e} ({} evaluations, {} stages, {}, max subgradient {:.1e}) / FIRE {ef:.8e} ({} steps, {})",
            rl.energy_before.total(), rl.iterations, rl.stages, rl.criterion.name(), rl.max_subgradient, rf.iterations, rf.criterion.name()
        );
        assert!(rl.converged, "{rl:?}");
        assert!(rl.stages as usize >= vesica::minimize::SMOOTHING.len());
        assert!(
            el <= ef * (1.0 + 1e-9),
            "seed {seed}: L-BFGS {el} above FIRE {ef}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let kicked = Shell::new(&mesh, perturbed(&q.x, &mut rng, 1e-4), q.types.clone());
        let (_, rk) = checked_quench(&model, &kicked, &QuenchOptions::default());
        let ek = rk.energy_after.total();
        println!(
            "  kicked: {:.8e} -> {ek:.8e} ({})",
            rk.energy_before.total(),
            rk.criterion.name()
        );
        assert!(rk.energy_before.total() > el);
        assert!(
            ek <= el * (1.0 + 1e-7),
            "seed {seed}: came back to {ek}, above {el}"
        );
    }
}

/// On a shell large enough for the evaluations to run on the pool, the L-BFGS quench
/// gives the same shell and report on 1, 2 and 3 threads.
#[test]
fn the_quench_is_the_same_on_any_thread_count() {
    let mesh = Arc::new(Mesh::icosadeltahedron(45, 0));
    assert!(mesh.n_vertices() >= vesica::minimize::lbfgs::PAR_MIN_VERTICES);
    let s = noisy_shell(&mesh, 5, 0.05, 1);
    let m = Model::new(
        mesh,
        Uniform::new(2.0, 0.05),
        Bend(Critical::from_degrees(4.0)),
        Absent,
        Absent,
    );
    let opts = QuenchOptions {
        max_iterations: 150,
        ..QuenchOptions::default()
    };
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| checked_quench(&m, &s, &opts))
    };
    let (a, ra) = on(1);
    for threads in [2, 3] {
        let (b, rb) = on(threads);
        assert_eq!(ra, rb, "{threads} threads");
        assert!(a == b, "{threads} threads: another shell");
    }
}
