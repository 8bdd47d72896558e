//! Every random number of a run, by what it is for. A run's seed feeds ChaCha8 streams
//! (`stream`), numbered so that no two uses share one:
//!
//! | stream | used by |
//! |---|---|
//! | 0 ([`EXCHANGE`]) | tempering's exchanges, population annealing's resampling |
//! | r + 1 ([`replica`]) | replica r's moves, swaps and HMC momenta |
//! | 2^32 + k ([`clone`]) | the k-th clone population annealing makes in the run |
//!
//! The colour order draws a Philox key from its chain's stream once per sweep and
//! addresses every other number of the sweep by (vertex or candidate, round, purpose)
//! under that key (`philox`), so the numbers do not depend on which thread draws them.
//! A checkpoint stores each stream's position, so a resumed run continues every stream.
pub mod philox;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The exchange (tempering) and resampling (population annealing) stream.
pub const EXCHANGE: u64 = 0;
/// The first stream of population annealing's clones (far above any replica's).
pub const CLONE_BASE: u64 = 1 << 32;

/// Stream `k` of the run seeded by `seed`: ChaCha8 seeded from `seed`, stream `k`.
pub fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

/// Replica `r`'s own stream.
pub fn replica(seed: u64, r: usize) -> ChaCha8Rng {
    stream(seed, r as u64 + 1)
}

/// The stream of the `k`-th clone (k = 0, 1, ...) population annealing makes in a run.
pub fn clone(seed: u64, k: u64) -> ChaCha8Rng {
    stream(seed, CLONE_BASE + k)
}
