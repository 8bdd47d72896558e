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
//! temperatures and against deliberately wrong exchange rules) and the swap acceptance of
//! every pair against the value computed from the exact distributions
//! (`boltzmann_sampling`); identical histories on 1 and 3 rayon threads (`determinism`);
//! and hand-computed bookkeeping (permutation, acceptance, round trips, up-flow) on a
//! scripted case (`scripted_bookkeeping`). Here: the model, which tests/physics/
//! population_exact also anneals.

use std::sync::OnceLock;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use vesica::rng::stream;
use vesica::sampler::Chain;

mod boltzmann_sampling;
mod determinism;
mod exchange_rules;
mod scripted_bookkeeping;
pub(super) mod statistics;

/// Highest energy level (barrier top and both outer walls).
pub(crate) const TOP: u32 = 20;
/// Metropolis moves per sweep.
const MOVES: usize = 16;
/// Largest jump of one move, in sites.
const JUMP: usize = 3;
/// Slots, and the geometric ladder's ends.
const R: usize = 6;
pub(crate) const T_COLD: f64 = 1.0;
pub(crate) const T_HOT: f64 = 12.0;

/// U(x) for every site: left well 0, 4, 8, 12, 16; barrier 20, 20; right well a staircase
/// 19 .. 3 (three sites per level), bottom 2 (three sites), staircase 3 .. 20.
fn potential() -> Vec<u32> {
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
pub(crate) const LEFT: usize = 5;

/// U(x) of every site, computed once.
pub(crate) fn u_static() -> &'static [u32] {
    static U: OnceLock<Vec<u32>> = OnceLock::new();
    U.get_or_init(potential)
}

#[derive(Clone)]
pub(crate) struct Walker {
    pub(crate) x: usize,
    pub(crate) u: &'static [u32],
    pub(crate) rng: ChaCha8Rng,
}

impl Walker {
    pub(crate) fn new(seed: u64, replica: usize) -> Walker {
        // All start at the bottom of the left well: the right well has to be found.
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
            // At T = 0 only moves that do not raise the energy, and no draw for them.
            if de <= 0.0 || (t > 0.0 && self.rng.random::<f64>() < (-de / t).exp()) {
                self.x = y;
            }
        }
    }
}

fn geometric_ladder() -> Vec<f64> {
    (0..R)
        .map(|k| T_COLD * (T_HOT / T_COLD).powf(k as f64 / (R - 1) as f64))
        .collect()
}

/// Exact Boltzmann distribution of the energy at temperature t, indexed by level.
pub(crate) fn boltzmann(u: &[u32], t: f64) -> Vec<f64> {
    let mut p = vec![0.0; TOP as usize + 1];
    for &e in u {
        p[e as usize] += (-f64::from(e) / t).exp();
    }
    let z: f64 = p.iter().sum();
    p.iter().map(|w| w / z).collect()
}
