//! Bending of the dihedral between the two triangles of each edge:
//! E_b = sum over edges kappa_ij (1 - F(n_I . n_J)).
//! Seung-Nelson: F(c) = c. Critical angle: F(c) = max(c, cos theta_c), i.e. the penalty
//! saturates once the angle between the normals exceeds theta_c.

use super::material::Material;
use super::term::{for_spokes_except, Displacement, Term};
use crate::mesh::{Mesh, Vec3, MAX_DEGREE};
use crate::state::{dot, Shell, PAR_MIN_LEN};

/// The shape of the penalty as a function of c = n_I . n_J.
pub trait BendLaw: Send + Sync + Clone + 'static {
    fn penalty(&self, c: f64) -> f64;
    /// d penalty / d c.
    fn slope(&self, c: f64) -> f64;
    /// penalty(new) - penalty(old), in as few operations as the law allows.
    #[inline(always)]
    fn change(&self, new: f64, old: f64) -> f64 {
        self.penalty(new) - self.penalty(old)
    }
    /// The law with critical angle `deg`, if it has one.
    fn with_critical_angle(&self, _deg: f64) -> Option<Self> {
        None
    }
    /// Whether the penalty has a kink (the quench then minimises a smoothed version).
    const KINKED: bool = false;
    /// The penalty smoothed over a width `w` in c (w = 0: exactly `penalty`). Used only
    /// by the quench, never by the Monte Carlo moves.
    #[inline(always)]
    fn smooth_penalty(&self, c: f64, _w: f64) -> f64 {
        self.penalty(c)
    }
    /// d smooth_penalty / d c.
    #[inline(always)]
    fn smooth_slope(&self, c: f64, _w: f64) -> f64 {
        self.slope(c)
    }
    /// (smooth_penalty, smooth_slope) at once.
    #[inline(always)]
    fn smooth_penalty_slope(&self, c: f64, w: f64) -> (f64, f64) {
        (self.smooth_penalty(c, w), self.smooth_slope(c, w))
    }
}

#[derive(Debug, Clone, Copy, Default)]
pub struct SeungNelson;

impl BendLaw for SeungNelson {
    #[inline(always)]
    fn penalty(&self, c: f64) -> f64 {
        1.0 - c
    }
    #[inline(always)]
    fn slope(&self, _: f64) -> f64 {
        -1.0
    }
    #[inline(always)]
    fn change(&self, new: f64, old: f64) -> f64 {
        old - new
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Critical {
    pub cos_theta_c: f64,
}

impl Critical {
    pub fn from_degrees(theta_c_deg: f64) -> Critical {
        Critical {
            cos_theta_c: theta_c_deg.to_radians().cos(),
        }
    }
}

impl BendLaw for Critical {
    #[inline(always)]
    fn penalty(&self, c: f64) -> f64 {
        1.0 - c.max(self.cos_theta_c)
    }
    fn with_critical_angle(&self, deg: f64) -> Option<Self> {
        Some(Critical::from_degrees(deg))
    }
    #[inline(always)]
    fn slope(&self, c: f64) -> f64 {
        if c > self.cos_theta_c {
            -1.0
        } else {
            0.0
        }
    }
    const KINKED: bool = true;
    /// max(c, cos_c) replaced by cos_c + w softplus((c - cos_c) / w): above max(c, cos_c)
    /// by at most w ln 2 (at the kink), smooth, and the exact law as w -> 0.
    #[inline(always)]
    fn smooth_penalty(&self, c: f64, w: f64) -> f64 {
        if w == 0.0 {
            return self.penalty(c);
        }
        self.smooth_penalty_slope(c, w).0
    }
    #[inline(always)]
    fn smooth_slope(&self, c: f64, w: f64) -> f64 {
        self.smooth_penalty_slope(c, w).1
    }
    #[inline(always)]
    fn smooth_penalty_slope(&self, c: f64, w: f64) -> (f64, f64) {
        if w == 0.0 {
            return (self.penalty(c), self.slope(c));
        }
        let z = (c - self.cos_theta_c) / w;
        // Far from the kink (e^-40 < 5e-18, below an ulp of 1): the exact law's values,
        // without the exponential (most edges, once the width is small).
        if z.abs() > 40.0 {
            return if z > 0.0 {
                (1.0 - c, -1.0)
            } else {
                (1.0 - self.cos_theta_c, 0.0)
            };
        }
        // e^-|z| once for both: softplus(z) = max(z, 0) + ln(1 + e^-|z|) and
        // sigmoid(z) = 1 / (1 + e^-z) (or e^z / (1 + e^z) for z < 0), without overflow.
        let e = (-z.abs()).exp();
        let softplus = z.max(0.0) + e.ln_1p();
        let sigmoid = if z >= 0.0 {
            1.0 / (1.0 + e)
        } else {
            e / (1.0 + e)
        };
        (1.0 - self.cos_theta_c - w * softplus, -sigmoid)
    }
}

#[derive(Debug, Clone, Copy, Default)]
pub struct Bend<L: BendLaw>(pub L);

/// Cosine between the normals across spoke k of vertex v (star slots k-1 and k).
#[inline(always)]
fn spoke_cos(mesh: &Mesh, s: &Shell, v: usize, k: usize) -> f64 {
    let st = mesh.star(v);
    let d = st.len();
    let prev = st.start + (k + d - 1) % d;
    let cur = st.start + k;
    dot(
        &s.normals[mesh.star_triangle[prev] as usize],
        &s.normals[mesh.star_triangle[cur] as usize],
    )
}

impl<L: BendLaw> Bend<L> {
    fn total_with<M: Material>(&self, mesh: &Mesh, s: &Shell, m: &M, w: f64) -> f64 {
        mesh.edges
            .iter()
            .zip(&mesh.edge_triangles)
            .map(|(&[a, b], &[ti, tj])| {
                let c = dot(&s.normals[ti as usize], &s.normals[tj as usize]);
                m.kappa_edge(s.types[a as usize], s.types[b as usize]) * self.0.smooth_penalty(c, w)
            })
            .sum()
    }

    /// Adds the gradient of the energy smoothed over `w` and returns that energy.
    fn gradient_with<M: Material>(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        dn: &mut [Vec3],
        w: f64,
    ) -> f64 {
        // dE/dn for every triangle normal, then through n = m/|m| to the corners.
        dn.iter_mut().for_each(|g| *g = Vec3::zeros());
        let mut energy = 0.0;
        for (&[a, b], &[ti, tj]) in mesh.edges.iter().zip(&mesh.edge_triangles) {
            let (ni, nj) = (s.normals[ti as usize], s.normals[tj as usize]);
            let kappa = m.kappa_edge(s.types[a as usize], s.types[b as usize]);
            let (penalty, slope) = self.0.smooth_penalty_slope(ni.dot(&nj), w);
            energy += kappa * penalty;
            let k = kappa * slope;
            dn[ti as usize] += nj * k;
            dn[tj as usize] += ni * k;
        }
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|i| i as usize);
            let (xa, xb, xc) = (s.x[a], s.x[b], s.x[c]);
            let area2 = (xb - xa).cross(&(xc - xa)).norm();
            let n = s.normals[t];
            let h = (dn[t] - n * n.dot(&dn[t])) / area2;
            grad[a] += (xb - xc).cross(&h);
            grad[b] += (xc - xa).cross(&h);
            grad[c] += (xa - xb).cross(&h);
        }
        energy
    }
}

impl<L: BendLaw> Bend<L> {
    /// `gradient_with` on the pool, the same to the bit: per edge its energy and slope,
    /// per triangle dE/dn from its edges in increasing order (as the sequential scatter
    /// adds them) and h = P(n) dE/dn / |m|, per vertex its triangles in increasing
    /// order; the energy summed in edge order. `scratch` has E + T entries.
    fn gradient_with_par<M: Material>(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) -> f64 {
        use rayon::prelude::*;
        let inc = mesh.incidence();
        let (ne, nt) = (mesh.edges.len(), mesh.triangles.len());
        let (per_edge, rest) = scratch.split_at_mut(ne);
        let h = &mut rest[..nt];
        mesh.edges
            .par_iter()
            .zip(&mesh.edge_triangles)
            .zip(per_edge.par_iter_mut())
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((&[a, b], &[ti, tj]), out)| {
                let (ni, nj) = (s.normals[ti as usize], s.normals[tj as usize]);
                let kappa = m.kappa_edge(s.types[a as usize], s.types[b as usize]);
                let (penalty, slope) = self.0.smooth_penalty_slope(ni.dot(&nj), w);
                out.x = kappa * penalty;
                out.y = kappa * slope;
            });
        let per_edge = &*per_edge;
        h.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(t, h)| {
                let mut dn = Vec3::zeros();
                for &code in &inc.triangle_edges[t] {
                    let e = (code >> 1) as usize;
                    let [ti, tj] = mesh.edge_triangles[e];
                    let k = per_edge[e].y;
                    // Triangle ti gets n_j k, triangle tj gets n_i k.
                    let other = if code & 1 == 0 { tj } else { ti };
                    dn += s.normals[other as usize] * k;
                }
                let [a, b, c] = mesh.triangles[t].map(|i| i as usize);
                let (xa, xb, xc) = (s.x[a], s.x[b], s.x[c]);
                let area2 = (xb - xa).cross(&(xc - xa)).norm();
                let n = s.normals[t];
                *h = (dn - n * n.dot(&dn)) / area2;
            });
        let h = &*h;
        grad.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(v, g)| {
                for &code in inc.triangles_of(v) {
                    let t = (code >> 2) as usize;
                    let [a, b, c] = mesh.triangles[t].map(|i| i as usize);
                    let (xa, xb, xc) = (s.x[a], s.x[b], s.x[c]);
                    *g += match code & 3 {
                        0 => (xb - xc).cross(&h[t]),
                        1 => (xc - xa).cross(&h[t]),
                        _ => (xa - xb).cross(&h[t]),
                    };
                }
            });
        let mut energy = 0.0;
        for e in per_edge {
            energy += e.x;
        }
        energy
    }
}

impl<M: Material, L: BendLaw> Term<M> for Bend<L> {
    const NAME: &'static str = "bend";
    const KINKED: bool = L::KINKED;

    fn total(&self, mesh: &Mesh, s: &Shell, m: &M) -> f64 {
        self.total_with(mesh, s, m, 0.0)
    }

    fn total_smoothed(&self, mesh: &Mesh, s: &Shell, m: &M, w: f64) -> f64 {
        self.total_with(mesh, s, m, w)
    }

    fn add_gradient_smoothed(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) {
        self.gradient_with(mesh, s, m, grad, scratch, w);
    }

    fn add_energy_gradient_smoothed(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) -> f64 {
        self.gradient_with(mesh, s, m, grad, scratch, w)
    }

    fn add_energy_gradient_par(
        &self,
        mesh: &Mesh,
        s: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) -> f64 {
        self.gradient_with_par(mesh, s, m, grad, scratch, w)
    }

    #[inline(always)]
    fn delta_move(&self, mesh: &Mesh, s: &Shell, m: &M, mv: &Displacement) -> f64 {
        let st = mesh.star(mv.v);
        let ring = &mesh.star_ring[st.clone()];
        let tri = &mesh.star_triangle[st.clone()];
        let outer = &mesh.star_outer_triangle[st];
        let d = ring.len();
        assert!(d <= MAX_DEGREE && tri.len() == d && outer.len() == d);
        let law = &self.0;
        // Types are read only when they matter (a bounds-checked load is not free).
        let ty = |i: usize| if M::TYPED { s.types[i] } else { 0 };
        let tv = ty(mv.v);
        let mut de = 0.0;
        let mut old_prev = s.normals[tri[d - 1] as usize];
        let mut new_prev = mv.normals[d - 1];
        let mut t_k = ty(ring[0] as usize);
        for k in 0..d {
            let next = if k + 1 == d { 0 } else { k + 1 };
            let t_next = ty(ring[next] as usize);
            let old_k = s.normals[tri[k] as usize];
            let new_k = mv.normals[k];
            // Spoke (v, n_k): between star triangles k-1 and k.
            let spoke = law.change(dot(&new_prev, &new_k), dot(&old_prev, &old_k));
            // Rim (n_k, n_k+1): between star triangle k and the one beyond.
            let n_out = s.normals[outer[k] as usize];
            let rim = law.change(dot(&new_k, &n_out), dot(&old_k, &n_out));
            de += m.kappa_edge(tv, t_k) * spoke + m.kappa_edge(t_k, t_next) * rim;
            old_prev = old_k;
            new_prev = new_k;
            t_k = t_next;
        }
        de
    }

    fn delta_swap(&self, mesh: &Mesh, s: &Shell, m: &M, i: usize, j: usize) -> f64 {
        let (ti, tj) = (s.types[i], s.types[j]);
        let mut de = 0.0;
        for (v, from, to, other) in [(i, ti, tj, j), (j, tj, ti, i)] {
            for_spokes_except(mesh, v, other, |k, n| {
                let tn = s.types[n];
                let dk = m.kappa_edge(to, tn) - m.kappa_edge(from, tn);
                de += dk * self.0.penalty(spoke_cos(mesh, s, v, k));
            });
        }
        de
    }

    fn with_parameter(&self, p: super::term::Parameter, value: f64) -> Option<Self> {
        match p {
            super::term::Parameter::CriticalAngleDeg => self.0.with_critical_angle(value).map(Bend),
            super::term::Parameter::LineTension => None,
        }
    }
    fn add_gradient(&self, mesh: &Mesh, s: &Shell, m: &M, grad: &mut [Vec3], dn: &mut [Vec3]) {
        self.gradient_with(mesh, s, m, grad, dn, 0.0);
    }
}
