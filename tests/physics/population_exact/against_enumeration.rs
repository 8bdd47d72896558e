//! Annealing runs of 500 walkers from T = 12 to T = 1 over independent seeds: ln Z and
//! the final population's weighted energy histogram and left-well share against
//! enumeration, with deliberately wrong reweightings and lone annealed walkers failing.

use std::sync::OnceLock;

use super::*;
use crate::tempering_exact::statistics::chi2_quantile;
use crate::tempering_exact::{boltzmann, TOP, T_COLD, T_HOT};
use vesica::rng::stream;
use vesica::sampler::{Chain, Population};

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
/// make the replicas of one run correlated). As in tempering_exact/statistics.rs, X^2 / g is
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

#[test]
fn final_population_is_boltzmann_and_lone_annealed_walkers_are_not() {
    let p = boltzmann(u_static(), T_COLD);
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
