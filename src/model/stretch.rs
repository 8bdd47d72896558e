//! Stretching: E_s = 1/2 sum over edges eps_ij (l_ij - l0)^2, l0 = 1.

use super::material::Material;
use super::term::{for_spokes_except, Displacement, Term};
use crate::mesh::{Mesh, Vec3};
use crate::state::{distance, Shell, PAR_MIN_LEN};

#[derive(Debug, Clone, Copy, Default)]
pub struct Stretch;

#[inline(always)]
fn spring(eps: f64, l: f64) -> f64 {
    let d = l - 1.0;
    0.5 * eps * d * d
}

impl<M: Material> Term<M> for Stretch {
    const NAME: &'static str = "stretch";

    fn total(&self, mesh: &Mesh, s: &Shell, m: &M) -> f64 {
        mesh.edges
            .iter()
            .map(|&[a, b]| {
                let (a, b) = (a as usize, b as usize);
                spring(
                    m.eps_edge(s.types[a], s.types[b]),
                    distance(&s.x[a], &s.x[b]),
                )
            })
            .sum()
    }

    #[inline(always)]
    fn delta_move(&self, mesh: &Mesh, s: &Shell, m: &M, mv: &Displacement) -> f64 {
        let old = s.x[mv.v];
        let ty = |i: usize| if M::TYPED { s.types[i] } else { 0 };
        let tv = ty(mv.v);
        let mut de = 0.0;
        for &n in &mesh.star_ring[mesh.star(mv.v)] {
            let xn = s.x[n as usize];
            let eps = m.eps_edge(tv, ty(n as usize));
            // 1/2 eps ((l'-1)^2 - (l-1)^2), factored: one product fewer per spring.
            let (ln, lo) = (distance(&mv.new, &xn), distance(&old, &xn));
            de += 0.5 * eps * (ln - lo) * (ln + lo - 2.0);
        }
        de
    }

    fn delta_swap(&self, mesh: &Mesh, s: &Shell, m: &M, i: usize, j: usize) -> f64 {
        let (ti, tj) = (s.types[i], s.types[j]);
        let mut de = 0.0;
        for (v, from, to, other) in [(i, ti, tj, j), (j, tj, ti, i)] {
            for_spokes_except(mesh, v, other, |_, n| {
                let tn = s.types[n];
                let d = distance(&s.x[v], &s.x[n]) - 1.0;
                de += 0.5 * (m.eps_edge(to, tn) - m.eps_edge(from, tn)) * d * d;
            });
        }
        de
    }

    fn add_energy_gradient_smoothed(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        _: &mut [Vec3],
        _: f64,
    ) -> f64 {
        let mut e = 0.0;
        for &[a, b] in &mesh.edges {
            let (a, b) = (a as usize, b as usize);
            let r = s.x[a] - s.x[b];
            let l = r.norm();
            let eps = m.eps_edge(s.types[a], s.types[b]);
            e += spring(eps, l);
            let f = eps * (l - 1.0) / l;
            grad[a] += r * f;
            grad[b] -= r * f;
        }
        e
    }

    /// Per edge on the pool (force r f and spring energy), then per vertex its edges in
    /// increasing order, as the sequential scatter adds them; the energy summed in edge
    /// order.
    fn add_energy_gradient_par(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        _: f64,
    ) -> f64 {
        use rayon::prelude::*;
        let inc = mesh.incidence();
        let ne = mesh.edges.len();
        let (force, energy) = scratch[..2 * ne].split_at_mut(ne);
        mesh.edges
            .par_iter()
            .zip(force.par_iter_mut().zip(energy.par_iter_mut()))
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(&[a, b], (f, en))| {
                let (a, b) = (a as usize, b as usize);
                let r = s.x[a] - s.x[b];
                let l = r.norm();
                let eps = m.eps_edge(s.types[a], s.types[b]);
                en.x = spring(eps, l);
                *f = r * (eps * (l - 1.0) / l);
            });
        let force = &*force;
        grad.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(v, g)| {
                for &code in inc.edges_of(v) {
                    let f = force[(code >> 1) as usize];
                    if code & 1 == 0 {
                        *g += f;
                    } else {
                        *g -= f;
                    }
                }
            });
        let mut e = 0.0;
        for en in energy.iter() {
            e += en.x;
        }
        e
    }

    fn add_gradient(&self, mesh: &Mesh, s: &Shell, m: &M, grad: &mut [Vec3], scratch: &mut [Vec3]) {
        // The same pass as the quench's (the energy it also sums is one spring per edge).
        self.add_energy_gradient_smoothed(mesh, s, m, grad, scratch, 0.0);
    }
}
