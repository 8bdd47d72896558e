//! The population-annealing engine against exact answers.
//!
//! The model is the lattice walker of tests/tempering_exact.rs: one particle on 115
//! sites of an asymmetric double well with integer energies, known exactly by
//! enumeration. The left well is one deep site (E = 0, walls rising by 4 per site), the
//! right well broad and shallow (bottom E = 2, three sites per level), a barrier of 20
//! between them. At T = 1 the distribution is 54 % left / 46 % right and a lone walker
//! never crosses; at T = 12 it crosses about once every 15 sweeps and the left well holds
//! only ~2 % of the weight. So a walker annealed from 12 to 1 freezes into a well with the
//! odds of the temperature at which it stopped crossing, far from 54 / 46: only the
//! reweighting and resampling of the population can get the T = 1 distribution right.
//!
//! Tests:
//! 1. ln(Z(1)/Z(12)) from the engine against the exact value, over independent seeds,
//!    for both resampling schemes; deliberately wrong reweightings fail.
//! 2. The final population's weighted energy histogram at T = 1 against Boltzmann
//!    (chi-square over seeds) and its left-well fraction against 54 %; R independent
//!    annealed walkers (never resampled, unweighted) fail both.
//! 3. `copies`: exactly R, E[n_i] = R w_i / sum w (by repeated draws), n_i is floor or
//!    ceil of that; the schemes differ in their joint law.
//! 4. Scripted bookkeeping: weights, ESS, ln Z, resampling order, clone streams,
//!    families, the T = 0, dbeta = 0 and NaN cases, no overflow at huge energies.
//! 5. Identical runs on 1 and 3 rayon threads; state()/from_state() (through JSON)
//!    mid-run continues bit for bit; `run_schedule` steps once per block, ends at t_end,
//!    and gives the same run whatever the chunking.
//! 6. A vesicle chain's clone (`Respawn for VesicleChain`) copies the whole chain and
//!    continues on the stream it is given.

use std::sync::OnceLock;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use vesica::sampler::population::copies;
use vesica::sampler::schedule::ScheduleKind;
use vesica::sampler::{
    Chain, Population, PopulationOptions, PopulationState, Resampling, Respawn, Schedule,
    StepRecord, CLONE_BASE,
};
use vesica::setup::stream;

// ---------------------------------------------------------------------------------------
// The model: tempering_exact's lattice walker, here with clones (Respawn)
// ---------------------------------------------------------------------------------------

use super::tempering_exact::{potential, JUMP, LEFT, MOVES, TOP, T_COLD, T_HOT};

fn u_static() -> &'static [u32] {
    static U: OnceLock<Vec<u32>> = OnceLock::new();
    U.get_or_init(potential)
}

#[derive(Clone)]
struct Walker {
    x: usize,
    u: &'static [u32],
    rng: ChaCha8Rng,
}

impl Walker {
    fn new(seed: u64, replica: usize) -> Walker {
        Walker {
            x: 0,
            u: u_static(),
            rng: stream(seed, replica as u64 + 1),
        }
    }
}

impl Chain for Walker {
    fn energy(&self) -> f64 {
        f64::from(self.u[self.x])
    }

    fn sweep(&mut self, t: f64) {
        for _ in 0..MOVES {
            let d = self.rng.random_range(1..=JUMP);
            let y = if self.rng.random::<bool>() {
                self.x + d
            } else {
                self.x.wrapping_sub(d)
            };
            if y >= self.u.len() {
                continue;
            }
            let de = f64::from(self.u[y]) - f64::from(self.u[self.x]);
            if de <= 0.0 || (t > 0.0 && self.rng.random::<f64>() < (-de / t).exp()) {
                self.x = y;
            }
        }
    }
}

impl Respawn for Walker {
    fn respawn(&self, rng: ChaCha8Rng) -> Self {
        Walker {
            x: self.x,
            u: self.u,
            rng,
        }
    }
}

fn ln_z_exact(t: f64) -> f64 {
    u_static()
        .iter()
        .map(|&e| (-f64::from(e) / t).exp())
        .sum::<f64>()
        .ln()
}

/// Exact Boltzmann distribution of the energy level at t.
fn boltzmann(t: f64) -> Vec<f64> {
    let mut p = vec![0.0; TOP as usize + 1];
    for &e in u_static() {
        p[e as usize] += (-f64::from(e) / t).exp();
    }
    let z: f64 = p.iter().sum();
    p.iter().map(|w| w / z).collect()
}

fn left_exact(t: f64) -> f64 {
    let u = u_static();
    let b = |e: &u32| (-f64::from(*e) / t).exp();
    u[..LEFT].iter().map(b).sum::<f64>() / u.iter().map(b).sum::<f64>()
}

// ---------------------------------------------------------------------------------------
// Annealing runs
// ---------------------------------------------------------------------------------------

/// Replicas, temperature steps (geometric from T_HOT to T_COLD), sweeps after each step,
/// sweeps at T_HOT before the first.
const R: usize = 500;
const STEPS: usize = 100;
const SWEEPS: u64 = 4;
const BURN: u64 = 300;
/// Independent seeds per variant.
const SEEDS: u64 = 32;
/// Resample when the ESS falls below this fraction of R.
const ESS_FRACTION: f64 = 0.9;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Variant {
    /// The engine, resampling below ESS = ESS_FRACTION * R.
    Engine(Resampling),
    /// The engine, never resampling (weights carried: annealed importance sampling);
    /// read unweighted it is R independent annealed walkers.
    NoResampling,
    /// Reweighting with the sign of dbeta flipped (step(t_new, t_old)).
    SignFlipped,
    /// Reweighting with dbeta scaled by a factor.
    Scaled(f64),
}

struct Anneal {
    ln_z: f64,
    /// Weighted and unweighted energy-level fractions of the final population at T_COLD.
    weighted: Vec<f64>,
    unweighted: Vec<f64>,
    left_weighted: f64,
    left_unweighted: f64,
    resamplings: usize,
    families: usize,
}

fn temperatures() -> Vec<f64> {
    (0..=STEPS)
        .map(|k| T_HOT * (T_COLD / T_HOT).powf(k as f64 / STEPS as f64))
        .collect()
}

fn anneal(seed: u64, how: Variant) -> Anneal {
    let chains = (0..R).map(|k| Walker::new(seed, k)).collect();
    let resampling = match how {
        Variant::Engine(m) => m,
        _ => Resampling::Systematic,
    };
    let ess_fraction = if how == Variant::NoResampling {
        0.0
    } else {
        ESS_FRACTION
    };
    let opts = PopulationOptions {
        ess_fraction,
        resampling,
    };
    let mut pop = Population::new(chains, stream(seed, 0), opts, seed);
    let temps = temperatures();
    pop.run_sweeps(BURN, temps[0]);
    for k in 1..=STEPS {
        let (a, b) = (temps[k - 1], temps[k]);
        match how {
            Variant::Engine(_) | Variant::NoResampling => pop.step(a, b),
            Variant::SignFlipped => pop.step(b, a),
            Variant::Scaled(f) => pop.step(a, 1.0 / (1.0 / a + f * (1.0 / b - 1.0 / a))),
        };
        pop.run_sweeps(SWEEPS, b);
    }
    let w = pop.weights();
    let mut weighted = vec![0.0; TOP as usize + 1];
    let mut unweighted = vec![0.0; TOP as usize + 1];
    let (mut lw, mut lu) = (0.0, 0.0);
    for (c, &wi) in pop.chains.iter().zip(&w) {
        weighted[c.energy() as usize] += wi;
        unweighted[c.energy() as usize] += 1.0 / R as f64;
        if c.x < LEFT {
            lw += wi;
            lu += 1.0 / R as f64;
        }
    }
    Anneal {
        ln_z: pop.ln_z(),
        weighted,
        unweighted,
        left_weighted: lw,
        left_unweighted: lu,
        resamplings: pop.history().iter().filter(|r| r.resampled).count(),
        families: pop.families(),
    }
}

fn runs(how: Variant) -> Vec<Anneal> {
    (0..SEEDS).map(|s| anneal(1000 + s, how)).collect()
}

fn engine_runs(m: Resampling) -> &'static [Anneal] {
    static SYS: OnceLock<Vec<Anneal>> = OnceLock::new();
    static NEAR: OnceLock<Vec<Anneal>> = OnceLock::new();
    match m {
        Resampling::Systematic => SYS.get_or_init(|| runs(Variant::Engine(m))),
        Resampling::Nearest => NEAR.get_or_init(|| runs(Variant::Engine(m))),
    }
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// Bound on |z| for means over SEEDS seeds (z has a t(31) law: P(|t| > 5) ~ 2e-5).
const Z_MAX: f64 = 5.0;

// ---------------------------------------------------------------------------------------
// 1. ln Z
// ---------------------------------------------------------------------------------------

#[test]
fn ln_z_matches_enumeration_and_wrong_reweighting_fails() {
    let exact = ln_z_exact(T_COLD) - ln_z_exact(T_HOT);
    println!("exact ln(Z(1)/Z(12)) = {exact:.5}");
    for m in [Resampling::Systematic, Resampling::Nearest] {
        let rs = engine_runs(m);
        let x: Vec<f64> = rs.iter().map(|a| a.ln_z).collect();
        let (mean, se) = mean_se(&x);
        let z = (mean - exact) / se;
        let res = rs.iter().map(|a| a.resamplings).sum::<usize>() as f64 / SEEDS as f64;
        let fam = rs.iter().map(|a| a.families).sum::<usize>() as f64 / SEEDS as f64;
        println!(
            "{m:?}: ln Z = {mean:.5} +- {se:.5} (z = {z:.2}); per run: sd {:.4}, \
             {res:.1} resamplings, {fam:.1} families left",
            se * (SEEDS as f64).sqrt()
        );
        assert!(
            z.abs() < Z_MAX,
            "{m:?}: ln Z {mean} vs exact {exact}, z = {z}"
        );
        // The check resolves small errors: the standard error is a small fraction of
        // the differences a wrong rule makes (below).
        assert!(
            se < 0.02,
            "{m:?}: standard error {se} too large to mean anything"
        );
        assert!(res >= 2.0, "{m:?}: the runs hardly resampled ({res})");
    }
    for (name, how) in [
        ("sign of dbeta flipped", Variant::SignFlipped),
        ("dbeta x 0.9", Variant::Scaled(0.9)),
    ] {
        let x: Vec<f64> = (0..4).map(|s| anneal(1000 + s, how).ln_z).collect();
        let (mean, _) = mean_se(&x);
        println!("{name}: ln Z = {mean:.4}");
        // The engine's standard error above is < 0.02: these miss by over 10 of them.
        assert!(
            (mean - exact).abs() > 0.2,
            "{name}: ln Z {mean} is within 0.2 of {exact}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 2. The final population at T = 1
// ---------------------------------------------------------------------------------------

/// Levels pooled so that every bin expects at least this fraction of the population.
const MIN_BIN: f64 = 0.02;

fn bins(p: &[f64]) -> Vec<Vec<usize>> {
    let mut bins: Vec<Vec<usize>> = Vec::new();
    let (mut cur, mut acc) = (Vec::new(), 0.0);
    for (k, &pk) in p.iter().enumerate() {
        if pk == 0.0 {
            continue;
        }
        cur.push(k);
        acc += pk;
        if acc >= MIN_BIN {
            bins.push(std::mem::take(&mut cur));
            acc = 0.0;
        }
    }
    if !cur.is_empty() {
        bins.last_mut().unwrap().extend(cur);
    }
    bins
}

/// Chi-square of per-seed histograms `h` (fractions per level) against `p`: the pooled
/// Pearson statistic for S * R samples, divided by the largest variance inflation g of
/// a bin (between-seed variance of the bin fraction over the binomial p(1-p)/R; families
/// make the replicas of one run correlated). As in tests/tempering_exact.rs, X^2 / g is
/// then stochastically no larger than chi-square(dof). Returns (X^2/g, dof, g).
fn chi2_over_seeds(h: &[&[f64]], p: &[f64]) -> (f64, usize, f64) {
    let b = bins(p);
    let s = h.len() as f64;
    let mut x2 = 0.0;
    let mut g: f64 = 1.0;
    for levels in &b {
        let pb: f64 = levels.iter().map(|&k| p[k]).sum();
        let f: Vec<f64> = h
            .iter()
            .map(|hs| levels.iter().map(|&k| hs[k]).sum())
            .collect();
        let (mean, se) = mean_se(&f);
        x2 += s * R as f64 * (mean - pb).powi(2) / pb;
        let var_seed = se * se * s;
        g = g.max(var_seed / (pb * (1.0 - pb) / R as f64));
    }
    (x2 / g, b.len() - 1, g)
}

/// Upper quantile of chi-square(dof) at the standard-normal z (Wilson-Hilferty).
fn chi2_quantile(dof: usize, z: f64) -> f64 {
    let k = dof as f64;
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

#[test]
fn final_population_is_boltzmann_and_lone_annealed_walkers_are_not() {
    let p = boltzmann(T_COLD);
    let left = left_exact(T_COLD);
    let th = chi2_quantile(bins(&p).len() - 1, 5.0);
    println!(
        "exact at T = 1: p(left well) = {left:.4}, p(E = 0) = {:.4}; {} bins, threshold {th:.1}",
        p[0],
        bins(&p).len()
    );
    assert!((left - 0.537).abs() < 0.001);
    for m in [Resampling::Systematic, Resampling::Nearest] {
        let rs = engine_runs(m);
        let h: Vec<&[f64]> = rs.iter().map(|a| a.weighted.as_slice()).collect();
        let (x2, dof, g) = chi2_over_seeds(&h, &p);
        let lf: Vec<f64> = rs.iter().map(|a| a.left_weighted).collect();
        let (lm, lse) = mean_se(&lf);
        let z = (lm - left) / lse;
        println!(
            "{m:?}: X^2/g = {x2:.1} (dof {dof}, g {g:.1}); left well {lm:.4} +- {lse:.4} (z {z:.2})"
        );
        assert!(x2 < th, "{m:?}: X^2/g = {x2} > {th}");
        assert!(z.abs() < Z_MAX, "{m:?}: left well {lm} vs {left}");
        assert!(
            lse < 0.02,
            "{m:?}: left-well standard error {lse} too large"
        );
    }

    // R independent annealed walkers: the engine never resampling, read unweighted.
    let rs = runs(Variant::NoResampling);
    let h: Vec<&[f64]> = rs.iter().map(|a| a.unweighted.as_slice()).collect();
    let (x2, dof, g) = chi2_over_seeds(&h, &p);
    let lf: Vec<f64> = rs.iter().map(|a| a.left_unweighted).collect();
    let (lm, lse) = mean_se(&lf);
    println!(
        "independent annealed walkers: X^2/g = {x2:.0} (dof {dof}, g {g:.1}); \
         left well {lm:.4} +- {lse:.4}"
    );
    assert!(x2 > 10.0 * th, "lone annealed walkers passed: X^2/g = {x2}");
    assert!((lm - left).abs() > 0.2, "lone annealed walkers: left {lm}");
}

// ---------------------------------------------------------------------------------------
// 3. Resampling exactness
// ---------------------------------------------------------------------------------------

#[test]
fn resampling_keeps_r_and_is_unbiased() {
    // Expected copies m_i = R w_i / sum w with assorted fractional parts, a zero weight,
    // one replica owning several copies, and a total R different from the replica count.
    let w = [0.3, 2.45, 0.0, 0.05, 1.0, 0.71, 3.9, 0.12, 0.47, 1.0];
    let draws = 40_000;
    for r in [10usize, 7] {
        let total: f64 = w.iter().sum();
        let m: Vec<f64> = w.iter().map(|x| r as f64 * x / total).collect();
        for how in [Resampling::Systematic, Resampling::Nearest] {
            let mut rng = stream(3, 0);
            let mut sum = vec![0.0; w.len()];
            let mut both_01 = 0usize; // replicas 0 and 1 each above their floor
            for _ in 0..draws {
                let n = copies(&w, r, how, &mut rng);
                assert_eq!(n.iter().sum::<usize>(), r, "{how:?}: not exactly R");
                for i in 0..w.len() {
                    let k = n[i] as f64;
                    assert!(
                        k == m[i].floor() || k == m[i].ceil(),
                        "{how:?}: {k} copies of replica {i} (expected {})",
                        m[i]
                    );
                    sum[i] += k;
                }
                if n[0] as f64 > m[0].floor() && n[1] as f64 > m[1].floor() {
                    both_01 += 1;
                }
            }
            let mut worst: f64 = 0.0;
            for i in 0..w.len() {
                let f = m[i] - m[i].floor();
                // n_i - floor is Bernoulli(frac): its mean has this standard error.
                let se = (f * (1.0 - f) / draws as f64).sqrt();
                let mean = sum[i] / draws as f64;
                assert!(
                    (mean - m[i]).abs() <= 5.0 * se + 1e-12,
                    "{how:?}, R = {r}: replica {i} mean copies {mean} vs {}",
                    m[i]
                );
                worst = worst.max((mean - m[i]).abs() / se.max(1e-300));
            }
            println!(
                "{how:?}, R = {r}: worst |mean - m| = {worst:.2} SE; P(0 and 1 both up) = {:.3}",
                both_01 as f64 / draws as f64
            );
            // Power: plain rounding to the nearest integer would be off by far more.
            let rounding_bias = m.iter().map(|x| (x.round() - x).abs()).fold(0.0, f64::max);
            assert!(rounding_bias > 0.2);
        }
    }
    // Four replicas with m = 0.5 each, R = 2: systematic gives replicas {0, 2} or {1, 3}
    // (pointers u and u + 1), never two neighbours; nearest picks any pair equally
    // often (each pair with probability 1/6 under the random order).
    let w = [1.0; 4];
    let draws = 20_000;
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let mut rng = stream(4, 0);
        let mut adjacent = 0;
        for _ in 0..draws {
            let n = copies(&w, 2, how, &mut rng);
            assert_eq!(n.iter().sum::<usize>(), 2);
            assert!(n.iter().all(|&k| k <= 1));
            if n[0] == 1 && n[1] == 1 {
                adjacent += 1;
            }
        }
        let p = adjacent as f64 / draws as f64;
        println!("{how:?}: P(replicas 0 and 1 both copied) = {p:.4}");
        match how {
            Resampling::Systematic => assert_eq!(adjacent, 0),
            Resampling::Nearest => {
                let se = (1.0 / 6.0 * 5.0 / 6.0 / draws as f64).sqrt();
                assert!((p - 1.0 / 6.0).abs() < 5.0 * se, "{p}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. Scripted bookkeeping
// ---------------------------------------------------------------------------------------

/// A chain whose energy the test sets; `id` is inherited by clones.
#[derive(Clone, Debug)]
struct Scripted {
    e: f64,
    id: usize,
    rng: ChaCha8Rng,
    sweeps: Vec<f64>,
}

impl Chain for Scripted {
    fn energy(&self) -> f64 {
        self.e
    }
    fn sweep(&mut self, t: f64) {
        self.sweeps.push(t);
        let _: u64 = self.rng.random();
    }
}

impl Respawn for Scripted {
    fn respawn(&self, rng: ChaCha8Rng) -> Self {
        Scripted {
            rng,
            ..self.clone()
        }
    }
}

fn scripted(seed: u64, energies: &[f64]) -> Vec<Scripted> {
    energies
        .iter()
        .enumerate()
        .map(|(i, &e)| Scripted {
            e,
            id: i,
            rng: stream(seed, i as u64 + 1),
            sweeps: Vec::new(),
        })
        .collect()
}

fn opts(ess_fraction: f64, resampling: Resampling) -> PopulationOptions {
    PopulationOptions {
        ess_fraction,
        resampling,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// Pointer-by-pointer systematic resampling, written independently of the engine.
fn systematic_by_hand(w: &[f64], r: usize, u: f64) -> Vec<usize> {
    let total: f64 = w.iter().sum();
    let mut n = vec![0; w.len()];
    for j in 0..r {
        let x = (u + j as f64) / r as f64;
        let mut c = 0.0;
        for (i, &wi) in w.iter().enumerate() {
            c += wi / total;
            if x < c {
                n[i] += 1;
                break;
            }
        }
    }
    n
}

#[test]
fn scripted_weights_ess_resampling_and_families() {
    let seed = 7;
    let mut pop = Population::new(
        scripted(seed, &[0.0, 1.0, 2.0, f64::NAN]),
        stream(seed, 0),
        opts(0.9, Resampling::Systematic),
        seed,
    );
    pop.run_sweeps(3, 1.0);
    assert!(pop.chains.iter().all(|c| c.sweeps == [1.0; 3]));
    assert_eq!(pop.sweeps(), 3);

    // Step 1 -> 0.5: dbeta = 1, weights 1, e^-1, e^-2 and 0 for the NaN replica.
    let mut reference = stream(seed, 0);
    let rec = pop.step(1.0, 0.5);
    let w = [1.0, (-1.0f64).exp(), (-2.0f64).exp(), 0.0];
    let sw: f64 = w.iter().sum();
    let sw2: f64 = w.iter().map(|x| x * x).sum();
    assert!(rec.reweighted);
    assert_eq!(rec.sweep, 3);
    assert!(close(rec.ess, sw * sw / sw2), "ESS {}", rec.ess);
    assert!(close(rec.ln_z, (sw / 3.0).ln()), "ln Z {}", rec.ln_z);
    assert!(close(rec.mean_energy, (w[1] + 2.0 * w[2]) / sw));
    assert!(rec.resampled); // 1.96 < 0.9 * 4
    let n = systematic_by_hand(&w, 4, reference.random::<f64>());
    assert_eq!(n[3], 0);
    assert_eq!(rec.survivors, n.iter().filter(|&&k| k > 0).count());
    // Ordered by parent, the original first (its own stream, advanced by its 3 sweeps),
    // then its clones on streams CLONE_BASE + 0, 1, ... in order of creation.
    let mut expect_ids = Vec::new();
    let mut expect_rng = Vec::new();
    let mut k = 0;
    for (i, &ni) in n.iter().enumerate() {
        for c in 0..ni {
            expect_ids.push(i);
            if c == 0 {
                let mut own = stream(seed, i as u64 + 1);
                for _ in 0..3 {
                    let _: u64 = own.random();
                }
                expect_rng.push(own);
            } else {
                expect_rng.push(stream(seed, CLONE_BASE + k));
                k += 1;
            }
        }
    }
    let ids: Vec<usize> = pop.chains.iter().map(|c| c.id).collect();
    assert_eq!(ids, expect_ids);
    assert_eq!(pop.ancestors(), expect_ids.as_slice());
    for (c, r) in pop.chains.iter().zip(&expect_rng) {
        assert_eq!(&c.rng, r, "replica {} stream", c.id);
    }
    assert_eq!(pop.clones(), k);
    assert_eq!(rec.families, n.iter().filter(|&&k| k > 0).count());
    assert_eq!(pop.log_weights(), [0.0; 4]);
    let nu: Vec<f64> = n
        .iter()
        .filter(|&&k| k > 0)
        .map(|&k| k as f64 / 4.0)
        .collect();
    assert!(close(
        rec.family_entropy,
        -nu.iter().map(|v| v * v.ln()).sum::<f64>()
    ));

    // dbeta = 0: nothing changes, ln Z bit for bit, no draw.
    let ln_z = pop.ln_z();
    let rec = pop.step(0.5, 0.5);
    assert!(!rec.reweighted && !rec.resampled);
    assert_eq!(rec.ln_z.to_bits(), ln_z.to_bits());
    assert_eq!(rec.ess, 4.0);
    // Into T = 0 and out of it: no reweighting, ln Z kept; equal weights, no resampling.
    for (a, b) in [(0.5, 0.0), (0.0, 0.0), (0.0, 0.3)] {
        let rec = pop.step(a, b);
        assert!(!rec.reweighted && !rec.resampled, "{a} -> {b}");
        assert_eq!(rec.ln_z.to_bits(), ln_z.to_bits());
        assert_eq!(rec.t, b);
    }
    let mut after = reference.clone();
    assert_eq!(pop.state().rng.random::<u64>(), after.random::<u64>());
    assert_eq!(pop.history().len(), 5);
}

#[test]
fn scripted_zero_temperature_keeps_unequal_weights_and_huge_energies_do_not_overflow() {
    // Never resampling: weights are carried from step to step.
    let mut pop = Population::new(
        scripted(1, &[1e6, 1e6 + 1.0, 2e6, 1e6 + 0.5]),
        stream(1, 0),
        opts(0.0, Resampling::Nearest),
        1,
    );
    let rec = pop.step(1.0, 0.5);
    // ln Z = -1e6 + ln((1 + e^-1 + e^-0.5 + e^-1e6) / 4): finite, no overflow.
    let s = 1.0 + (-1.0f64).exp() + (-0.5f64).exp();
    assert!(close(rec.ln_z, -1e6 + (s / 4.0).ln()), "{}", rec.ln_z);
    assert!(!rec.resampled);
    assert_eq!(pop.log_weights()[0], 0.0);
    assert!(close(pop.log_weights()[1], -1.0));
    assert_eq!(pop.log_weights()[2], -1e6);
    let w_before = pop.log_weights().to_vec();
    let ess_before = rec.ess;
    // A second step: weights multiply (ln w add), ln Z accumulates.
    let rec2 = pop.step(0.5, 0.25);
    let lw: Vec<f64> = w_before
        .iter()
        .zip([1e6, 1e6 + 1.0, 2e6, 1e6 + 0.5])
        .map(|(l, e)| l - 2.0 * e)
        .collect();
    let lse = |v: &[f64]| {
        let m = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
    };
    assert!(close(rec2.ln_z - rec.ln_z, lse(&lw) - lse(&w_before)));
    let w_before = pop.log_weights().to_vec();
    let rec3 = pop.step(0.25, 0.0);
    assert!(!rec3.reweighted && !rec3.resampled);
    assert_eq!(pop.log_weights(), w_before.as_slice());
    assert_eq!(rec3.ln_z.to_bits(), rec2.ln_z.to_bits());
    assert!(rec3.ess < ess_before && rec3.ess == rec2.ess);

    // ess_fraction = 1 resamples whenever the weights are unequal, never when equal.
    let mut pop = Population::new(
        scripted(2, &[0.0; 5]),
        stream(2, 0),
        opts(1.0, Resampling::Systematic),
        2,
    );
    let rec = pop.step(2.0, 1.0);
    assert_eq!(rec.ess, 5.0);
    assert!(!rec.resampled);
    pop.chains[4].e = 3.0;
    let rec = pop.step(1.0, 0.9);
    assert!(rec.resampled);

    // Every energy NaN: no replica can be kept; recorded, no panic, no resampling.
    let mut pop = Population::new(
        scripted(3, &[f64::NAN; 3]),
        stream(3, 0),
        opts(1.0, Resampling::Systematic),
        3,
    );
    let rec = pop.step(1.0, 0.5);
    assert_eq!(rec.ess, 0.0);
    assert!(rec.ln_z.is_nan() && !rec.resampled);
    // The state, NaN and -inf included, goes through JSON and back exactly.
    let st = pop.state();
    let json = serde_json::to_string(&st).unwrap();
    let back: PopulationState = serde_json::from_str(&json).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), json);
    assert!(back.ln_z.is_nan() && back.log_weights.iter().all(|&l| l == f64::NEG_INFINITY));
}

// ---------------------------------------------------------------------------------------
// 5. Determinism and checkpoints
// ---------------------------------------------------------------------------------------

#[derive(Debug, PartialEq)]
struct Trace {
    history: Vec<StepRecord>,
    positions: Vec<usize>,
    ancestors: Vec<usize>,
    log_weights: Vec<f64>,
    rngs: Vec<ChaCha8Rng>,
    state: PopulationState,
}

fn trace(pop: &Population<Walker>) -> Trace {
    Trace {
        history: pop.history().to_vec(),
        positions: pop.chains.iter().map(|c| c.x).collect(),
        ancestors: pop.ancestors().to_vec(),
        log_weights: pop.log_weights().to_vec(),
        rngs: pop.chains.iter().map(|c| c.rng.clone()).collect(),
        state: pop.state(),
    }
}

const SMALL_R: usize = 60;

fn small_population(seed: u64, how: Resampling, ess_fraction: f64) -> Population<Walker> {
    let chains = (0..SMALL_R).map(|k| Walker::new(seed, k)).collect();
    Population::new(chains, stream(seed, 0), opts(ess_fraction, how), seed)
}

/// Steps first..last of a 60-step anneal from T_HOT to T_COLD, 2 sweeps each.
fn advance(pop: &mut Population<Walker>, first: usize, last: usize) {
    let t = |k: usize| T_HOT * (T_COLD / T_HOT).powf(k as f64 / 60.0);
    for k in first..last {
        if k == 0 {
            pop.run_sweeps(50, t(0));
        } else {
            pop.step(t(k - 1), t(k));
            pop.run_sweeps(2, t(k));
        }
    }
}

#[test]
fn same_run_on_one_and_three_threads() {
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                // Resampling at every step: the most clones.
                let mut pop = small_population(42, how, 1.0);
                advance(&mut pop, 0, 61);
                trace(&pop)
            })
        };
        let one = run(1);
        let three = run(3);
        let resamplings = one.history.iter().filter(|r| r.resampled).count();
        println!(
            "{how:?}: {resamplings} resamplings, {} clones, {} families",
            one.state.clones,
            one.history.last().unwrap().families
        );
        assert!(resamplings >= 5, "{how:?}: only {resamplings} resamplings");
        assert!(one.state.clones > 50);
        assert_eq!(one, three, "{how:?}");
    }
}

#[test]
fn resumed_from_state_equals_uninterrupted() {
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let mut whole = small_population(9, how, 0.97);
        advance(&mut whole, 0, 61);

        let mut first = small_population(9, how, 0.97);
        advance(&mut first, 0, 30);
        assert!(first.history().iter().any(|r| r.resampled));
        // Checkpointed with weights carried since the last resampling and clones made.
        assert!(first.log_weights().iter().any(|&l| l != 0.0));
        assert!(first.clones() > 0);
        // The engine state through JSON, as a checkpoint stores it; the chains as they
        // were (a checkpoint saves them separately).
        let json = serde_json::to_string(&first.state()).unwrap();
        let st: PopulationState = serde_json::from_str(&json).unwrap();
        assert_eq!(st, first.state());
        let mut resumed = Population::from_state(first.chains.clone(), st);
        drop(first);
        advance(&mut resumed, 30, 61);
        assert_eq!(trace(&resumed), trace(&whole), "{how:?}");
    }
}

#[test]
fn run_schedule_steps_per_block_and_does_not_depend_on_chunking() {
    let sched = Schedule {
        kind: ScheduleKind::Linear,
        t_start: T_HOT,
        t_end: T_COLD,
        exponent: 1.0,
        sweeps: 595,
    };
    let every = 10;
    // At once.
    let mut whole = small_population(5, Resampling::Nearest, 0.9);
    whole.run_schedule(0, sched.sweeps, every, |n| sched.at(n));
    // 60 blocks (the last one short), one step before each but the first, each to the
    // temperature of its block's last sweep: the run ends exactly at t_end.
    let h = whole.history();
    assert_eq!(h.len(), 59);
    for (b, rec) in h.iter().enumerate() {
        assert_eq!(
            rec.t,
            sched.at((b as u64 + 2) * every - 1),
            "block {}",
            b + 1
        );
        assert_eq!(rec.sweep, (b as u64 + 1) * every);
        assert!(rec.reweighted);
    }
    assert_eq!(h.last().unwrap().t, T_COLD);
    assert_eq!(whole.temperature(), Some(T_COLD));
    assert!(h.iter().any(|r| r.resampled));
    // In uneven chunks, through a checkpoint mid-block.
    let mut part = small_population(5, Resampling::Nearest, 0.9);
    part.run_schedule(0, 137, every, |n| sched.at(n));
    let st: PopulationState =
        serde_json::from_str(&serde_json::to_string(&part.state()).unwrap()).unwrap();
    let mut part = Population::from_state(part.chains.clone(), st);
    part.run_schedule(137, 3, every, |n| sched.at(n));
    // Records taken out (to a file) on the way leave the run unchanged.
    let mut taken = part.take_history();
    assert!(part.history().is_empty() && part.state().history.is_empty());
    part.run_schedule(140, sched.sweeps - 140, every, |n| sched.at(n));
    taken.extend(part.take_history());
    assert_eq!(taken, whole.history());
    let mut whole_trace = trace(&whole);
    whole_trace.history.clear();
    whole_trace.state.history.clear();
    assert_eq!(trace(&part), whole_trace);
}

// ---------------------------------------------------------------------------------------
// 6. A vesicle chain's clone
// ---------------------------------------------------------------------------------------

#[test]
fn vesicle_clone_copies_the_whole_chain_and_continues_on_its_own_stream() {
    use std::sync::Arc;
    use vesica::mc::VesicleChain;
    use vesica::mesh::Mesh;
    use vesica::model::{Absent, Bend, Critical, LineTension, Model, Typed};
    use vesica::setup::{place_types, TypeInfo};
    use vesica::state::Shell;

    let mesh = Arc::new(Mesh::icosadeltahedron(3, 1));
    let n = mesh.n_vertices();
    let types = [
        TypeInfo {
            name: "hard".into(),
            eps: 2.0,
            kappa: 0.5,
            count: n - n / 3,
        },
        TypeInfo {
            name: "soft".into(),
            eps: 0.5,
            kappa: 0.05,
            count: n / 3,
        },
    ];
    let model = Arc::new(Model::new(
        mesh.clone(),
        Typed::new(&[(2.0, 0.5), (0.5, 0.05)]),
        Bend(Critical::from_degrees(10.0)),
        LineTension { gamma: 0.1 },
        Absent,
    ));
    let mut rng = stream(1, 1);
    let shell = Shell::new(&mesh, mesh.positions.clone(), place_types(&types, &mut rng));
    let mut chain = VesicleChain::new(model, shell, 2, rng, 0.05);
    let t = 2e-3;
    for _ in 0..20 {
        chain.sweep(t);
    }
    assert!(chain.stats.displacement.accepted > 0 && chain.stats.swap.accepted > 0);

    // On the original's own stream position, a clone is indistinguishable from it: same
    // trajectory bit for bit, so positions, types, energies, caches and swap lists were
    // all copied.
    let mut twin = chain.respawn(chain.rng.clone());
    // On a fresh stream: the same configuration, then its own path.
    let fresh = stream(1, CLONE_BASE + 3);
    let mut other = chain.respawn(fresh.clone());
    assert_eq!(other.rng, fresh);
    let mut st = other.state();
    st.rng = chain.rng.clone();
    assert_eq!(st, chain.state());
    for _ in 0..20 {
        chain.sweep(t);
        twin.sweep(t);
        other.sweep(t);
    }
    assert_eq!(twin.state(), chain.state());
    assert_ne!(other.state().x, chain.state().x);
    // The clone's running energy stays that of its configuration.
    let (e, drift) = other.resync();
    assert!(
        drift.abs() <= 1e-9 * e.total().abs().max(1e-300),
        "drift {drift}"
    );
}
