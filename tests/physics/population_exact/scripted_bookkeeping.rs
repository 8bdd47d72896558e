//! Scripted bookkeeping on chains whose energies the test sets: weights, ESS, ln Z,
//! resampling order and clone streams, families, the T = 0, dbeta = 0 and NaN cases,
//! and no overflow at huge energies.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::opts;
use vesica::rng::stream;
use vesica::sampler::{Chain, Population, PopulationState, Resampling, Respawn, CLONE_BASE};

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
