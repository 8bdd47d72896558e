//! Sweep orders: which vertex each of a sweep's N displacement attempts moves.
//!
//! - `Random` (the default): each attempt draws a vertex uniformly, as every run did
//!   before the choice existed. Each attempt is a Metropolis update with a symmetric,
//!   state-independent proposal, so it satisfies detailed balance on its own.
//! - `Sequential`: the vertices in storage order, each once per sweep. A fixed visiting
//!   order composes updates that each leave the Boltzmann distribution invariant, so the
//!   sweep does too (it is stationary, though not reversible as a whole).
//! - `Blocked`: the vertices cut into blocks of `BLOCK` consecutive indices; a sweep
//!   visits the blocks in a fresh random order and the vertices of a block in a fresh
//!   random order, each vertex once. The choices are drawn from the chain's stream
//!   independently of the configuration, so each update again leaves the distribution
//!   invariant.
//! - `Colour`: the classes of the mesh's distance-2 colouring one after another, the
//!   vertices of a class moved at once on the rayon pool, then parallel rounds of type
//!   swaps; every draw counter-based, so the chain is the same on any thread count
//!   (`mc::colour`).
//!
//! Storage order is the mesh builder's: face by face of the icosahedron, row by row of
//! the lattice, so consecutive indices are neighbours and a vertex's ring lies within
//! about one lattice row. A sequential sweep therefore streams through memory, and a
//! block (a strip of about `BLOCK / (p + q)` rows) fits in the first-level caches.
//!
//! Each sweep restarts the permutations from the identity before shuffling them, so the
//! order keeps no state between sweeps beyond the RNG stream: a checkpoint taken between
//! sweeps continues bit for bit.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Vertices per block of the blocked order: with ~155 bytes of positions, normals, star
/// and types per vertex, a block and the lattice rows on either side of it fit in L2.
/// (Measured side by side at N = 1e5 and 4e5: 1024 as fast, 4096 10-15% slower.)
pub const BLOCK: usize = 256;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepOrder {
    #[default]
    Random,
    Sequential,
    Blocked,
    /// Colour by colour of the mesh's distance-2 colouring, each class moved in
    /// parallel (`mc::colour`).
    #[serde(alias = "color")]
    Colour,
}

impl SweepOrder {
    pub const ALL: [SweepOrder; 4] = [
        SweepOrder::Random,
        SweepOrder::Sequential,
        SweepOrder::Blocked,
        SweepOrder::Colour,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SweepOrder::Random => "random",
            SweepOrder::Sequential => "sequential",
            SweepOrder::Blocked => "blocked",
            SweepOrder::Colour => "colour",
        }
    }

    pub fn is_random(&self) -> bool {
        *self == SweepOrder::Random
    }
}

/// Scratch of the blocked order (empty for the others).
#[derive(Debug, Clone, Default)]
pub(super) struct Visits {
    /// Block indices, shuffled at the start of each sweep.
    pub blocks: Vec<u32>,
    /// The vertices of the current block, shuffled when the block starts.
    pub inner: Vec<u32>,
    /// Vertices per block.
    pub block: usize,
}

impl Visits {
    pub fn new(order: SweepOrder, n: usize) -> Visits {
        match order {
            SweepOrder::Blocked => {
                let block = BLOCK;
                Visits {
                    blocks: (0..n.div_ceil(block) as u32).collect(),
                    inner: Vec::with_capacity(block),
                    block,
                }
            }
            _ => Visits::default(),
        }
    }

    /// Sets `blocks` to a uniformly random permutation of 0..n_blocks.
    #[inline]
    pub fn shuffle_blocks(&mut self, rng: &mut ChaCha8Rng) {
        for (k, b) in self.blocks.iter_mut().enumerate() {
            *b = k as u32;
        }
        shuffle(&mut self.blocks, rng);
    }

    /// Sets `inner` to a uniformly random permutation of the vertices of block `b`
    /// (of a mesh of n vertices).
    #[inline]
    pub fn shuffle_block(&mut self, b: usize, n: usize, rng: &mut ChaCha8Rng) {
        let start = b * self.block;
        let end = (start + self.block).min(n);
        self.inner.clear();
        self.inner.extend(start as u32..end as u32);
        shuffle(&mut self.inner, rng);
    }
}

/// Fisher-Yates: every permutation equally likely.
#[inline]
fn shuffle(v: &mut [u32], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i as u32) as usize;
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn blocked_visits_cover_every_vertex_once_per_sweep() {
        let n = 3 * BLOCK + 17;
        let mut v = Visits::new(SweepOrder::Blocked, n);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(v.blocks.len(), 4);
        for _ in 0..3 {
            v.shuffle_blocks(&mut rng);
            let mut seen = vec![0u32; n];
            for k in 0..v.blocks.len() {
                let b = v.blocks[k] as usize;
                v.shuffle_block(b, n, &mut rng);
                assert!(v.inner.iter().all(|&i| i as usize / v.block == b));
                for &i in &v.inner {
                    seen[i as usize] += 1;
                }
            }
            assert!(seen.iter().all(|&c| c == 1));
        }
    }

    #[test]
    fn shuffles_are_uniform() {
        // All 24 permutations of 4 items, each about 1/24 of the time.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut count = std::collections::HashMap::new();
        let trials = 48_000;
        for _ in 0..trials {
            let mut p = [0u32, 1, 2, 3];
            shuffle(&mut p, &mut rng);
            *count.entry(p).or_insert(0u32) += 1;
        }
        assert_eq!(count.len(), 24);
        let expect = trials as f64 / 24.0;
        let chi2: f64 = count
            .values()
            .map(|&c| (c as f64 - expect).powi(2) / expect)
            .sum();
        // 23 degrees of freedom: P(chi2 > 49.7) = 0.001.
        assert!(chi2 < 49.7, "chi2 = {chi2}");
    }
}
