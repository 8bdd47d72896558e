//! Energy terms: incremental changes against full recomputations, gradients against
//! finite differences, and closed forms.
#![allow(clippy::needless_range_loop)]

use std::sync::Arc;

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use vesica::mesh::{Mesh, Vec3};
use vesica::model::{
    Absent, Bend, BendLaw, Critical, Energies, LineTension, Material, Model, Pressure, SeungNelson,
    Term, Typed, Uniform, TERM_NAMES,
};
use vesica::spec::Continuum;
use vesica::state::Shell;

/// A shell with noisy positions and random types (n_types of them).
fn random_shell(mesh: &Mesh, seed: u64, noise: f64, n_types: u8) -> Shell {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = mesh
        .positions
        .iter()
        .map(|p| {
            p + Vec3::new(
                rng.random_range(-noise..noise),
                rng.random_range(-noise..noise),
                rng.random_range(-noise..noise),
            )
        })
        .collect();
    let t = (0..mesh.n_vertices())
        .map(|_| rng.random_range(0..n_types))
        .collect();
    Shell::new(mesh, x, t)
}

fn typed3() -> Typed {
    Typed::new(&[(2.0, 0.5), (0.7, 0.05), (5.0, 2.0)])
}

/// |a - b| within 1e-10 of the term's magnitude.
fn assert_close(what: &str, inc: Energies, e0: Energies, e1: Energies) {
    let d = e1 - e0;
    for k in 0..4 {
        let scale = e0.values()[k].abs().max(e1.values()[k].abs()).max(1e-300);
        let err = (inc.values()[k] - d.values()[k]).abs();
        assert!(
            err <= 1e-10 * scale,
            "{what}: {} incremental {} vs full {} (err {err:e}, scale {scale:e})",
            TERM_NAMES[k],
            inc.values()[k],
            d.values()[k]
        );
    }
}

/// Moves and swaps on one configuration: each incremental change against recomputation,
/// and the running sum after many accepted steps against a fresh total.
fn check_increments<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    mut s: Shell,
    seed: u64,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let n = s.x.len();
    let mut running = model.energies(&s);
    for step in 0..60 {
        let v = rng.random_range(0..n);
        let d = Vec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
        );
        let e0 = model.energies(&s);
        let mut mv = vesica::model::Displacement::default();
        let de = model.propose(&s, v, s.x[v] + d, &mut mv);
        let mut moved = s.clone();
        model.apply(&mut moved, &mv);
        assert!(
            moved.normal_cache_error(&model.mesh) == 0.0,
            "cached normals must equal fresh ones bitwise"
        );
        let e1 = model.energies(&moved);
        assert_close(&format!("move {step} of vertex {v}"), de, e0, e1);
        s = moved;
        running += de;
        // Swap: a random pair, or a pair of neighbours half of the time.
        let i = rng.random_range(0..n);
        let j = if step % 2 == 0 {
            model.mesh.ring(i)[rng.random_range(0..model.mesh.degree(i))] as usize
        } else {
            rng.random_range(0..n)
        };
        if s.types[i] == s.types[j] {
            continue;
        }
        let e0 = model.energies(&s);
        let de = model.swap_delta(&s, i, j);
        let mut swapped = s.clone();
        swapped.types.swap(i, j);
        let e1 = model.energies(&swapped);
        assert_close(&format!("swap {i}<->{j}"), de, e0, e1);
        s = swapped;
        running += de;
    }
    let fresh = model.energies(&s);
    assert!((running.total() - fresh.total()).abs() <= 1e-10 * fresh.total().abs());
}

fn all_models_check(mesh: Arc<Mesh>, seed: u64, theta_c: f64, pressure: f64, gamma: f64) {
    let shell1 = random_shell(&mesh, seed, 0.15, 1);
    let shell3 = random_shell(&mesh, seed, 0.15, 3);
    let u = Uniform::new(2.0, 0.7);
    let crit = Bend(Critical::from_degrees(theta_c));
    let sn = Bend(SeungNelson);
    let lt = LineTension { gamma };
    let p = Pressure { p: pressure };
    check_increments(
        &Model::new(mesh.clone(), u.clone(), sn, Absent, Absent),
        shell1.clone(),
        seed,
    );
    check_increments(
        &Model::new(mesh.clone(), u.clone(), crit, Absent, p),
        shell1.clone(),
        seed,
    );
    check_increments(
        &Model::new(mesh.clone(), typed3(), sn, lt, p),
        shell3.clone(),
        seed,
    );
    check_increments(
        &Model::new(mesh.clone(), typed3(), crit, lt, Absent),
        shell3.clone(),
        seed,
    );
    check_increments(
        &Model::new(mesh, typed3(), sn, Absent, Absent),
        shell3,
        seed,
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn incremental_changes_match_full_recomputation(
        seed in any::<u64>(),
        which in 0usize..4,
        theta_c in 2.0f64..60.0,
        pressure in -0.5f64..0.5,
        gamma in 0.0f64..2.0,
    ) {
        let (p, q) = [(2, 1), (3, 0), (4, 4), (5, 2)][which];
        all_models_check(Arc::new(Mesh::icosadeltahedron(p, q)), seed, theta_c, pressure, gamma);
    }
}

fn check_gradient<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    s: &Shell,
    seed: u64,
) {
    let n = s.x.len();
    let mut g = vec![Vec3::zeros(); n];
    let mut scratch = Vec::new();
    model.gradient(s, &mut g, &mut scratch);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let h = 1e-6;
    let gmax = g.iter().map(|v| v.amax()).fold(0.0, f64::max);
    for _ in 0..40 {
        let v = rng.random_range(0..n);
        for c in 0..3 {
            let mut plus = s.clone();
            plus.x[v][c] += h;
            plus.refresh_normals(&model.mesh);
            let mut minus = s.clone();
            minus.x[v][c] -= h;
            minus.refresh_normals(&model.mesh);
            let fd = (model.energies(&plus).total() - model.energies(&minus).total()) / (2.0 * h);
            let err = (fd - g[v][c]).abs();
            assert!(
                err <= 1e-6 * gmax.max(1e-3),
                "dE/dx[{v}][{c}]: analytic {} vs finite difference {fd}",
                g[v][c]
            );
        }
    }
}

#[test]
fn gradients_match_central_finite_differences() {
    let mesh = Arc::new(Mesh::icosadeltahedron(4, 2));
    for seed in 1..4 {
        let s1 = random_shell(&mesh, seed, 0.1, 1);
        let s3 = random_shell(&mesh, seed, 0.1, 3);
        let u = Uniform::new(2.0, 0.7);
        check_gradient(
            &Model::new(
                mesh.clone(),
                u.clone(),
                Bend(SeungNelson),
                Absent,
                Pressure { p: 0.3 },
            ),
            &s1,
            seed,
        );
        check_gradient(
            &Model::new(
                mesh.clone(),
                typed3(),
                Bend(SeungNelson),
                LineTension { gamma: 1.0 },
                Absent,
            ),
            &s3,
            seed,
        );
        // A critical angle inside the spread of the noisy shell's dihedrals, so both the
        // saturated and the quadratic branch are exercised.
        check_gradient(
            &Model::new(
                mesh.clone(),
                typed3(),
                Bend(Critical::from_degrees(9.0)),
                Absent,
                Pressure { p: -0.2 },
            ),
            &s3,
            seed,
        );
    }
}

#[test]
fn regular_icosahedron_bending_has_its_closed_form() {
    // Adjacent faces of the icosahedron have normals at cos = sqrt(5)/3; with (p,0)
    // each of the 30 edges is cut into p segments and every in-face edge is flat.
    let kappa = 0.37;
    for p in 1..=4 {
        let mesh = Arc::new(Mesh::icosadeltahedron_flat(p, 0));
        let s = Shell::new(&mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()]);
        let model = Model::new(
            mesh.clone(),
            Uniform::new(2.0, kappa),
            Bend(SeungNelson),
            Absent,
            Absent,
        );
        let e = model.energies(&s).bend;
        let exact = 30.0 * p as f64 * kappa * (1.0 - 5f64.sqrt() / 3.0);
        assert!((e - exact).abs() < 1e-12 * exact, "p = {p}: {e} vs {exact}");
        // Flat pairs of triangles contribute exactly zero: count the bent edges.
        let bent = mesh
            .edges
            .iter()
            .zip(&mesh.edge_triangles)
            .filter(|(_, t)| s.normals[t[0] as usize].dot(&s.normals[t[1] as usize]) < 1.0 - 1e-12)
            .count();
        assert_eq!(bent, 30 * p as usize);
        // Critical angle below the icosahedron's dihedral: every ridge saturates.
        let c = Critical::from_degrees(10.0);
        let model = Model::new(
            mesh.clone(),
            Uniform::new(2.0, kappa),
            Bend(c),
            Absent,
            Absent,
        );
        let e = model.energies(&s).bend;
        let exact = 30.0 * p as f64 * kappa * (1.0 - 10f64.to_radians().cos());
        assert!((e - exact).abs() < 1e-12 * exact);
    }
}

#[test]
fn flat_pair_of_triangles_has_zero_bending() {
    let n1 = vesica::state::unit_normal(
        &Vec3::new(0.0, 0.0, 0.0),
        &Vec3::new(1.0, 0.0, 0.0),
        &Vec3::new(0.3, 0.9, 0.0),
    );
    let n2 = vesica::state::unit_normal(
        &Vec3::new(1.0, 0.0, 0.0),
        &Vec3::new(0.0, 0.0, 0.0),
        &Vec3::new(0.6, -0.8, 0.0),
    );
    // The two triangles share edge 0-1 with opposite orientation: a flat, consistent pair.
    assert_eq!(SeungNelson.penalty(n1.dot(&n2)), 0.0);
    assert_eq!(Critical::from_degrees(5.0).penalty(n1.dot(&n2)), 0.0);
}

#[test]
fn a_sphere_has_only_bending_and_the_right_volume() {
    let mesh = Arc::new(Mesh::icosadeltahedron(12, 3));
    let s = Shell::new(&mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()]);
    let v = s.volume(&mesh);
    let r = mesh.radius;
    // Inscribed polyhedron: slightly less than the sphere's volume.
    assert!(
        v < 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
            && v > 0.99 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
    );
    let model = Model::new(
        mesh.clone(),
        Uniform::new(2.0, 1.0),
        Bend(SeungNelson),
        Absent,
        Pressure { p: 1.0 },
    );
    let e = model.energies(&s);
    assert!((e.pressure + v).abs() < 1e-9 * v);
    // Bending of a triangulated sphere: neighbouring normals differ by theta = d/R with
    // d = 1/sqrt(3) the distance of triangle centroids, so E ~ kappa~ E theta^2/2 and
    // with E = 4 pi R^2 (2 sqrt 3) edges, E_b -> 4 pi kappa~ / sqrt(3) (docs/model.md).
    let continuum = 4.0 * std::f64::consts::PI / 3f64.sqrt();
    assert!(
        (e.bend - continuum).abs() < 0.02 * continuum,
        "bend {} vs {continuum}",
        e.bend
    );
}

#[test]
fn fvk_number_round_trips_and_matches_its_formula() {
    for &(eps, r, gamma) in &[(2.0, 11.44, 3500.0), (1.0, 20.5, 1.0), (5.0, 3.0, 1e7)] {
        let kappa = Continuum::kappa_for_gamma(eps, gamma, r);
        // Y = 2 (eps/2) / sqrt 3, kappa = Y R^2 / gamma, kappa~ = 2 kappa / sqrt 3.
        let expected = 2.0 * eps * r * r / (3.0 * gamma);
        assert!((kappa - expected).abs() < 1e-12 * expected);
        let back = Continuum::of(eps, kappa, r).gamma;
        assert!((back - gamma).abs() < 1e-9 * gamma);
    }
}

#[test]
fn non_finite_energies_are_never_accepted_and_are_diagnosed() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for t in [0.0, 1e-3, 10.0, f64::INFINITY] {
        assert!(
            !vesica::mc::metropolis(f64::NAN, t, &mut rng),
            "NaN at T = {t}"
        );
        if t.is_finite() {
            assert!(!vesica::mc::metropolis(f64::INFINITY, t, &mut rng));
        }
    }
    let mesh = Arc::new(Mesh::icosadeltahedron(2, 1));
    let model = Model::new(
        mesh.clone(),
        Uniform::new(2.0, 0.5),
        Bend(SeungNelson),
        Absent,
        Absent,
    );
    let mut s = Shell::new(&mesh, mesh.positions.clone(), vec![0; mesh.n_vertices()]);
    assert_eq!(model.diagnose_non_finite(&s), None);
    // Two vertices on top of each other: the triangles they share have no normal.
    let ring = mesh.ring(17).to_vec();
    s.x[17] = s.x[ring[0] as usize];
    s.refresh_normals(&mesh);
    assert_eq!(model.diagnose_non_finite(&s).map(|d| d.0), Some("bend"));
    s.x[5].x = f64::NAN;
    assert_eq!(model.diagnose_non_finite(&s), Some(("positions", 5)));
}

/// The quench's smoothed energy: its gradient against central finite differences of
/// `energies_smoothed` at several widths, the fused evaluation equal to the separate one,
/// the smoothing below the exact penalty by at most w ln 2 per unit rigidity, and w = 0
/// the exact energy and gradient bit for bit.
#[test]
fn smoothed_critical_energy_has_the_right_gradient_and_bounds() {
    let mesh = Arc::new(Mesh::icosadeltahedron(4, 2));
    for seed in 1..4 {
        let s = random_shell(&mesh, seed, 0.1, 3);
        let model = Model::new(
            mesh.clone(),
            typed3(),
            Bend(Critical::from_degrees(9.0)),
            LineTension { gamma: 0.5 },
            Pressure { p: -0.2 },
        );
        assert!(model.kinked());
        let n = s.x.len();
        let (mut g, mut g2, mut scratch) =
            (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n], Vec::new());
        for w in [1e-2, 1e-3, 1e-4] {
            model.gradient_smoothed(&s, w, &mut g, &mut scratch);
            let fused = model.energy_gradient_smoothed(&s, w, &mut g2, &mut scratch);
            let apart = model.energies_smoothed(&s, w);
            for k in 0..4 {
                let (a, b) = (fused.values()[k], apart.values()[k]);
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                    "{}: {a} vs {b}",
                    TERM_NAMES[k]
                );
            }
            for (a, b) in g.iter().zip(&g2) {
                assert!((a - b).norm() <= 1e-12 * b.norm().max(1.0));
            }
            // Below the exact bending by at most w ln 2 on every edge.
            let exact = model.energies(&s);
            let kappa_sum: f64 = mesh
                .edges
                .iter()
                .map(|&[a, b]| typed3().kappa_edge(s.types[a as usize], s.types[b as usize]))
                .sum();
            assert!(apart.bend <= exact.bend + 1e-12);
            assert!(exact.bend - apart.bend <= w * 2f64.ln() * kappa_sum + 1e-12);
            assert_eq!(
                (apart.stretch, apart.line_tension, apart.pressure),
                (exact.stretch, exact.line_tension, exact.pressure)
            );
            // Central differences: the step well inside the smoothing width's scale.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let h = 1e-7;
            let gmax = g.iter().map(|v| v.amax()).fold(0.0, f64::max);
            for _ in 0..30 {
                let v = rng.random_range(0..n);
                for c in 0..3 {
                    let e_at = |d: f64| {
                        let mut t = s.clone();
                        t.x[v][c] += d;
                        t.refresh_normals(&mesh);
                        model.energies_smoothed(&t, w).total()
                    };
                    let fd = (e_at(h) - e_at(-h)) / (2.0 * h);
                    assert!(
                        (fd - g[v][c]).abs() <= 1e-5 * gmax.max(1e-3),
                        "w {w}: dE/dx[{v}][{c}] analytic {} vs {fd}",
                        g[v][c]
                    );
                }
            }
        }
        model.gradient_smoothed(&s, 0.0, &mut g, &mut scratch);
        model.gradient(&s, &mut g2, &mut scratch);
        assert_eq!(g, g2);
        assert_eq!(model.energies_smoothed(&s, 0.0), model.energies(&s));
        // Smooth models are not kinked, and their smoothed energy is the energy.
        let sn = Model::new(mesh.clone(), typed3(), Bend(SeungNelson), Absent, Absent);
        assert!(!sn.kinked());
        assert_eq!(sn.energies_smoothed(&s, 1e-3), sn.energies(&s));
    }
}

/// The smoothed law itself: at most w ln 2 below the exact penalty (at the kink), equal
/// to it far from the kink, its slope between the one-sided slopes, and no overflow for
/// widths down to 1e-300.
#[test]
fn smoothed_law_is_bounded_and_overflow_free() {
    let law = Critical::from_degrees(4.0);
    let cc = law.cos_theta_c;
    for w in [1e-2, 1e-5, 1e-300] {
        for dc in [-0.5, -1e-3, -1e-6, 0.0, 1e-6, 1e-3, 0.5] {
            let c = (cc + dc).clamp(-1.0, 1.0);
            let (p, s) = law.smooth_penalty_slope(c, w);
            let exact = law.penalty(c);
            assert!(p.is_finite() && s.is_finite(), "w {w} dc {dc}: {p} {s}");
            assert!(
                p <= exact + 1e-15 && exact - p <= w * 2f64.ln() + 1e-15,
                "w {w} dc {dc}"
            );
            assert!((-1.0..=0.0).contains(&s));
            if dc.abs() > 50.0 * w {
                assert!(
                    (p - exact).abs() <= 1e-15 && s == law.slope(c),
                    "w {w} dc {dc}: {p} vs {exact}, slope {s}"
                );
            }
        }
    }
}

/// The pool's energy and gradient are the sequential ones to the bit, on any number of
/// threads: one-type Seung-Nelson, three types with critical-angle bending smoothed and
/// exact, line tension and pressure (the sequential scatter of pressure after the
/// parallel terms).
fn same_in_parallel<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    name: &str,
    model: &Model<M, B, L, P>,
    s: &Shell,
    w: f64,
) {
    let n = s.x.len();
    let (mut g0, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
    let e0 = model.energy_gradient_smoothed(s, w, &mut g0, &mut scratch);
    for threads in [1, 2, 3, 5] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (mut g, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
        let e = pool.install(|| model.energy_gradient_smoothed_par(s, w, &mut g, &mut scratch));
        assert!(
            e.values()
                .iter()
                .zip(e0.values())
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{name}, {threads} threads: energies {e:?} against {e0:?}"
        );
        let same = g
            .iter()
            .zip(&g0)
            .all(|(a, b)| (0..3).all(|k| a[k].to_bits() == b[k].to_bits()));
        assert!(same, "{name}, {threads} threads: the gradient differs");
        let mut refreshed = s.clone();
        pool.install(|| refreshed.refresh_normals_par(&model.mesh));
        assert!(refreshed.normals == s.normals, "{name}: normals differ");
    }
    assert!(
        g0.iter().any(|g| g.norm() > 0.0),
        "{name}: a zero gradient proves nothing"
    );
}

#[test]
fn the_parallel_gradient_is_the_sequential_one_to_the_bit() {
    let mesh = Arc::new(Mesh::icosadeltahedron(12, 3));
    let s1 = random_shell(&mesh, 3, 0.05, 1);
    let s3 = random_shell(&mesh, 4, 0.05, 3);
    let u = Uniform::new(2.0, 0.7);
    same_in_parallel(
        "seung-nelson",
        &Model::new(mesh.clone(), u.clone(), Bend(SeungNelson), Absent, Absent),
        &s1,
        0.0,
    );
    let critical = Model::new(
        mesh.clone(),
        typed3(),
        Bend(Critical::from_degrees(9.0)),
        LineTension { gamma: 1.0 },
        Pressure { p: -0.2 },
    );
    let one_type = Model::new(
        mesh.clone(),
        u.clone(),
        Bend(Critical::from_degrees(4.0)),
        Absent,
        Absent,
    );
    for w in [0.0, 1e-1, 1e-3, 1e-5] {
        same_in_parallel("one-type critical", &one_type, &s1, w);
    }
    same_in_parallel("critical, exact", &critical, &s3, 0.0);
    same_in_parallel("critical, smoothed", &critical, &s3, 1e-3);
}
