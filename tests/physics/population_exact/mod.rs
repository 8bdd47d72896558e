//! The population-annealing engine against exact answers.
//!
//! The model is the lattice walker of tests/physics/tempering_exact: one particle on 115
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
//!    annealed walkers (never resampled, unweighted) fail both. (1 and 2:
//!    `against_enumeration`.)
//! 3. `copies`: exactly R, E[n_i] = R w_i / sum w (by repeated draws), n_i is floor or
//!    ceil of that; the schemes differ in their joint law (`resampling_copies`).
//! 4. Scripted bookkeeping: weights, ESS, ln Z, resampling order, clone streams,
//!    families, the T = 0, dbeta = 0 and NaN cases, no overflow at huge energies
//!    (`scripted_bookkeeping`).
//! 5. Identical runs on 1 and 3 rayon threads; state()/from_state() (through JSON)
//!    mid-run continues bit for bit; `run_schedule` steps once per block, ends at t_end,
//!    and gives the same run whatever the chunking (`determinism_and_checkpoints`).
//! 6. A vesicle chain's clone (`Respawn for VesicleChain`) copies the whole chain and
//!    continues on the stream it is given (`vesicle_clone`).
//!
//! Here: the walker's clones, and the exact answers the tests compare with.

use rand_chacha::ChaCha8Rng;
use vesica::sampler::{PopulationOptions, Resampling, Respawn};

use crate::tempering_exact::{u_static, Walker, LEFT};

mod against_enumeration;
mod determinism_and_checkpoints;
mod resampling_copies;
mod scripted_bookkeeping;
mod vesicle_clone;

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

fn left_exact(t: f64) -> f64 {
    let u = u_static();
    let b = |e: &u32| (-f64::from(*e) / t).exp();
    u[..LEFT].iter().map(b).sum::<f64>() / u.iter().map(b).sum::<f64>()
}

fn opts(ess_fraction: f64, resampling: Resampling) -> PopulationOptions {
    PopulationOptions {
        ess_fraction,
        resampling,
    }
}
