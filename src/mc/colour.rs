//! The colour order's sweep: one chain on many threads, the same Markov chain on any
//! number of them.
//!
//! Displacements. The mesh's distance-2 colouring (`mesh::colour`) splits the vertices
//! into classes whose members are three or more edges apart. A displacement of v
//! changes only springs and dihedrals among v, its ring and the ring's far vertices,
//! and reads only their positions, cached normals and types, so two vertices of one
//! class share no energy term and neither reads what the other writes: moving a whole
//! class at once is the same as moving its vertices one after another, in any order.
//! A sweep visits the classes in a fixed order (colour 0 first), each vertex once.
//!
//! Type swaps. After the displacements come `rounds` rounds of `candidates` vertex
//! pairs (i, j), each drawn uniformly among all pairs, types not looked at. A candidate
//! is kept when no lower-numbered candidate of its round has a vertex in the closed
//! ring of i or of j (one pass marks each vertex with the lowest candidate touching it,
//! a second reads the marks). Kept pairs are then at least two edges apart from each
//! other: a swap of (i, j) changes only the spokes of i and j and reads only their
//! stars and the types of their rings, so the kept pairs' swaps are independent
//! Metropolis updates, done at once. Which pairs are kept depends on the draws and the
//! mesh only, never on the state, so the phase is a state-independent mixture of
//! products of reversible updates: it leaves the Boltzmann distribution invariant.
//! Pairs of like types are the identity and are not counted as attempts. Pairs are
//! drawn from the whole shell, so compositions of any region can change (pairs kept
//! inside one colour class would freeze each class's type counts).
//!
//! Randomness. Each sweep takes two words from the chain's ChaCha stream (which is
//! seeded by the run seed and the chain index, and is what a checkpoint stores) as a
//! Philox key; every other number of the sweep is Philox of (vertex or candidate,
//! round, purpose) under that key. So each move's draws are fixed before any thread
//! starts. Energy changes and counters are summed per fixed chunk of a class (or of a
//! round's candidates), and the chunk sums in chunk order: the running energy is the
//! same to the last bit on any number of threads.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::{metropolis_with, VesicleChain};
use crate::mesh::{Mesh, Vec3};
use crate::model::{Displacement, Energies, Material, Model, Term};
use crate::rng::philox::{below, philox4x64, unit};
use crate::state::Shell;

/// Vertices (or candidate pairs) per chunk: the unit of parallel work and of the
/// fixed-order reduction. Fixed, so that the sums do not depend on the thread count.
pub const CHUNK: usize = 16;

/// Candidate pairs per swap round, as a fraction of N: 1/16 keeps about half of them
/// (each kept pair blocks ~14 vertices for the later ones).
const CANDIDATES_PER_VERTEX: usize = 16;
/// At most this many swap rounds per sweep (each is one synchronisation).
pub const MAX_ROUNDS: usize = 64;

/// A candidate pair of vertices.
type Pair = (u32, u32);

const TAG_MOVE: u64 = 1;
const TAG_SWAP: u64 = 2;

/// What one chunk of a phase adds to the chain: energy change and counters.
#[derive(Debug, Clone, Copy, Default)]
struct ChunkSum {
    de: Energies,
    tried: u64,
    accepted: u64,
}

/// The colour order's buffers, sized once for the chain's mesh (a sweep allocates
/// nothing).
pub(super) struct ColourScratch {
    sums: Vec<ChunkSum>,
    /// Candidate pairs of the current round.
    pairs: Vec<(u32, u32)>,
    /// Per vertex: (round epoch << 32) | (u32::MAX - lowest candidate touching it).
    /// Values of earlier rounds are smaller, so the array is never cleared.
    owner: Vec<AtomicU64>,
    epoch: u64,
    /// Swap rounds per sweep and candidates per round.
    pub rounds: usize,
    pub candidates: usize,
}

impl Clone for ColourScratch {
    /// A fresh scratch of the same sizes (the marks carry nothing between rounds).
    fn clone(&self) -> Self {
        ColourScratch {
            sums: self.sums.clone(),
            pairs: self.pairs.clone(),
            owner: (0..self.owner.len()).map(|_| AtomicU64::new(0)).collect(),
            epoch: 0,
            rounds: self.rounds,
            candidates: self.candidates,
        }
    }
}

impl ColourScratch {
    /// Buffers for a mesh and the type counts of the chain (conserved by every move):
    /// enough rounds that about N unlike candidates are drawn per sweep, at most
    /// `MAX_ROUNDS`; no swap rounds when there is nothing to swap.
    pub fn new(mesh: &Mesh, types: &[u8], swaps: bool) -> ColourScratch {
        let n = mesh.n_vertices();
        let col = mesh.colouring();
        let biggest = (0..col.n_colours())
            .map(|c| col.class(c).len())
            .max()
            .unwrap_or(0);
        let candidates = n.div_ceil(CANDIDATES_PER_VERTEX).max(1);
        let rounds = if swaps && n >= 2 {
            let unlike = unlike_fraction(types);
            ((n as f64 / (candidates as f64 * unlike)).ceil() as usize).clamp(1, MAX_ROUNDS)
        } else {
            0
        };
        let sums = biggest.div_ceil(CHUNK).max(candidates.div_ceil(CHUNK));
        ColourScratch {
            sums: vec![ChunkSum::default(); sums],
            pairs: vec![(0, 0); if rounds > 0 { candidates } else { 0 }],
            owner: (0..if rounds > 0 { n } else { 0 })
                .map(|_| AtomicU64::new(0))
                .collect(),
            epoch: 0,
            rounds,
            candidates,
        }
    }

    pub fn heap_bytes(&self) -> usize {
        self.sums.capacity() * std::mem::size_of::<ChunkSum>()
            + self.pairs.capacity() * 8
            + self.owner.capacity() * 8
    }
}

/// Probability that a uniformly drawn pair of distinct vertices has unlike types.
fn unlike_fraction(types: &[u8]) -> f64 {
    let n = types.len() as f64;
    let mut count = [0u64; 256];
    for &t in types {
        count[t as usize] += 1;
    }
    let like: f64 = count.iter().map(|&c| c as f64 * (c as f64 - 1.0)).sum();
    1.0 - like / (n * (n - 1.0))
}

/// The shell as raw parts, for the phases' concurrent moves. Each task writes only the
/// positions and normals of its own vertices' stars (or the types of its own pair), and
/// no task reads what another writes (see the module notes): disjoint accesses, so no
/// data race.
#[derive(Clone, Copy)]
struct SharedShell {
    shell: *const Shell,
    x: *mut Vec3,
    normals: *mut Vec3,
    types: *mut u8,
}

// SAFETY: the pointers are used only inside one phase, while the chain is borrowed
// mutably by the sweep, and every element is accessed by one task at most when it is
// written (the colouring and the pair selection guarantee it).
unsafe impl Send for SharedShell {}
unsafe impl Sync for SharedShell {}

impl SharedShell {
    fn new(s: &mut Shell) -> SharedShell {
        SharedShell {
            x: s.x.as_mut_ptr(),
            normals: s.normals.as_mut_ptr(),
            types: s.types.as_mut_ptr(),
            shell: s as *const Shell,
        }
    }

    /// Read access to the shell (only to the elements no other task writes).
    #[inline(always)]
    unsafe fn get(&self) -> &Shell {
        &*self.shell
    }
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> VesicleChain<M, B, L, P> {
    /// One sweep of the colour order at temperature t (see the module notes).
    #[inline(never)]
    pub(super) fn colour_sweep(&mut self, t: f64) {
        use rand::RngCore;
        let key = [self.rng.next_u64(), self.rng.next_u64()];
        let model = &*self.model;
        let colouring = model.mesh.colouring();
        let scratch = self
            .colour
            .as_mut()
            .expect("colour scratch set with the order");
        let shared = SharedShell::new(&mut self.shell);
        let step = self.step;
        let parallel = self.parallel;
        for c in 0..colouring.n_colours() {
            let class = colouring.class(c);
            let sums = &mut scratch.sums[..class.len().div_ceil(CHUNK)];
            let work = |(vs, out): (&[u32], &mut ChunkSum)| {
                *out = move_chunk(model, shared, vs, key, step, t);
            };
            if parallel {
                class
                    .par_chunks(CHUNK)
                    .zip(sums.par_iter_mut())
                    .for_each(work);
            } else {
                class.chunks(CHUNK).zip(sums.iter_mut()).for_each(work);
            }
            for s in sums.iter() {
                self.energy += s.de;
                self.stats.displacement.tried += s.tried;
                self.stats.displacement.accepted += s.accepted;
            }
        }
        let n = self.shell.x.len() as u64;
        for round in 0..scratch.rounds {
            scratch.epoch += 1;
            let base = scratch.epoch << 32;
            let owner = &scratch.owner[..];
            let mark = |(k, pairs): (usize, &mut [(u32, u32)])| {
                for (m, p) in pairs.iter_mut().enumerate() {
                    let cand = (k * CHUNK + m) as u64;
                    let w = philox4x64([cand, round as u64, TAG_SWAP, 0], key);
                    let i = below(w[0], n);
                    let mut j = below(w[1], n - 1);
                    j += (j >= i) as u64;
                    *p = (i as u32, j as u32);
                    let mine = base | (u32::MAX as u64 - cand);
                    for v in [i as usize, j as usize] {
                        if parallel {
                            owner[v].fetch_max(mine, Ordering::Relaxed);
                        } else if owner[v].load(Ordering::Relaxed) < mine {
                            // The same maximum without a locked instruction.
                            owner[v].store(mine, Ordering::Relaxed);
                        }
                    }
                }
            };
            let n_sums = scratch.candidates.div_ceil(CHUNK);
            let (pairs, sums) = (&mut scratch.pairs[..], &mut scratch.sums[..n_sums]);
            if parallel {
                pairs.par_chunks_mut(CHUNK).enumerate().for_each(mark);
            } else {
                pairs.chunks_mut(CHUNK).enumerate().for_each(mark);
            }
            let swap = |(k, (pairs, out)): (usize, (&[Pair], &mut ChunkSum))| {
                *out = swap_chunk(model, shared, owner, pairs, k * CHUNK, base, round, key, t);
            };
            if parallel {
                pairs
                    .par_chunks(CHUNK)
                    .zip(sums.par_iter_mut())
                    .enumerate()
                    .for_each(swap);
            } else {
                pairs
                    .chunks(CHUNK)
                    .zip(sums.iter_mut())
                    .enumerate()
                    .for_each(swap);
            }
            for s in sums.iter() {
                self.energy += s.de;
                self.stats.swap.tried += s.tried;
                self.stats.swap.accepted += s.accepted;
            }
        }
    }
}

/// Displacement attempts of the vertices `vs` (one colour class's chunk), in order.
#[inline(always)]
fn move_chunk<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shared: SharedShell,
    vs: &[u32],
    key: [u64; 2],
    step: f64,
    t: f64,
) -> ChunkSum {
    let mut sum = ChunkSum::default();
    let mut mv = Displacement::default();
    let mesh = &*model.mesh;
    for &v in vs {
        let v = v as usize;
        let w = philox4x64([v as u64, 0, TAG_MOVE, 0], key);
        let d = Vec3::new(
            step * (2.0 * unit(w[0]) - 1.0),
            step * (2.0 * unit(w[1]) - 1.0),
            step * (2.0 * unit(w[2]) - 1.0),
        );
        // SAFETY: v's move reads positions and normals within two edges of v and writes
        // v's position and its star's normals; no other vertex of this class is within
        // two edges of v, so nothing read here is written by another task.
        let shell = unsafe { shared.get() };
        let de = model.propose(shell, v, shell.x[v] + d, &mut mv);
        sum.tried += 1;
        if metropolis_with(de.total(), t, unit(w[3])) {
            unsafe {
                *shared.x.add(v) = mv.new;
                for (k, &tri) in mesh.star_triangle[mesh.star(v)].iter().enumerate() {
                    *shared.normals.add(tri as usize) = mv.normals[k];
                }
            }
            sum.de += de;
            sum.accepted += 1;
        }
    }
    sum
}

/// The kept candidates among `pairs` (candidates first, first + 1, ...) swapped by
/// Metropolis.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn swap_chunk<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shared: SharedShell,
    owner: &[AtomicU64],
    pairs: &[(u32, u32)],
    first: usize,
    base: u64,
    round: usize,
    key: [u64; 2],
    t: f64,
) -> ChunkSum {
    let mut sum = ChunkSum::default();
    let mesh = &*model.mesh;
    let blocked = |v: u32, mine: u64| {
        owner[v as usize].load(Ordering::Relaxed) > mine
            || mesh
                .ring(v as usize)
                .iter()
                .any(|&u| owner[u as usize].load(Ordering::Relaxed) > mine)
    };
    for (m, &(i, j)) in pairs.iter().enumerate() {
        let cand = (first + m) as u64;
        let mine = base | (u32::MAX as u64 - cand);
        // A lower candidate of this round has a vertex in the closed ring of i or j.
        if blocked(i, mine) || blocked(j, mine) {
            continue;
        }
        let (i, j) = (i as usize, j as usize);
        // SAFETY: kept pairs are two or more edges apart, so the types this swap reads
        // (of i, j and their rings) are written by no other task, and the positions and
        // normals are not written in this phase.
        let shell = unsafe { shared.get() };
        if shell.types[i] == shell.types[j] {
            continue;
        }
        let de = model.swap_delta(shell, i, j);
        sum.tried += 1;
        let w = philox4x64([cand, round as u64, TAG_SWAP, 1], key);
        if metropolis_with(de.total(), t, unit(w[0])) {
            unsafe {
                let (a, b) = (*shared.types.add(i), *shared.types.add(j));
                *shared.types.add(i) = b;
                *shared.types.add(j) = a;
            }
            sum.de += de;
            sum.accepted += 1;
        }
    }
    sum
}
