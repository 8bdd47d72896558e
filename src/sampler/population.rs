//! Population annealing (Machta 2010; Wang, Machta & Katzgraber 2015).
//!
//! R replicas share one temperature, which follows the annealing schedule in steps. At a
//! step from T to T' every replica's weight is multiplied by exp(-(1/T' - 1/T) E_i); the
//! weighted population then represents the Boltzmann distribution at T', and
//!
//!   ln(Z(T') / Z(T)) ~ ln( sum_i w_i exp(-(1/T' - 1/T) E_i) / sum_i w_i ),
//!
//! summed over the steps, estimates the free-energy difference along the schedule. When
//! the effective sample size ESS = (sum w)^2 / sum w^2 falls below `ess_fraction * R` the
//! population is resampled to exactly R replicas with equal weights: replica i gets n_i
//! copies with E[n_i] = R w_i / sum w, and n_i is always one of the two integers nearest
//! that value ([`copies`]). Weights are carried between resamplings (in log space, shifted
//! so that the largest is 1), so `ess_fraction = 1` resamples at every step that leaves
//! the weights unequal (the original algorithm) and `ess_fraction = 0` never does
//! (annealed importance sampling). On the exact test model (tests/physics/population_exact/)
//! resampling at every small step doubled the spread of ln Z against 0.5 or 0.9: each
//! resampling adds noise of the order of the weights' spread, so frequent resampling of
//! nearly equal weights costs more than it saves.
//!
//! Sweeps run in parallel on the rayon pool, each replica with its own RNG. A clone is a
//! copy of the whole chain ([`Respawn`]) that continues on a fresh stream: the k-th clone
//! made in the run (k = 0, 1, ...) gets `rng::clone(seed, k)`; the
//! surviving original keeps its stream. Resampling draws only from the engine's own
//! stream. So the result does not depend on the thread count, and a run resumed from
//! [`Population::state`] continues bit for bit.
//!
//! Special steps:
//! - T' = T: dbeta = 0, no reweighting (ln Z unchanged exactly; the ESS test is still
//!   made on the carried weights);
//! - T' = 0 or T = 0 (beta infinite): no reweighting either, recorded with
//!   `reweighted = false` and ln Z left at its last finite-temperature value. Reweighting
//!   into beta = inf would keep only the lowest-energy replicas (all copies of one
//!   configuration if its energy is unique) and ln Z(0) is infinite; at T = 0 the sweeps
//!   are downhill-only and every replica counts equally, so the population keeps all its
//!   minima.
//! - A replica whose energy is not finite (NaN, +-inf) gets weight 0 at every step: it is
//!   never copied and leaves the population at the next resampling. It takes no part in
//!   the ln Z increment (neither numerator nor denominator). If no replica has a finite
//!   energy and positive weight, the step records ESS 0 and ln Z NaN and does not resample.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Chain, Respawn};

/// Stream of the k-th clone: `CLONE_BASE + k`. Far above the replica streams (replica r
/// uses stream r + 1, the exchange / resampling stream is 0), so the two never meet for
/// fewer than 2^32 - 1 replicas or clones.
pub use crate::rng::CLONE_BASE;

/// How a population is resampled to exactly R replicas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    /// Systematic: R pointers (u + j) / R, j = 0..R, one uniform u, over the cumulative
    /// normalised weights in replica order.
    Systematic,
    /// Nearest integer with the total fixed: replica i gets floor(m_i) copies,
    /// m_i = R w_i / sum w, plus one more for K = R - sum floor(m_i) replicas chosen
    /// without replacement with inclusion probabilities exactly frac(m_i) (systematic
    /// selection over the fractional parts taken in a random order). Same marginals as
    /// `Systematic`; the random order decorrelates replicas that are neighbours by index
    /// (taken in index order, this scheme would be identical to `Systematic`).
    Nearest,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PopulationOptions {
    /// Resample when ESS < ess_fraction * R; in [0, 1] (1: whenever the weights are
    /// unequal, 0: never).
    pub ess_fraction: f64,
    pub resampling: Resampling,
}

/// What one step did. `ln_z`, `mean_energy` and `family_entropy` may be NaN (see the
/// module notes), hence the JSON-safe float encoding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Sweeps every replica had done (`run_sweeps` / `run_schedule`) before the step.
    pub sweep: u64,
    /// The temperature stepped to.
    pub t: f64,
    /// False when the step did not reweight (t unchanged, or either end at T = 0).
    pub reweighted: bool,
    /// Effective sample size after reweighting, before resampling, in replicas (0..=R).
    pub ess: f64,
    /// Weighted mean energy at t (after reweighting, before resampling): the population's
    /// estimate of <E>_t.
    #[serde(with = "nonfinite")]
    pub mean_energy: f64,
    pub resampled: bool,
    /// Replicas with at least one copy in this resampling (R when not resampled, less
    /// any replica with weight 0).
    pub survivors: usize,
    /// ln(Z(t) / Z(t_first)) so far, t_first being the temperature the run started at.
    #[serde(with = "nonfinite")]
    pub ln_z: f64,
    /// Distinct ancestors (initial replicas) left after the step.
    pub families: usize,
    /// -sum_f nu_f ln nu_f over the families' population fractions nu_f, after the step
    /// (exp of it: the effective number of families).
    #[serde(with = "nonfinite")]
    pub family_entropy: f64,
}

/// The engine's own state, for checkpoints (the chains are saved separately).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopulationState {
    pub options: PopulationOptions,
    pub seed: u64,
    /// ln w_i, shifted so the largest is 0; -inf for weight 0.
    #[serde(with = "nonfinite_vec")]
    pub log_weights: Vec<f64>,
    /// Index of each replica's ancestor among the initial replicas.
    pub ancestors: Vec<usize>,
    /// Clones made so far (the next clone gets stream CLONE_BASE + clones).
    pub clones: u64,
    /// The resampling stream.
    pub rng: ChaCha8Rng,
    #[serde(with = "nonfinite")]
    pub ln_z: f64,
    /// Records not yet taken by `take_history`.
    pub history: Vec<StepRecord>,
    /// The temperature the population is at (last step or `run_schedule` block).
    pub temperature: Option<f64>,
    /// Sweeps done by every replica.
    pub sweeps: u64,
}

pub struct Population<C: Chain + Respawn> {
    /// The replicas; after a resampling, ordered by parent index (a parent's surviving
    /// original first, then its clones).
    pub chains: Vec<C>,
    options: PopulationOptions,
    seed: u64,
    log_weights: Vec<f64>,
    ancestors: Vec<usize>,
    clones: u64,
    rng: ChaCha8Rng,
    ln_z: f64,
    history: Vec<StepRecord>,
    /// Temperature the population is at (last step or `run_schedule` block).
    temperature: Option<f64>,
    sweeps: u64,
    /// Scratch, reused by every step.
    scratch: Vec<f64>,
    /// The position each replica had at the last [`Population::take_lineage`] (identity
    /// until a resampling): a caller that keeps per-position records (the driver's move
    /// counters at the last sample) re-bases them by it. Never in a checkpoint: the
    /// driver takes it after every block, before any checkpoint.
    lineage: Vec<usize>,
}

impl<C: Chain + Respawn> Population<C> {
    /// `rng` is the resampling stream (by convention `stream(seed, 0)`); `seed` is the
    /// run's seed, from which clones' streams derive. Panics on an empty population or an
    /// `ess_fraction` outside [0, 1] (the scene validates user input before this).
    pub fn new(chains: Vec<C>, rng: ChaCha8Rng, options: PopulationOptions, seed: u64) -> Self {
        let r = chains.len();
        assert!(r > 0, "a population needs at least one replica");
        assert!(
            (0.0..=1.0).contains(&options.ess_fraction),
            "ess_fraction {} outside [0, 1]",
            options.ess_fraction
        );
        Population {
            chains,
            options,
            seed,
            log_weights: vec![0.0; r],
            ancestors: (0..r).collect(),
            clones: 0,
            rng,
            ln_z: 0.0,
            history: Vec::new(),
            temperature: None,
            sweeps: 0,
            scratch: Vec::with_capacity(r),
            lineage: (0..r).collect(),
        }
    }

    pub fn state(&self) -> PopulationState {
        PopulationState {
            options: self.options,
            seed: self.seed,
            log_weights: self.log_weights.clone(),
            ancestors: self.ancestors.clone(),
            clones: self.clones,
            rng: self.rng.clone(),
            ln_z: self.ln_z,
            history: self.history.clone(),
            temperature: self.temperature,
            sweeps: self.sweeps,
        }
    }

    /// Continues from a checkpoint; `chains` in the order they had when `st` was taken.
    pub fn from_state(chains: Vec<C>, st: PopulationState) -> Self {
        let r = chains.len();
        assert_eq!(r, st.log_weights.len(), "one weight per replica");
        assert_eq!(r, st.ancestors.len(), "one ancestor per replica");
        Population {
            chains,
            options: st.options,
            seed: st.seed,
            log_weights: st.log_weights,
            ancestors: st.ancestors,
            clones: st.clones,
            rng: st.rng,
            ln_z: st.ln_z,
            history: st.history,
            temperature: st.temperature,
            sweeps: st.sweeps,
            scratch: Vec::with_capacity(r),
            lineage: (0..r).collect(),
        }
    }

    /// Where each replica was at the previous call (replica i descends from the one at
    /// position `lineage[i]`, a clone carrying its parent's move counters), or None if
    /// no resampling moved any since.
    pub fn take_lineage(&mut self) -> Option<Vec<usize>> {
        let identity = self.lineage.iter().enumerate().all(|(i, &p)| i == p);
        let r = self.lineage.len();
        let l = std::mem::replace(&mut self.lineage, (0..r).collect());
        (!identity).then_some(l)
    }

    pub fn len(&self) -> usize {
        self.chains.len()
    }

    pub fn is_empty(&self) -> bool {
        self.chains.is_empty()
    }

    pub fn options(&self) -> PopulationOptions {
        self.options
    }

    /// One record per `step` call, in order (since the last `take_history`).
    pub fn history(&self) -> &[StepRecord] {
        &self.history
    }

    /// Moves the records out (e.g. to append them to the output file), so that the
    /// history, and the checkpointed state with it, does not grow with the run.
    pub fn take_history(&mut self) -> Vec<StepRecord> {
        std::mem::take(&mut self.history)
    }

    /// ln(Z(t) / Z(t_first)) so far.
    pub fn ln_z(&self) -> f64 {
        self.ln_z
    }

    /// ln w_i (the largest 0; -inf for weight 0).
    pub fn log_weights(&self) -> &[f64] {
        &self.log_weights
    }

    /// Normalised weights (summing to 1; all NaN if every weight is 0).
    pub fn weights(&self) -> Vec<f64> {
        let w: Vec<f64> = self.log_weights.iter().map(|&l| l.exp()).collect();
        let s: f64 = w.iter().sum();
        w.iter().map(|x| x / s).collect()
    }

    /// Each replica's ancestor among the initial replicas.
    pub fn ancestors(&self) -> &[usize] {
        &self.ancestors
    }

    /// Distinct ancestors in the population now.
    pub fn families(&self) -> usize {
        family_stats(&self.ancestors).0
    }

    /// Clones made so far.
    pub fn clones(&self) -> u64 {
        self.clones
    }

    /// Every replica `count` sweeps at temperature t, in parallel.
    pub fn run_sweeps(&mut self, count: u64, t: f64) {
        self.chains.par_iter_mut().for_each(|c| {
            for _ in 0..count {
                c.sweep(t);
            }
        });
        self.sweeps += count;
    }

    /// Sweeps done by every replica so far.
    pub fn sweeps(&self) -> u64 {
        self.sweeps
    }

    /// The temperature the population is at: that of the last `step` or the one
    /// `run_schedule` last held (None before either).
    pub fn temperature(&self) -> Option<f64> {
        self.temperature
    }

    /// Sweeps first..first+count of an annealing schedule, in blocks of `every` sweeps:
    /// block b (sweeps b*every .. (b+1)*every) runs at T_b = temperature((b+1)*every - 1),
    /// the temperature of its last sweep (so a schedule whose last sweep is at t_end ends
    /// its last block there; `Schedule::at` clamps beyond the end). Before a block whose
    /// T_b differs from the temperature the population is at, one `step` to T_b (none
    /// before the first block of the run: the population starts at T_0). The blocks do
    /// not depend on how the sweeps are split between calls, so a run done in chunks
    /// (checkpoints) is the run done at once.
    pub fn run_schedule<F: Fn(u64) -> f64>(
        &mut self,
        first: u64,
        count: u64,
        every: u64,
        temperature: F,
    ) {
        assert!(every > 0, "sweeps per temperature step must be positive");
        let end = first + count;
        let mut n = first;
        while n < end {
            let b = n / every;
            let t = temperature((b + 1) * every - 1);
            match self.temperature {
                Some(t_old) if t_old != t => {
                    self.step(t_old, t);
                }
                _ => {}
            }
            self.temperature = Some(t);
            let stop = ((b + 1) * every).min(end);
            self.run_sweeps(stop - n, t);
            n = stop;
        }
    }

    /// The temperature step t_old -> t_new: reweight, update ln Z, resample if the ESS
    /// is below `ess_fraction * R`. Temperatures must be finite and >= 0.
    pub fn step(&mut self, t_old: f64, t_new: f64) -> StepRecord {
        assert!(
            t_old.is_finite() && t_new.is_finite() && t_old >= 0.0 && t_new >= 0.0,
            "temperatures must be finite and non-negative: {t_old} -> {t_new}"
        );
        let r = self.len();
        // Non-finite energies: weight 0, before anything else.
        for (lw, c) in self.log_weights.iter_mut().zip(&self.chains) {
            if !c.energy().is_finite() {
                *lw = f64::NEG_INFINITY;
            }
        }
        let reweighted = t_old != t_new && t_old > 0.0 && t_new > 0.0;
        if reweighted {
            let dbeta = 1.0 / t_new - 1.0 / t_old;
            // Shift by the live energy that is favoured most (the minimum when cooling,
            // the maximum when heating), so that every factor is <= 1 and the weights
            // keep their precision whatever the energies' magnitude:
            //   w_i e^{-dbeta E_i} = e^{-dbeta s} w_i e^{-dbeta (E_i - s)}.
            let live = || {
                self.log_weights
                    .iter()
                    .zip(&self.chains)
                    .filter(|(&lw, _)| lw > f64::NEG_INFINITY)
                    .map(|(_, c)| c.energy())
            };
            let shift = if dbeta > 0.0 {
                live().fold(f64::INFINITY, f64::min)
            } else {
                live().fold(f64::NEG_INFINITY, f64::max)
            };
            let before = log_sum_exp(&self.log_weights);
            if shift.is_finite() {
                for (lw, c) in self.log_weights.iter_mut().zip(&self.chains) {
                    if *lw > f64::NEG_INFINITY {
                        *lw -= dbeta * (c.energy() - shift);
                    }
                }
            }
            let after = log_sum_exp(&self.log_weights);
            // Both sums are over the same replicas (those of positive weight), so this
            // is ln(sum w e^{-dbeta E} / sum w).
            self.ln_z += -dbeta * shift + (after - before);
            let max = self
                .log_weights
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            if max.is_finite() {
                self.log_weights.iter_mut().for_each(|lw| *lw -= max);
            }
        }
        let alive = self.log_weights.iter().any(|&lw| lw > f64::NEG_INFINITY);
        if !alive {
            self.ln_z = f64::NAN;
        }
        // Weights and ESS: log weights are <= 0 with the largest 0, so no overflow.
        self.scratch.clear();
        self.scratch
            .extend(self.log_weights.iter().map(|&lw| lw.exp()));
        let (sw, sw2, swe) =
            self.scratch
                .iter()
                .zip(&self.chains)
                .fold((0.0, 0.0, 0.0), |(a, b, e), (&w, c)| {
                    if w > 0.0 {
                        (a + w, b + w * w, e + w * c.energy())
                    } else {
                        (a, b, e)
                    }
                });
        let ess = if sw > 0.0 { sw * sw / sw2 } else { 0.0 };
        let mean_energy = swe / sw;
        let mut survivors = self.scratch.iter().filter(|&&w| w > 0.0).count();
        let resampled = alive && ess < self.options.ess_fraction * r as f64;
        if resampled {
            let n = copies(&self.scratch, r, self.options.resampling, &mut self.rng);
            survivors = n.iter().filter(|&&k| k > 0).count();
            self.rebuild(&n);
        }
        let (families, family_entropy) = family_stats(&self.ancestors);
        let rec = StepRecord {
            sweep: self.sweeps,
            t: t_new,
            reweighted,
            ess,
            mean_energy,
            resampled,
            survivors,
            ln_z: self.ln_z,
            families,
            family_entropy,
        };
        self.history.push(rec);
        self.temperature = Some(t_new);
        rec
    }

    /// The population with n[i] copies of replica i, ordered by i; weights reset to 1.
    fn rebuild(&mut self, n: &[usize]) {
        let r = self.len();
        let old = std::mem::take(&mut self.chains);
        let mut chains = Vec::with_capacity(r);
        let mut ancestors = Vec::with_capacity(r);
        let mut lineage = Vec::with_capacity(r);
        for (i, ((chain, &k), &a)) in old.into_iter().zip(n).zip(&self.ancestors).enumerate() {
            if k == 0 {
                continue;
            }
            lineage.extend(std::iter::repeat_n(self.lineage[i], k));
            // The original keeps its stream and comes first among its copies.
            let clones: Vec<C> = (1..k)
                .map(|j| chain.respawn(crate::rng::clone(self.seed, self.clones + j as u64 - 1)))
                .collect();
            self.clones += k as u64 - 1;
            chains.push(chain);
            chains.extend(clones);
            ancestors.extend(std::iter::repeat_n(a, k));
        }
        debug_assert_eq!(chains.len(), r);
        self.chains = chains;
        self.ancestors = ancestors;
        self.lineage = lineage;
        self.log_weights.iter_mut().for_each(|lw| *lw = 0.0);
    }
}

/// Number of copies of each replica when resampling weights `w` (>= 0, not all 0; need
/// not be normalised) to exactly `r` replicas. E[n_i] = r w_i / sum w, and n_i is
/// floor or ceil of that, for both schemes. Draws from `rng` only: one uniform for
/// `Systematic`; a shuffle of the replicas with a fractional part, then one uniform,
/// for `Nearest`.
pub fn copies(w: &[f64], r: usize, how: Resampling, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let total: f64 = w.iter().sum();
    assert!(
        total > 0.0 && total.is_finite(),
        "resampling needs a positive finite total weight"
    );
    let m: Vec<f64> = w.iter().map(|&x| r as f64 * x / total).collect();
    match how {
        Resampling::Systematic => {
            let order: Vec<usize> = (0..w.len()).collect();
            let mut n = vec![0; w.len()];
            systematic(&m, &order, r, rng.random::<f64>(), &mut n);
            n
        }
        Resampling::Nearest => {
            let mut n: Vec<usize> = m.iter().map(|&x| x.floor() as usize).collect();
            let base: usize = n.iter().sum();
            let extra = r.saturating_sub(base);
            let frac: Vec<f64> = m.iter().map(|&x| x - x.floor()).collect();
            let mut order: Vec<usize> = (0..w.len()).filter(|&i| frac[i] > 0.0).collect();
            // Fisher-Yates, from the end.
            for i in (1..order.len()).rev() {
                let j = rng.random_range(0..=i);
                order.swap(i, j);
            }
            let u = rng.random::<f64>();
            if extra > 0 {
                systematic(&frac, &order, extra, u, &mut n);
            }
            debug_assert_eq!(n.iter().sum::<usize>(), r);
            n
        }
    }
}

/// Adds to n[i] the number of the `k` pointers u + j (j = 0..k) that fall in replica i's
/// interval of the cumulative `m` taken in `order`; the cumulative sum is pinned to k at
/// the last replica of positive m, so exactly k pointers land whatever the rounding.
fn systematic(m: &[f64], order: &[usize], k: usize, u: f64, n: &mut [usize]) {
    let last = order.iter().rposition(|&i| m[i] > 0.0);
    let Some(last) = last else { return };
    let pointers_below = |c: f64| -> usize { ((c - u).ceil().max(0.0) as usize).min(k) };
    let mut c = 0.0;
    let mut below = 0;
    for (pos, &i) in order.iter().enumerate().take(last + 1) {
        c += m[i];
        let now = if pos == last { k } else { pointers_below(c) };
        n[i] += now.saturating_sub(below);
        below = below.max(now);
    }
}

/// ln sum exp(x), stable; -inf for an empty or all -inf input.
fn log_sum_exp(x: &[f64]) -> f64 {
    let max = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + x.iter().map(|&v| (v - max).exp()).sum::<f64>().ln()
}

/// (distinct ancestors, -sum nu ln nu over the family fractions nu).
fn family_stats(ancestors: &[usize]) -> (usize, f64) {
    let mut sorted = ancestors.to_vec();
    sorted.sort_unstable();
    let r = sorted.len() as f64;
    let (mut families, mut entropy) = (0, 0.0);
    for group in sorted.chunk_by(|a, b| a == b) {
        families += 1;
        let nu = group.len() as f64 / r;
        entropy -= nu * nu.ln();
    }
    (families, entropy)
}

/// JSON has no NaN or infinity: non-finite floats are written as the strings "nan",
/// "inf", "-inf" (finite ones as numbers, exactly).
mod nonfinite {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    pub(super) enum Repr {
        Num(f64),
        Str(String),
    }

    pub(super) fn to_repr(x: f64) -> Repr {
        if x.is_finite() {
            Repr::Num(x)
        } else if x.is_nan() {
            Repr::Str("nan".into())
        } else if x > 0.0 {
            Repr::Str("inf".into())
        } else {
            Repr::Str("-inf".into())
        }
    }

    pub(super) fn from_repr<E: serde::de::Error>(r: Repr) -> Result<f64, E> {
        match r {
            Repr::Num(x) => Ok(x),
            Repr::Str(s) => match s.as_str() {
                "nan" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                other => Err(E::custom(format!("not a float: {other:?}"))),
            },
        }
    }

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        to_repr(*x).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        from_repr(Repr::deserialize(d)?)
    }
}

mod nonfinite_vec {
    use super::nonfinite::{from_repr, to_repr, Repr};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        x.iter()
            .map(|&v| to_repr(v))
            .collect::<Vec<_>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<Repr>::deserialize(d)?
            .into_iter()
            .map(from_repr)
            .collect()
    }
}
