//! The replica-exchange engine against exact answers.
//!
//! The vesicle is replaced by a model whose Boltzmann distribution is known exactly by
//! enumeration: one particle on a 1-D lattice of 115 sites in an asymmetric double well
//! with integer energies (`potential`). The left well is a single deep site (E = 0, walls
//! rising by 4 per site); the right well is broad and shallow (a bottom at E = 2, then a
//! staircase of three sites per energy level, up to 20 on both sides); between them a
//! barrier at E = 20. At the cold end of the ladder (T = 1) the distribution is bimodal,
//! 54 % left / 46 % right, and a lone chain never crosses the barrier (a move onto it is
//! accepted with probability e^-18 or less); at the hot end (T = 12) it crosses about
//! once every 15 sweeps. So the two coldest slots reach their Boltzmann distribution only
//! through exchanges: a run without exchanges fails there (checked below).
//!
//! `sweep(t)` is 16 Metropolis moves with jumps of +-1..3 sites (symmetric proposals,
//! moves off the lattice rejected), each chain with its own ChaCha8 stream.
//!
//! Tests: the energy histogram in every slot against Boltzmann (chi-square, plus the mean
//! energy against its exact value; with a power check against the neighbouring
//! temperatures and against deliberately wrong exchange rules); the swap acceptance of every pair against the value computed from the exact
//! distributions; identical histories on 1 and 3 rayon threads; and hand-computed
//! bookkeeping (permutation, acceptance, round trips, up-flow) on a scripted case.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vesica::sampler::tempering::Heading;
use vesica::sampler::{Chain, ExchangeStats, Tempering};

// ---------------------------------------------------------------------------------------
// The model
// ---------------------------------------------------------------------------------------

/// Highest energy level (barrier top and both outer walls).
pub(super) const TOP: u32 = 20;
/// Metropolis moves per sweep.
pub(super) const MOVES: usize = 16;
/// Largest jump of one move, in sites.
pub(super) const JUMP: usize = 3;
/// Slots, and the geometric ladder's ends.
const R: usize = 6;
pub(super) const T_COLD: f64 = 1.0;
pub(super) const T_HOT: f64 = 12.0;

/// U(x) for every site: left well 0, 4, 8, 12, 16; barrier 20, 20; right well a staircase
/// 19 .. 3 (three sites per level), bottom 2 (three sites), staircase 3 .. 20.
pub(super) fn potential() -> Vec<u32> {
    let (w, bottom) = (3, 2);
    let mut u: Vec<u32> = (0..5).map(|x| 4 * x).collect();
    u.extend([TOP, TOP]);
    for lev in (bottom + 1..TOP).rev() {
        u.extend(std::iter::repeat_n(lev, w));
    }
    u.extend(std::iter::repeat_n(bottom, w));
    for lev in bottom + 1..=TOP {
        u.extend(std::iter::repeat_n(lev, w));
    }
    u
}

/// Sites 0..LEFT are the left well (everything left of the barrier).
pub(super) const LEFT: usize = 5;

struct Walker {
    x: usize,
    u: Vec<u32>,
    rng: ChaCha8Rng,
}

impl Walker {
    fn new(u: &[u32], seed: u64, replica: usize) -> Walker {
        // All start at the bottom of the left well: the right well has to be found.
        Walker {
            x: 0,
            u: u.to_vec(),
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
            if de <= 0.0 || self.rng.random::<f64>() < (-de / t).exp() {
                self.x = y;
            }
        }
    }
}

fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

fn geometric_ladder() -> Vec<f64> {
    (0..R)
        .map(|k| T_COLD * (T_HOT / T_COLD).powf(k as f64 / (R - 1) as f64))
        .collect()
}

/// Exact Boltzmann distribution of the energy at temperature t, indexed by level.
fn boltzmann(u: &[u32], t: f64) -> Vec<f64> {
    let mut p = vec![0.0; TOP as usize + 1];
    for &e in u {
        p[e as usize] += (-f64::from(e) / t).exp();
    }
    let z: f64 = p.iter().sum();
    p.iter().map(|w| w / z).collect()
}

/// Expected acceptance of a swap between a replica drawn from p_i (slot at t_i) and one
/// drawn independently from p_j (slot at t_j), accepted with min(1, exp(rule.arg(..))).
fn expected_acceptance(p_i: &[f64], p_j: &[f64], t_i: f64, t_j: f64, rule: Rule) -> f64 {
    let mut a = 0.0;
    for (ei, &pi) in p_i.iter().enumerate() {
        for (ej, &pj) in p_j.iter().enumerate() {
            let x = rule.arg(t_i, t_j, ei as f64, ej as f64);
            a += pi * pj * x.exp().min(1.0);
        }
    }
    a
}

// ---------------------------------------------------------------------------------------
// A re-implementation of the exchange round with a replaceable rule (for the power check)
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    /// (1/T_i - 1/T_j)(E_i - E_j): the right one.
    Correct,
    /// The sign flipped.
    SignFlipped,
    /// (T_i - T_j)(E_i - E_j).
    TemperatureDifference,
    /// The right exponent times a factor (a subtle error).
    Scaled(f64),
    /// The right exponent, but with the energies of chains[s], chains[s+1] (indexed by
    /// slot instead of by replica: an indexing bug).
    BySlot,
}

impl Rule {
    fn arg(self, ti: f64, tj: f64, ei: f64, ej: f64) -> f64 {
        match self {
            Rule::Correct | Rule::BySlot => (1.0 / ti - 1.0 / tj) * (ei - ej),
            Rule::SignFlipped => -(1.0 / ti - 1.0 / tj) * (ei - ej),
            Rule::TemperatureDifference => (ti - tj) * (ei - ej),
            Rule::Scaled(f) => f * (1.0 / ti - 1.0 / tj) * (ei - ej),
        }
    }
}

/// Same pairs, parity, RNG use and permutation update as `Tempering::exchange`, but with
/// `rule` deciding; no statistics. Driven through the engine's public fields.
fn exchange_with<C: Chain>(eng: &mut Tempering<C>, temps: &[f64], rule: Rule) {
    let r = eng.slots();
    let mut s = eng.parity;
    while s + 1 < r {
        let (a, b) = (eng.replica_in_slot[s], eng.replica_in_slot[s + 1]);
        let (ea, eb) = match rule {
            Rule::BySlot => (eng.chains[s].energy(), eng.chains[s + 1].energy()),
            _ => (eng.chains[a].energy(), eng.chains[b].energy()),
        };
        let arg = rule.arg(temps[s], temps[s + 1], ea, eb);
        let u: f64 = eng.rng.random();
        if arg >= 0.0 || u < arg.exp() {
            eng.replica_in_slot.swap(s, s + 1);
            eng.slot_of_replica[a] = s + 1;
            eng.slot_of_replica[b] = s;
        }
        s += 2;
    }
    eng.parity = 1 - eng.parity;
}

// ---------------------------------------------------------------------------------------
// Runs and statistics
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Exchange {
    /// `Tempering::exchange`.
    Engine,
    /// `exchange_with(rule)`.
    Scratch(Rule),
    /// No exchanges at all.
    Off,
}

struct Run {
    /// Per slot: energy level of its occupant after every recorded round.
    energies: Vec<Vec<u8>>,
    /// Per pair: outcome of every recorded attempt (engine runs only).
    accepted: Vec<Vec<bool>>,
    /// Engine statistics over the recorded rounds (engine runs only).
    stats: Option<ExchangeStats>,
    elapsed: Duration,
}

fn zeroed(st: &ExchangeStats) -> ExchangeStats {
    let mut z = st.clone();
    for v in [
        &mut z.attempts,
        &mut z.accepts,
        &mut z.round_trips,
        &mut z.up_visits,
        &mut z.labelled_visits,
    ] {
        v.iter_mut().for_each(|c| *c = 0);
    }
    z.trip_rounds = 0;
    z.rounds = 0;
    z.heading.iter_mut().for_each(|h| *h = Heading::Unknown);
    z.trip_start.iter_mut().for_each(|s| *s = None);
    z
}

/// `burn + rounds` rounds of (one sweep on every chain, one exchange round); records the
/// slot energies after each of the last `rounds`. Engine statistics restart after burn-in.
fn simulate(seed: u64, how: Exchange, burn: usize, rounds: usize) -> Run {
    let u = potential();
    let ladder = geometric_ladder();
    let chains = (0..R).map(|k| Walker::new(&u, seed, k)).collect();
    let mut eng = Tempering::new(chains, ladder.clone(), stream(seed, 0));
    let start = Instant::now();
    let mut energies: Vec<Vec<u8>> = (0..R).map(|_| Vec::with_capacity(rounds)).collect();
    let mut accepted: Vec<Vec<bool>> = (1..R).map(|_| Vec::with_capacity(rounds / 2 + 1)).collect();
    for i in 0..burn + rounds {
        eng.run_sweeps(i as u64, 1, |slot, _| ladder[slot]);
        let before = eng.stats.accepts.clone();
        match how {
            Exchange::Engine => eng.exchange(&ladder),
            Exchange::Scratch(rule) => exchange_with(&mut eng, &ladder, rule),
            Exchange::Off => {}
        }
        if i + 1 == burn {
            eng.stats = zeroed(&eng.stats);
        } else if i >= burn {
            for (s, e) in energies.iter_mut().enumerate() {
                e.push(eng.chains[eng.replica_in_slot[s]].energy() as u8);
            }
            if how == Exchange::Engine {
                let parity = 1 - eng.parity; // the parity this round used
                for s in (parity..R - 1).step_by(2) {
                    accepted[s].push(eng.stats.accepts[s] > before[s]);
                }
            }
        }
    }
    Run {
        energies,
        accepted,
        stats: (how == Exchange::Engine).then(|| eng.stats.clone()),
        elapsed: start.elapsed(),
    }
}

/// Number of batches for batch-means error estimates.
const BATCHES: usize = 50;

/// Batch-means estimate of the variance inflation 2*tau_int of the mean of `x` (1 for
/// uncorrelated samples), with BATCHES batches (each far longer than any tau here).
fn inflation(x: &[f64]) -> f64 {
    let l = x.len() / BATCHES;
    let x = &x[..l * BATCHES];
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    if var == 0.0 {
        return 1.0;
    }
    let bm: Vec<f64> = x
        .chunks(l)
        .map(|c| c.iter().sum::<f64>() / l as f64)
        .collect();
    let vb = bm.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
    l as f64 * vb / var
}

/// Standard error of the mean of `x` by batch means.
fn batch_se(x: &[f64]) -> f64 {
    let l = x.len() / BATCHES;
    let bm: Vec<f64> = x[..l * BATCHES]
        .chunks(l)
        .map(|c| c.iter().sum::<f64>() / l as f64)
        .collect();
    let mean = bm.iter().sum::<f64>() / BATCHES as f64;
    let vb = bm.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
    (vb / BATCHES as f64).sqrt()
}

/// Consecutive energy levels pooled so that every bin expects at least this many raw
/// samples (with inflation up to ~100, still >= 5 effective samples per bin).
const MIN_EXPECTED: f64 = 500.0;

/// Bins (sets of levels) from the exact distribution and the sample count only.
fn bins_for(p: &[f64], n: f64) -> Vec<Vec<usize>> {
    let mut bins: Vec<Vec<usize>> = Vec::new();
    let mut cur = Vec::new();
    let mut acc = 0.0;
    for (k, &pk) in p.iter().enumerate() {
        if pk == 0.0 {
            continue;
        }
        cur.push(k);
        acc += pk * n;
        if acc >= MIN_EXPECTED {
            bins.push(std::mem::take(&mut cur));
            acc = 0.0;
        }
    }
    if !cur.is_empty() {
        match bins.last_mut() {
            Some(b) => b.extend(cur),
            None => bins.push(cur),
        }
    }
    bins
}

struct Chi2 {
    /// Raw Pearson statistic.
    raw: f64,
    dof: usize,
    /// Largest inflation 2*tau_int among the bins' indicator series.
    g: f64,
}

impl Chi2 {
    /// The statistic corrected for autocorrelation.
    fn corrected(&self) -> f64 {
        self.raw / self.g
    }
}

/// Pearson chi-square of `samples` against `p`, over bins fixed by `bins_for(p)`. The
/// inflation g is measured on the bins' indicator series.
fn chi2(samples: &[u8], p: &[f64]) -> Chi2 {
    let n = samples.len() as f64;
    let bins = bins_for(p, n);
    let mut bin_of = vec![usize::MAX; p.len()];
    for (b, levels) in bins.iter().enumerate() {
        for &k in levels {
            bin_of[k] = b;
        }
    }
    let mut counts = vec![0.0; bins.len()];
    let mut outside = 0.0;
    for &e in samples {
        match bin_of.get(e as usize) {
            Some(&b) if b != usize::MAX => counts[b] += 1.0,
            _ => outside += 1.0,
        }
    }
    assert_eq!(outside, 0.0, "sampled an energy the model cannot have");
    let mut raw = 0.0;
    for (b, levels) in bins.iter().enumerate() {
        let e = n * levels.iter().map(|&k| p[k]).sum::<f64>();
        raw += (counts[b] - e).powi(2) / e;
    }
    let g = (0..bins.len())
        .map(|b| {
            let ind: Vec<f64> = samples
                .iter()
                .map(|&e| if bin_of[e as usize] == b { 1.0 } else { 0.0 })
                .collect();
            inflation(&ind)
        })
        .fold(1.0, f64::max);
    Chi2 {
        raw,
        dof: bins.len() - 1,
        g,
    }
}

/// (mean sampled energy - exact mean) / batch-means standard error.
fn mean_energy_z(samples: &[u8], p: &[f64]) -> f64 {
    let x: Vec<f64> = samples.iter().map(|&e| f64::from(e)).collect();
    let exact: f64 = p.iter().enumerate().map(|(e, q)| e as f64 * q).sum();
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    (mean - exact) / batch_se(&x)
}

/// Bound on |z| of the mean energy (z from batch means, so autocorrelation is included).
const Z_MAX: f64 = 5.0;

/// Upper quantile of chi-square(dof) at the standard-normal z (Wilson-Hilferty).
fn chi2_quantile(dof: usize, z: f64) -> f64 {
    let k = dof as f64;
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// Pass threshold for the corrected statistic: the 1 - 3e-7 quantile (z = 5).
fn threshold(dof: usize) -> f64 {
    chi2_quantile(dof, 5.0)
}

// The autocorrelation argument. Successive rounds are strongly correlated: at the cold
// end a slot's energy only changes well when a replica that crossed the barrier near the
// hot end is exchanged down, so the bin indicators there have 2*tau_int ~ 50-100 rounds;
// at the hot end ~5. With correlated samples the counts' variances are inflated by each
// bin's 2*tau_int, so X^2 is (roughly) a sum of chi-square(1) terms scaled by those
// factors, each at most g = max over bins. X^2 / g is therefore stochastically no larger
// than chi-square(dof) (conservative; at the hot end, where the slow mode hardly shows in
// the bins, X^2/g comes out well below dof). g is measured per run and per slot by batch
// means (50 batches of 4000 rounds, far longer than tau). The z = 5 quantile leaves room
// for the ~20 % error of g. The test still discriminates: the same samples against the
// NEIGHBOURING slot's exact distribution give X^2/g of several hundred to thousands,
// far above every threshold (asserted below), and gross errors in the exchange rule
// fail by factors of 20 to 3000. Being conservative, the chi-square resolves the cold
// slot's well weights only to about +-0.06; the mean energy, whose batch-means standard
// error includes the autocorrelation exactly (no max over bins), is the sharper check and
// also catches an exponent off by a factor of 0.8.

const SEED: u64 = 20_240_611;
const BURN: usize = 5_000;
const ROUNDS: usize = 200_000;

/// The main engine run, shared by the histogram and the acceptance tests.
fn main_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| simulate(SEED, Exchange::Engine, BURN, ROUNDS))
}

/// Per slot: the corrected statistic against the slot's own temperature, and the
/// smallest one against a neighbouring slot's temperature.
fn slot_chi2(run: &Run) -> Vec<(Chi2, f64)> {
    let u = potential();
    let ladder = geometric_ladder();
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    (0..R)
        .map(|s| {
            let own = chi2(&run.energies[s], &exact[s]);
            let neighbour = [s.wrapping_sub(1), s + 1]
                .into_iter()
                .filter(|&n| n < R)
                .map(|n| chi2(&run.energies[s], &exact[n]).corrected())
                .fold(f64::INFINITY, f64::min);
            (own, neighbour)
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// 1. Energy histograms in every slot
// ---------------------------------------------------------------------------------------

#[test]
fn every_slot_samples_its_boltzmann_distribution() {
    let run = main_run();
    let ladder = geometric_ladder();
    let u = potential();
    let p_cold = boltzmann(&u, ladder[0]);
    let left_cold: f64 = u[..LEFT]
        .iter()
        .map(|&e| (-f64::from(e) / ladder[0]).exp())
        .sum::<f64>()
        / u.iter()
            .map(|&e| (-f64::from(e) / ladder[0]).exp())
            .sum::<f64>();
    use std::fmt::Write;
    let mut out = String::new();
    writeln!(
        out,
        "main run: {} rounds in {:.2?}; cold slot p(E=0) = {:.3}, p(left well) = {left_cold:.3}",
        ROUNDS, run.elapsed, p_cold[0]
    )
    .unwrap();
    let st = run.stats.as_ref().unwrap();
    writeln!(
        out,
        "round trips {} (mean {:.1} rounds), up-flow f = {:.3?}",
        st.total_round_trips(),
        st.mean_round_trip_rounds(),
        st.up_fraction()
    )
    .unwrap();
    writeln!(
        out,
        "slot      T   dof      X^2      g  X^2/g  thresh  neighbour X^2/g   <E> exact     z"
    )
    .unwrap();
    let mut power = Vec::new();
    let mut failures = Vec::new();
    for (s, (c, nb)) in slot_chi2(run).into_iter().enumerate() {
        let th = threshold(c.dof);
        let p = boltzmann(&u, ladder[s]);
        let mean: f64 = p.iter().enumerate().map(|(e, q)| e as f64 * q).sum();
        let z = mean_energy_z(&run.energies[s], &p);
        writeln!(
            out,
            "{s:4} {:6.3} {:5} {:8.1} {:6.1} {:6.2} {:7.1} {:10.0}   {mean:9.3} {z:5.2}",
            ladder[s],
            c.dof,
            c.raw,
            c.g,
            c.corrected(),
            th,
            nb
        )
        .unwrap();
        if z.abs() > Z_MAX {
            failures.push(format!("slot {s}: mean energy off by z = {z:.2}"));
        }
        if c.corrected() > th {
            failures.push(format!("slot {s}: X^2/g = {:.1} > {th:.1}", c.corrected()));
        }
        // Power: the neighbouring temperature is rejected by a wide margin.
        power.push((s, nb, th));
    }
    print!("{out}");
    assert!(failures.is_empty(), "{failures:?}");
    for (s, nb, th) in power {
        assert!(
            nb > 5.0 * th,
            "slot {s}: neighbour X^2/g = {nb:.1} is not far above {th:.1}"
        );
    }
    // Bookkeeping that must hold for any run: the ends of f(T), and trips happened.
    let f = st.up_fraction();
    assert_eq!(f[0], 1.0);
    assert_eq!(f[R - 1], 0.0);
    assert!(st.total_round_trips() > 1000);
}

// ---------------------------------------------------------------------------------------
// 1b. Power: wrong rules and no exchanges fail; the scratch exchange equals the engine's
// ---------------------------------------------------------------------------------------

#[test]
fn wrong_exchange_rules_fail_the_histogram_test() {
    // The scratch exchange with the correct rule reproduces the engine exactly, so the
    // wrong-rule runs below differ from the engine in the rule alone.
    let u = potential();
    let ladder = geometric_ladder();
    let mk = || {
        let chains = (0..R).map(|k| Walker::new(&u, 5, k)).collect();
        Tempering::new(chains, ladder.clone(), stream(5, 0))
    };
    let (mut a, mut b) = (mk(), mk());
    for i in 0..3_000u64 {
        a.run_sweeps(i, 1, |s, _| ladder[s]);
        b.run_sweeps(i, 1, |s, _| ladder[s]);
        a.exchange(&ladder);
        exchange_with(&mut b, &ladder, Rule::Correct);
        assert_eq!(a.replica_in_slot, b.replica_in_slot, "round {i}");
    }
    assert!(a.stats.accepts.iter().sum::<u64>() > 1000);

    // Each variant: 40 000 recorded rounds, another seed. Failing = the chi-square
    // statistic above its threshold (ratio > 1) or |z| of the mean energy above Z_MAX in
    // some slot.
    let rounds = 40_000;
    let cases = [
        (
            "correct rule, scratch exchange",
            Exchange::Scratch(Rule::Correct),
        ),
        ("sign flipped", Exchange::Scratch(Rule::SignFlipped)),
        (
            "(T_i - T_j) for (1/T_i - 1/T_j)",
            Exchange::Scratch(Rule::TemperatureDifference),
        ),
        ("energies indexed by slot", Exchange::Scratch(Rule::BySlot)),
        ("exponent x 0.8", Exchange::Scratch(Rule::Scaled(0.8))),
        ("no exchanges", Exchange::Off),
    ];
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    for (name, how) in cases {
        let run = simulate(SEED + 1, how, 2_000, rounds);
        let ratios: Vec<f64> = slot_chi2(&run)
            .iter()
            .map(|(c, _)| c.corrected() / threshold(c.dof))
            .collect();
        let zs: Vec<f64> = (0..R)
            .map(|s| mean_energy_z(&run.energies[s], &exact[s]))
            .collect();
        println!(
            "{name:32} ({:.2?})\n    chi-square X^2/g / threshold per slot {ratios:.2?}\n    \
             mean-energy z per slot                {zs:.1?}",
            run.elapsed
        );
        let worst_ratio = ratios.iter().cloned().fold(0.0, f64::max);
        let worst_z = zs.iter().map(|z| z.abs()).fold(0.0, f64::max);
        match how {
            Exchange::Scratch(Rule::Correct) => {
                assert!(worst_ratio < 1.0 && worst_z < Z_MAX, "{name} failed");
            }
            // Subtle: too small a change for the (conservative) chi-square at this run
            // length, but the mean energies see it.
            Exchange::Scratch(Rule::Scaled(_)) => {
                assert!(
                    worst_z > Z_MAX,
                    "{name} passed the mean-energy test: {zs:.1?}"
                );
            }
            // Gross errors: far above both thresholds.
            _ => {
                assert!(
                    worst_ratio > 3.0,
                    "{name} passed the histogram test: {ratios:.2?}"
                );
                assert!(
                    worst_z > 3.0 * Z_MAX,
                    "{name} passed the mean-energy test: {zs:.1?}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2. Swap acceptance of every pair against the exact value
// ---------------------------------------------------------------------------------------

#[test]
fn swap_acceptance_matches_exact_distributions() {
    let run = main_run();
    let st = run.stats.as_ref().unwrap();
    let u = potential();
    let ladder = geometric_ladder();
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    let measured = st.acceptance();
    let mut out = String::from(
        "pair  measured     exact  |diff|  5*SE(batch)  SE/SE(binomial)  (T_i-T_j) rule on exact p\n",
    );
    let mut checks = Vec::new();
    for s in 0..R - 1 {
        let series: Vec<f64> = run.accepted[s]
            .iter()
            .map(|&a| f64::from(u8::from(a)))
            .collect();
        // The stats count exactly the recorded attempts: every other round.
        assert_eq!(st.attempts[s] as usize, series.len());
        assert_eq!(st.attempts[s] as usize, ROUNDS / 2);
        let mean = series.iter().sum::<f64>() / series.len() as f64;
        assert!((mean - measured[s]).abs() < 1e-12);

        let (pi, pj, ti, tj) = (&exact[s], &exact[s + 1], ladder[s], ladder[s + 1]);
        let a = expected_acceptance(pi, pj, ti, tj, Rule::Correct);
        // What the (T_i - T_j) rule would accept on the same distributions.
        let alt = expected_acceptance(pi, pj, ti, tj, Rule::TemperatureDifference);
        // Successive attempts are correlated (the same replicas meet again), so the
        // standard error is from batch means, not binomial.
        let se = batch_se(&series);
        let binomial = (a * (1.0 - a) / series.len() as f64).sqrt();
        let tol = 5.0 * se;
        let diff = (measured[s] - a).abs();
        out += &format!(
            "{s}-{}  {:8.4}  {a:8.4}  {diff:6.4}  {tol:11.4}  {:15.2}  {alt:.4}\n",
            s + 1,
            measured[s],
            se / binomial
        );
        checks.push((s, measured[s], a, alt, tol, diff));
    }
    print!("{out}");
    for (s, m, a, alt, tol, diff) in checks {
        assert!(
            tol < 0.025,
            "pair {s}: tolerance {tol} too loose to mean anything"
        );
        assert!(
            diff < tol,
            "pair {s}: measured {m} vs exact {a} (tol {tol})"
        );
        // The tolerance resolves a wrong rule's acceptance.
        assert!((alt - a).abs() > 3.0 * tol, "pair {s}");
    }
}

// ---------------------------------------------------------------------------------------
// 3. Determinism across thread counts
// ---------------------------------------------------------------------------------------

#[derive(Debug, PartialEq)]
struct History {
    perms: Vec<Vec<usize>>,
    energies: Vec<Vec<f64>>,
    positions: Vec<usize>,
    stats: ExchangeStats,
    rng_next: u64,
}

fn history(threads: usize) -> History {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let u = potential();
        let ladder = geometric_ladder();
        let chains = (0..R).map(|k| Walker::new(&u, 99, k)).collect();
        let mut eng = Tempering::new(chains, ladder.clone(), stream(99, 0));
        let (mut perms, mut energies) = (Vec::new(), Vec::new());
        let mut done = 0u64;
        for round in 0..2_000u64 {
            // Uneven sweep counts and a sweep-dependent schedule.
            let count = 1 + round % 3;
            let lad = &ladder;
            eng.run_sweeps(done, count, |slot, sweep| {
                lad[slot] * (1.0 + 0.1 * (sweep % 5) as f64)
            });
            done += count;
            eng.exchange(&ladder);
            perms.push(eng.replica_in_slot.clone());
            energies.push(eng.chains.iter().map(|c| c.energy()).collect());
        }
        History {
            perms,
            energies,
            positions: eng.chains.iter().map(|c| c.x).collect(),
            stats: eng.stats.clone(),
            rng_next: eng.rng.random(),
        }
    })
}

#[test]
fn same_history_on_one_and_three_threads() {
    let one = history(1);
    let three = history(3);
    assert!(
        one.stats.accepts.iter().sum::<u64>() > 1000,
        "exchanges happened"
    );
    assert!(one.perms.windows(2).filter(|w| w[0] != w[1]).count() > 500);
    for (i, (a, b)) in one.perms.iter().zip(&three.perms).enumerate() {
        assert_eq!(a, b, "permutation differs at round {i}");
    }
    assert_eq!(one, three);
}

// ---------------------------------------------------------------------------------------
// 4. Scripted bookkeeping
// ---------------------------------------------------------------------------------------

/// A chain whose energy the test sets; it records the temperatures it is swept at.
struct Scripted {
    e: f64,
    seen: Vec<f64>,
}

impl Chain for Scripted {
    fn energy(&self) -> f64 {
        self.e
    }
    fn sweep(&mut self, t: f64) {
        self.seen.push(t);
    }
}

#[derive(Clone, Copy, Debug)]
enum Force {
    /// Equal energies: exponent 0, accepted.
    AcceptEqual,
    /// Colder slot's occupant higher in energy: exponent > 0, accepted.
    AcceptUphill,
    /// Colder slot's occupant 1e4 lower: exp(-5000) = 0, rejected whatever u is.
    RejectHuge,
    /// A NaN energy: rejected.
    RejectNan,
}

#[test]
fn scripted_round_trips_acceptance_and_flow() {
    use Force::*;
    use Heading::{Down, Up};
    let ladder = vec![1.0, 2.0, 4.0];
    let chains = (0..3)
        .map(|_| Scripted {
            e: 0.0,
            seen: Vec::new(),
        })
        .collect();
    let mut eng = Tempering::new(chains, ladder.clone(), stream(7, 0));

    // With three slots a round tries one pair: (0,1) in rounds 1, 3, ...; (1,2) in 2, 4, ...
    // Expected occupant of slots 0, 1, 2 after each round, worked out by hand.
    let script: [(Force, [usize; 3]); 12] = [
        (AcceptEqual, [1, 0, 2]), // 1: r1 reaches the cold end, heading up, trip from 1
        (AcceptUphill, [1, 2, 0]), // 2
        (AcceptEqual, [2, 1, 0]), // 3: r2 at the cold end, trip from 3
        (AcceptUphill, [2, 0, 1]), // 4: r1 at the hot end, heading down
        (AcceptEqual, [0, 2, 1]), // 5: r0 at the cold end, trip from 5
        (AcceptEqual, [0, 1, 2]), // 6: r2 at the hot end
        (AcceptUphill, [1, 0, 2]), // 7: r1 back cold: round trip 1 -> 7 (6 rounds)
        (RejectHuge, [1, 0, 2]),  // 8
        (AcceptUphill, [0, 1, 2]), // 9: r0 back cold without the hot end: no trip
        (AcceptEqual, [0, 2, 1]), // 10: r1 at the hot end
        (AcceptEqual, [2, 0, 1]), // 11: r2 back cold: round trip 3 -> 11 (8 rounds)
        (RejectNan, [2, 0, 1]),   // 12
    ];
    let mut sweep = 0u64;
    for (k, &(force, expect)) in script.iter().enumerate() {
        let round = k + 1;
        // Sweeps see their slot's temperature and the sweep numbers first..first+count.
        eng.chains.iter_mut().for_each(|c| c.seen.clear());
        eng.run_sweeps(sweep, 2, |slot, n| (1000 * slot as u64 + n) as f64);
        for (r, c) in eng.chains.iter().enumerate() {
            let s = eng.slot_of_replica[r] as u64;
            assert_eq!(
                c.seen,
                vec![(1000 * s + sweep) as f64, (1000 * s + sweep + 1) as f64]
            );
        }
        sweep += 2;

        let s = eng.parity;
        assert_eq!(s, k % 2);
        let (cold, hot) = (eng.replica_in_slot[s], eng.replica_in_slot[s + 1]);
        eng.chains.iter_mut().for_each(|c| c.e = 0.0);
        match force {
            AcceptEqual => {}
            AcceptUphill => eng.chains[cold].e = 5.0,
            RejectHuge => eng.chains[hot].e = 1e4,
            RejectNan => eng.chains[cold].e = f64::NAN,
        }
        eng.exchange(&ladder);
        assert_eq!(eng.replica_in_slot, expect, "round {round} ({force:?})");
        for (slot, &rep) in eng.replica_in_slot.iter().enumerate() {
            assert_eq!(
                eng.slot_of_replica[rep], slot,
                "inverse permutation, round {round}"
            );
        }
        let trips: [u64; 3] = match round {
            1..=6 => [0, 0, 0],
            7..=10 => [0, 1, 0],
            _ => [0, 1, 1],
        };
        assert_eq!(
            eng.stats.round_trips, trips,
            "round trips after round {round}"
        );
        assert_eq!(eng.stats.rounds, round as u64);
    }

    let st = &eng.stats;
    assert_eq!(st.attempts, [6, 6]);
    assert_eq!(st.accepts, [6, 4]);
    assert_eq!(st.acceptance(), [1.0, 4.0 / 6.0]);
    assert_eq!(st.total_round_trips(), 2);
    assert_eq!(st.trip_rounds, 6 + 8);
    assert_eq!(st.mean_round_trip_rounds(), 7.0);
    // Per slot, per round: who was heading up (U), down (D) or unlabelled (-):
    //   round  1  2  3  4  5  6  7  8  9 10 11 12
    //   slot0  U  U  U  U  U  U  U  U  U  U  U  U
    //   slot1  -  -  U  -  U  D  U  U  U  D  U  U
    //   slot2  -  -  -  D  D  D  D  D  D  D  D  D
    assert_eq!(st.up_visits, [12, 7, 0]);
    assert_eq!(st.labelled_visits, [12, 9, 9]);
    assert_eq!(st.up_fraction(), [1.0, 7.0 / 9.0, 0.0]);
    assert_eq!(st.heading, [Up, Down, Up]);
    assert_eq!(st.trip_start, [Some(5), Some(7), Some(11)]);

    // One uniform draw per attempted pair, whatever the outcome.
    let mut reference = stream(7, 0);
    for _ in 0..12 {
        let _: f64 = reference.random();
    }
    assert_eq!(eng.rng, reference);

    // Before any exchange: acceptance undefined, no trips.
    let fresh = Tempering::new(
        (0..3)
            .map(|_| Scripted {
                e: 0.0,
                seen: Vec::new(),
            })
            .collect(),
        ladder,
        stream(7, 0),
    );
    assert!(fresh.stats.acceptance().iter().all(|a| a.is_nan()));
    assert!(fresh.stats.mean_round_trip_rounds().is_nan());
}
