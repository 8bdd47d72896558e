//! The sweep orders (`sampler.order`: random, sequential, blocked, colour) against exact answers,
//! and what the random order's prefetch must not change.
//!
//! 1. Rugh's configurational temperature: for any smooth energy and any temperature,
//!    <|grad E|^2> = T <lap E> exactly (integration by parts of grad . (grad E e^-E/T)).
//!    Checked for every order at T = 1e-3, beyond the harmonic limit, on a shell of two
//!    blocks; the same chain run 5% too hot fails the tolerance (the power check). (The
//!    virial <sum (x - c) . grad E> = 3 (N - 1) T is exact too, but the prestress of the
//!    sphere gives it a variance a hundred times larger.)
//! 2. Equipartition near the minimum: <E - E_min> = (3N - 6) T / 2 and
//!    Var E = (3N - 6) T^2 / 2 for every order.
//! 3. Two types that differ only by the line tension: positions and types decouple, so
//!    the number k of unlike edges follows g(k) exp(-Gamma k / T) exactly (g counted by
//!    enumerating every placement); chi-square for every order, with a power check at a
//!    10% wrong line tension.
//! 4. A chain saved with `state()` (through JSON, as a checkpoint stores it) and rebuilt
//!    continues bit for bit in every order; a random-order state is written exactly as
//!    before the orders existed (no `order` field).
//! 5. The random order's lookahead prefetch (on from 32 000 vertices) leaves the
//!    trajectory bit for bit unchanged.

use std::sync::Arc;

use vesica::mc::{ChainState, SweepOrder, VesicleChain, BLOCK, LOOKAHEAD_MIN_VERTICES};
use vesica::mesh::{Mesh, Vec3};
use vesica::model::{Absent, Bend, Displacement, LineTension, Model, SeungNelson, Typed, Uniform};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

use crate::support::{quench_to_minimum, typed_chain, LtChain};

type SnModel = Model<Uniform, Bend<SeungNelson>, Absent, Absent>;

fn sn_model(p: u32, q: u32, kappa: f64) -> Arc<SnModel> {
    let mesh = Arc::new(Mesh::icosadeltahedron(p, q));
    Arc::new(Model::new(
        mesh,
        Uniform::new(2.0, kappa),
        Bend(SeungNelson),
        Absent,
        Absent,
    ))
}

/// Mean and standard error (from 40 batch means) of a series.
fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let b = 40;
    let len = n / b;
    let batches: Vec<f64> = (0..b)
        .map(|k| x[k * len..(k + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    let var = batches.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (b - 1) as f64;
    (mean, (var / b as f64).sqrt())
}

/// |grad E|^2 (analytic gradient) and the Laplacian of E (second differences of
/// single-vertex energy changes, each O(degree), with the model's own `propose`).
fn grad_and_laplacian(
    model: &SnModel,
    shell: &Shell,
    grad: &mut [Vec3],
    scratch: &mut Vec<Vec3>,
    with_laplacian: bool,
) -> (f64, f64) {
    model.gradient(shell, grad, scratch);
    let g2 = grad.iter().map(|g| g.norm_squared()).sum();
    if !with_laplacian {
        return (g2, f64::NAN);
    }
    let h = 1e-4;
    let mut mv = Displacement::default();
    let mut lap = 0.0;
    for v in 0..shell.x.len() {
        for a in 0..3 {
            let mut e = Vec3::zeros();
            e[a] = h;
            let up = model.propose(shell, v, shell.x[v] + e, &mut mv).total();
            let down = model.propose(shell, v, shell.x[v] - e, &mut mv).total();
            lap += (up + down) / (h * h);
        }
    }
    (g2, lap)
}

/// Rugh's configurational temperature <|grad E|^2> / <lap E> in units of t, and its
/// standard error, for a chain sampled at `t_run`.
fn configurational_temperature(
    order: SweepOrder,
    t: f64,
    t_run: f64,
    seed: u64,
) -> (f64, f64, f64) {
    let model = sn_model(6, 0, 1.0);
    let mesh = model.mesh.clone();
    let n = mesh.n_vertices();
    let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    let mut chain =
        VesicleChain::new(model.clone(), shell, 1, stream(seed, 1), 0.03).with_order(order);
    let (mut grad, mut scratch) = (vec![Vec3::zeros(); n], Vec::new());
    for _ in 0..2000 {
        chain.sweep(t_run);
    }
    let (mut g2, mut lap) = (Vec::new(), Vec::new());
    for k in 0..8000 {
        chain.sweep(t_run);
        chain.sweep(t_run);
        let (g, l) = grad_and_laplacian(&model, &chain.shell, &mut grad, &mut scratch, k % 20 == 0);
        g2.push(g);
        if k % 20 == 0 {
            lap.push(l);
        }
    }
    let (mg, eg) = mean_and_error(&g2);
    let (ml, el) = mean_and_error(&lap);
    let ratio = mg / ml / t;
    let err = ratio * ((eg / mg).powi(2) + (el / ml).powi(2)).sqrt();
    (ratio, err, chain.stats.displacement.rate())
}

const T_CONF_TOLERANCE: f64 = 0.01;

#[test]
fn every_order_samples_the_configurational_temperature() {
    let n = Mesh::icosadeltahedron(6, 0).n_vertices();
    assert!(
        n > BLOCK && n < 2 * BLOCK,
        "two blocks, one of them partial"
    );
    let t = 1e-3;
    for (k, order) in SweepOrder::ALL.into_iter().enumerate() {
        let (ratio, err, acc) = configurational_temperature(order, t, t, 11 + k as u64);
        println!(
            "{:>10}: T_conf / T = {ratio:.5} +- {err:.5}, acceptance {acc:.3}",
            order.name()
        );
        assert!(
            err < T_CONF_TOLERANCE / 4.0,
            "{}: error {err} too large for the tolerance to mean anything",
            order.name()
        );
        assert!(
            (ratio - 1.0).abs() < T_CONF_TOLERANCE,
            "{}: T_conf / T = {ratio} +- {err}",
            order.name()
        );
    }
    // Power: sampling 5% too hot is seen (the tolerance resolves such an error).
    let (hot, err, _) = configurational_temperature(SweepOrder::Blocked, t, 1.05 * t, 99);
    println!("   blocked sampled at 1.05 T: T_conf / T = {hot:.5} +- {err:.5}");
    assert!(
        (hot - 1.0).abs() > T_CONF_TOLERANCE,
        "a 5% temperature error went unseen: {hot}"
    );
}

#[test]
fn every_order_follows_equipartition_in_mean_and_variance() {
    let model = sn_model(6, 0, 1.0);
    let mesh = model.mesh.clone();
    let n = mesh.n_vertices();
    let mut shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    let e_min = quench_to_minimum(&model, &mut shell);
    let t = 1e-7f64;
    let dof = (3 * n - 6) as f64;
    for (k, order) in SweepOrder::ALL.into_iter().enumerate() {
        let mut chain = VesicleChain::new(
            model.clone(),
            shell.clone(),
            1,
            stream(21 + k as u64, 1),
            1.2 * t.sqrt(),
        )
        .with_order(order);
        for _ in 0..2000 {
            chain.sweep(t);
        }
        let e: Vec<f64> = (0..24_000)
            .map(|_| {
                chain.sweep(t);
                chain.energy.total() - e_min
            })
            .collect();
        let (mean, err) = mean_and_error(&e);
        let sq: Vec<f64> = e.iter().map(|x| (x - mean).powi(2)).collect();
        let (var, var_err) = mean_and_error(&sq);
        let (mean_ratio, var_ratio) = (mean / (dof * t / 2.0), var / (dof * t * t / 2.0));
        println!(
            "{:>10}: <E - E_min> / ((3N-6)T/2) = {mean_ratio:.4} +- {:.4}, \
             Var E / ((3N-6)T^2/2) = {var_ratio:.4} +- {:.4}",
            order.name(),
            err / (dof * t / 2.0),
            var_err / (dof * t * t / 2.0)
        );
        assert!(
            (mean_ratio - 1.0).abs() < 0.015,
            "{}: mean {mean_ratio}",
            order.name()
        );
        assert!(
            (var_ratio - 1.0).abs() < 0.08,
            "{}: variance {var_ratio}",
            order.name()
        );
        let (_, drift) = chain.resync();
        assert!(
            drift.abs() < 1e-9 * chain.energy.total().abs().max(1.0),
            "{}: drift {drift}",
            order.name()
        );
    }
}

type LtModel = Model<Typed, Bend<SeungNelson>, LineTension, Absent>;

/// Two types with identical eps and kappa, so only the line tension sees the types.
fn lt_model(gamma: f64) -> Arc<LtModel> {
    let mesh = Arc::new(Mesh::icosadeltahedron(2, 0));
    Arc::new(Model::new(
        mesh,
        Typed::new(&[(2.0, 1.0), (2.0, 1.0)]),
        Bend(SeungNelson),
        LineTension { gamma },
        Absent,
    ))
}

fn unlike_edges(mesh: &Mesh, types: &[u8]) -> usize {
    mesh.edges
        .iter()
        .filter(|e| types[e[0] as usize] != types[e[1] as usize])
        .count()
}

/// Exact distribution of the number of unlike edges with two soft vertices at
/// Gamma / T = `beta_gamma`, by enumerating every pair.
fn exact_unlike(mesh: &Mesh, beta_gamma: f64) -> Vec<f64> {
    let n = mesh.n_vertices();
    let mut w = [0.0; 16];
    for i in 0..n {
        for j in i + 1..n {
            let mut t = vec![0u8; n];
            t[i] = 1;
            t[j] = 1;
            let k = unlike_edges(mesh, &t);
            w[k] += (-beta_gamma * k as f64).exp();
        }
    }
    let z: f64 = w.iter().sum();
    w.iter().map(|x| x / z).collect()
}

/// Pearson chi-square of a histogram against probabilities (bins with an expected count
/// below 5 merged into one), and its degrees of freedom.
fn chi2(hist: &[u64], p: &[f64]) -> (f64, usize) {
    let total: u64 = hist.iter().sum();
    let (mut x2, mut dof, mut rest_o, mut rest_e) = (0.0, 0usize, 0.0, 0.0);
    for (o, &pk) in hist.iter().zip(p) {
        let e = pk * total as f64;
        if e >= 5.0 {
            x2 += (*o as f64 - e).powi(2) / e;
            dof += 1;
        } else {
            rest_o += *o as f64;
            rest_e += e;
        }
    }
    if rest_e > 0.0 {
        x2 += (rest_o - rest_e).powi(2) / rest_e.max(1e-300);
        dof += 1;
    }
    (x2, dof - 1)
}

#[test]
fn every_order_keeps_the_exact_type_distribution_of_a_two_component_shell() {
    let (t, gamma) = (1e-3, 1e-3);
    let model = lt_model(gamma);
    let mesh = model.mesh.clone();
    let n = mesh.n_vertices();
    let exact = exact_unlike(&mesh, gamma / t);
    let wrong = exact_unlike(&mesh, 1.1 * gamma / t);
    for (k, order) in SweepOrder::ALL.into_iter().enumerate() {
        let mut types = vec![0u8; n];
        types[0] = 1;
        types[1] = 1;
        let shell = Shell::new(&mesh, mesh.positions.clone(), types);
        let mut chain: LtChain =
            VesicleChain::new(model.clone(), shell, 2, stream(31 + k as u64, 1), 0.03)
                .with_order(order);
        let mut hist = vec![0u64; exact.len()];
        for _ in 0..200 {
            chain.sweep(t);
        }
        for _ in 0..40_000 {
            chain.sweep(t);
            hist[unlike_edges(&mesh, &chain.shell.types)] += 1;
        }
        let (x2, dof) = chi2(&hist, &exact);
        let (x2_wrong, _) = chi2(&hist, &wrong);
        println!(
            "{:>10}: chi2 = {x2:.1} ({dof} dof); against a 10% wrong line tension {x2_wrong:.1}; \
             swap acceptance {:.3}",
            order.name(),
            chain.stats.swap.rate()
        );
        // Swaps are nearly independent from sweep to sweep (42 attempts each); 3 dof
        // around the mean leave chi-square above 25 with probability ~1e-5.
        let limit = dof as f64 + 25.0;
        assert!(x2 < limit, "{}: chi2 {x2} for {dof} dof", order.name());
        assert!(x2_wrong > limit, "{}: power: {x2_wrong}", order.name());
    }
}

/// A three-type shell with line tension: swaps over several pairs in every sweep.
fn three_types(order: SweepOrder, seed: u64) -> LtChain {
    let mesh = Arc::new(Mesh::icosadeltahedron(6, 0));
    let n = mesh.n_vertices();
    typed_chain(
        mesh,
        &[(2.0, 0.5, n - 60), (1.0, 0.05, 40), (1.5, 0.2, 20)],
        seed,
        order,
    )
}

#[test]
fn every_order_resumes_bit_for_bit_from_a_saved_state() {
    let t = 2e-3;
    for order in SweepOrder::ALL {
        let mut whole = three_types(order, 41);
        let mut part = three_types(order, 41);
        for _ in 0..25 {
            whole.sweep(t);
            part.sweep(t);
        }
        let json = serde_json::to_string(&part.state()).unwrap();
        assert_eq!(
            json.contains("\"order\""),
            order != SweepOrder::Random,
            "{}: a random-order state is written as before the orders existed",
            order.name()
        );
        let st: ChainState = serde_json::from_str(&json).unwrap();
        let mut resumed = VesicleChain::from_state(part.model.clone(), st);
        assert_eq!(resumed.order(), order);
        for _ in 0..25 {
            whole.sweep(t);
            resumed.sweep(t);
        }
        assert!(whole.stats.swap.accepted > 0, "swaps happen");
        assert_eq!(whole.state(), resumed.state(), "{}", order.name());
        let (_, drift) = resumed.resync();
        assert!(drift.abs() < 1e-9, "{}: drift {drift}", order.name());
    }
}

#[test]
fn the_random_orders_prefetch_leaves_the_trajectory_unchanged() {
    // N = 100 002: the prefetch is on by default (LOOKAHEAD_MIN_VERTICES).
    let t = 1e-3;
    let model = sn_model(100, 0, 0.3);
    let mesh = model.mesh.clone();
    let n = mesh.n_vertices();
    assert!(n >= LOOKAHEAD_MIN_VERTICES);
    let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    let mut on = VesicleChain::new(model.clone(), shell, 1, stream(7, 1), 0.01);
    let mut off = on.clone();
    off.set_lookahead(false);
    for _ in 0..3 {
        on.sweep(t);
        off.sweep(t);
    }
    let acc = on.stats.displacement.rate();
    assert!(acc > 0.1 && acc < 0.9, "acceptance {acc}");
    assert_eq!(on.state(), off.state());
}

#[test]
fn memory_per_vertex_is_what_docs_performance_md_states() {
    // The figures lab/performance.md quotes: exact capacities, no growth slack.
    let model = sn_model(30, 30, 0.3);
    let mesh = model.mesh.clone();
    let n = mesh.n_vertices();
    let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    let chain = VesicleChain::new(model.clone(), shell, 1, stream(1, 1), 0.05);
    let (mesh_b, chain_b) = (
        mesh.heap_bytes() as f64 / n as f64,
        chain.heap_bytes() as f64 / n as f64,
    );
    println!("mesh {mesh_b:.1} B/vertex, chain {chain_b:.1} B/vertex");
    // 24 positions + 24 triangles + 24 edges + 48 edge triangles and wings + 4 offsets
    // + 4 x 24 star arrays + 6 rotations = 226, less a little for the 12 five-fold stars.
    assert!((225.0..226.5).contains(&mesh_b), "mesh {mesh_b}");
    // 24 positions + 48 normals + 1 type, and the swap lists (member lists and slots,
    // 4 + 4; kept for one-type shells too, as checkpoints store them).
    assert!((80.9..82.0).contains(&chain_b), "chain {chain_b}");
}
