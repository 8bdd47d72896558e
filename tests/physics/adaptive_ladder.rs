//! The adaptive ladder on chains with an exactly known energy distribution: each "sweep"
//! draws an independent energy from N(mu(T), sigma(T)^2) with a heat-capacity peak, so
//! a geometric ladder has uneven pair acceptances and the burn-in adaptation must even
//! them out while keeping the ends.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vesica::sampler::{Chain, Tempering};

// A thermodynamically consistent model: heat capacity C(T) = C0 + A exp(-(T-1)^2 / 2w^2)
// (a peak at T = 1, like a buckling onset), mean energy mu = integral of C, and energy
// fluctuations sigma^2 = T^2 C(T).
const C0: f64 = 20.0;
const A: f64 = 600.0;
const W: f64 = 0.1;

fn heat_capacity(t: f64) -> f64 {
    C0 + A * (-(t - 1.0).powi(2) / (2.0 * W * W)).exp()
}

/// Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7): enough for a test model.
fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let p = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    s * (1.0 - p * (-x * x).exp())
}

fn mu(t: f64) -> f64 {
    C0 * t + A * W * (std::f64::consts::PI / 2.0).sqrt() * erf((t - 1.0) / (W * 2f64.sqrt()))
}

fn sigma(t: f64) -> f64 {
    t * heat_capacity(t).sqrt()
}

struct Gaussian {
    e: f64,
    rng: ChaCha8Rng,
}

impl Chain for Gaussian {
    fn energy(&self) -> f64 {
        self.e
    }
    fn sweep(&mut self, t: f64) {
        // Box-Muller: an exact draw from the slot's distribution.
        let (u1, u2): (f64, f64) = (self.rng.random::<f64>().max(1e-300), self.rng.random());
        let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        self.e = mu(t) + sigma(t) * z;
    }
}

fn run(adapt: bool) -> (Vec<f64>, Vec<f64>) {
    let r = 8;
    let (lo, hi) = (0.5f64, 2.0f64);
    let ladder: Vec<f64> = (0..r)
        .map(|i| lo * (hi / lo).powf(i as f64 / (r - 1) as f64))
        .collect();
    let chains = (0..r)
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(42);
            rng.set_stream(k as u64 + 1);
            Gaussian { e: 0.0, rng }
        })
        .collect();
    let mut e = Tempering::new(chains, ladder, ChaCha8Rng::seed_from_u64(7));
    let burnin = 40_000u64;
    for n in 0..burnin + 40_000 {
        let l = e.ladder.clone();
        e.run_sweeps(n, 1, |s, _| l[s]);
        let l = e.ladder.clone();
        e.exchange(&l);
        if adapt && n < burnin {
            e.adapt_ladder();
        }
        if n + 1 == burnin {
            e.reset_stats();
        }
    }
    assert_eq!(e.ladder[0], lo);
    assert_eq!(e.ladder[r - 1], hi);
    assert!(
        e.ladder.windows(2).all(|w| w[0] < w[1]),
        "ladder stays ordered: {:?}",
        e.ladder
    );
    (e.stats.acceptance(), e.ladder.clone())
}

#[test]
fn adaptation_evens_out_pair_acceptance() {
    let spread = |a: &[f64]| {
        a.iter().cloned().fold(f64::MIN, f64::max) - a.iter().cloned().fold(f64::MAX, f64::min)
    };
    let (geo, _) = run(false);
    let (ada, ladder) = run(true);
    println!("geometric: {geo:.3?} spread {:.3}", spread(&geo));
    println!(
        "adaptive:  {ada:.3?} spread {:.3}  ladder {ladder:.4?}",
        spread(&ada)
    );
    assert!(
        spread(&geo) > 0.15,
        "the test model must make a geometric ladder uneven"
    );
    assert!(
        spread(&ada) < 0.06,
        "adapted acceptances should be within 0.06 of each other"
    );
    // The temperatures crowd around the heat-capacity peak at T = 1.
    let gaps = ladder
        .windows(2)
        .map(|w| (w[1] / w[0]).ln())
        .collect::<Vec<_>>();
    let k = ladder.iter().position(|&t| t >= 1.0).unwrap();
    assert!(
        gaps[k - 1] < gaps[0] && gaps[k - 1] < gaps[gaps.len() - 1],
        "gaps {gaps:.3?}"
    );
}
