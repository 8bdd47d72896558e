//! The random order's lookahead on large meshes: the next moves' vertices read from a
//! copy of the chain's stream and their data asked of the memory system ahead of time.
//! Timings only: the chain's own draws, and so its trajectory, are unchanged
//! (lab/performance.md, "The random order's lookahead prefetch").

use rand::RngCore;

use super::VesicleChain;
use crate::mesh::prefetch;
use crate::model::{Material, Term};

/// Smallest mesh on which the random order prefetches the next moves' vertices (chains
/// without type swaps only): below it the shell's data stays in or near the core's L2
/// and the lookahead costs more than it saves (lab/performance.md has the figures).
pub const LOOKAHEAD_MIN_VERTICES: usize = 32_000;

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> VesicleChain<M, B, L, P> {
    /// Random order on a large mesh (no type swaps): asks the memory system for the
    /// data of the next two moves while this one computes, so that their cache misses
    /// overlap this move's arithmetic instead of stalling it one after another.
    ///
    /// The vertices of the next moves are read from a copy of the stream: after this
    /// move's box, the stream holds this move's Metropolis uniform (2 words, drawn only
    /// when dE > 0), then the next vertex (1 word), its box (6 words), its uniform, and
    /// so on. Each combination of uniforms drawn or not gives a candidate; a vertex draw
    /// is (word * n) >> 32, as `random_range` computes it (barring its rare second
    /// word). Only the copy is advanced: the chain's own draws, and so its trajectory,
    /// are exactly those without the lookahead; a wrong guess costs a wasted prefetch.
    ///
    /// For the next move (one move of lead) the star was asked for during the previous
    /// move, so it is read here to ask for the ring's positions and the star's and rim's
    /// normals; for the move after, only the star and the position are asked for.
    #[inline(always)]
    pub(super) fn prefetch_next(&self, n: usize) {
        let (next, after) = self.lookahead_candidates(n);
        let mesh = &*self.model.mesh;
        let (x, normals) = (&self.shell.x, &self.shell.normals);
        for v in next {
            for i in mesh.star(v) {
                prefetch(&x[mesh.star_ring[i] as usize]);
                prefetch(&normals[mesh.star_triangle[i] as usize]);
                prefetch(&normals[mesh.star_outer_triangle[i] as usize]);
            }
        }
        for v in after {
            mesh.prefetch_star(v);
            prefetch(&x[v]);
        }
    }

    /// The candidates for the vertex of the next move (2) and of the move after it (3),
    /// read from a copy of the stream as it stands after this move's box (see
    /// `prefetch_next`).
    #[inline(always)]
    pub(super) fn lookahead_candidates(&self, n: usize) -> ([usize; 2], [usize; 3]) {
        let mut peek = self.rng.clone();
        let mut w = [0u32; 12];
        for x in &mut w {
            *x = peek.next_u32();
        }
        let vertex = |o: usize| ((w[o] as u64 * n as u64) >> 32) as usize;
        ([vertex(0), vertex(2)], [vertex(7), vertex(9), vertex(11)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use crate::model::Model;
    use crate::model::{Absent, Bend, LineTension, SeungNelson, Typed, Uniform};
    use crate::rng::stream;
    use crate::state::Shell;
    use rand::Rng;
    use std::sync::Arc;

    /// Runs `moves` random-order moves and counts how often the vertex actually drawn
    /// next, and the one after, was among the lookahead's candidates.
    fn hit_rates<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        chain: &mut VesicleChain<M, B, L, P>,
        moves: usize,
        t: f64,
    ) -> (f64, f64) {
        let n = chain.shell.x.len();
        let (mut hits_next, mut hits_after) = (0, 0);
        // The candidates for the move after next, made one and two moves ago.
        let mut pending: [Option<[usize; 3]>; 2] = [None, None];
        for _ in 0..moves {
            let v = chain.rng.random_range(0..n as u32) as usize;
            if let Some(after) = pending[1] {
                hits_after += usize::from(after.contains(&v));
            }
            let d = chain.draw_box();
            let (next, after) = chain.lookahead_candidates(n);
            pending = [Some(after), pending[0]];
            chain.attempt(v, d, t);
            let actual = chain.rng.clone().random_range(0..n as u32) as usize;
            hits_next += usize::from(next.contains(&actual));
        }
        (
            hits_next as f64 / moves as f64,
            hits_after as f64 / (moves - 2) as f64,
        )
    }

    #[test]
    fn the_lookahead_predicts_the_next_vertices() {
        let mesh = Arc::new(Mesh::icosadeltahedron(6, 0));
        let n = mesh.n_vertices();
        let one = Arc::new(Model::new(
            mesh.clone(),
            Uniform::new(2.0, 0.3),
            Bend(SeungNelson),
            Absent,
            Absent,
        ));
        let shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
        let mut c = VesicleChain::new(one, shell, 1, stream(3, 1), 0.05);
        let (next, after) = hit_rates(&mut c, 20_000, 1e-3);
        assert!(next > 0.999 && after > 0.999, "{next} {after}");
        assert!(c.stats.displacement.accepted > 1000 && c.stats.displacement.accepted < 19_000);
    }

    #[test]
    fn the_lookahead_is_off_with_type_swaps_and_for_small_meshes() {
        let mesh = Arc::new(Mesh::icosadeltahedron(6, 0));
        let n = mesh.n_vertices();
        let model = Arc::new(Model::new(
            mesh.clone(),
            Typed::new(&[(2.0, 0.3), (2.0, 0.1)]),
            Bend(SeungNelson),
            LineTension { gamma: 1e-3 },
            Absent,
        ));
        let types: Vec<u8> = (0..n).map(|v| u8::from(v % 7 == 0)).collect();
        let shell = Shell::new(&mesh, mesh.positions.clone(), types);
        let mut c = VesicleChain::new(model.clone(), shell.clone(), 2, stream(4, 1), 0.05);
        assert!(!c.lookahead, "small mesh");
        c.set_lookahead(true);
        assert!(!c.lookahead, "swaps");
        let all_hard = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
        let mut c = VesicleChain::new(model, all_hard, 2, stream(4, 1), 0.05);
        c.set_lookahead(true);
        assert!(c.lookahead, "two types declared, one present: no swaps");
    }
}
