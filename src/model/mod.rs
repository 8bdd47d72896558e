//! The energy model: one file per term, assembled by `Model` from what a scene names.
//!
//! `Model<M, B, L, P>` is generic over the material and the bending, line-tension and
//! pressure terms; `Absent` fills an unused slot and costs nothing. The run driver picks
//! the monomorphisation once, from the scene (see `crate::spec::with_model`).

pub mod bend;
pub mod line_tension;
pub mod material;
pub mod pressure;
pub mod stretch;
pub mod term;

use std::ops::{Add, AddAssign, Sub};
use std::sync::Arc;

pub use bend::{Bend, BendLaw, Critical, SeungNelson};
pub use line_tension::LineTension;
pub use material::{Material, Typed, Uniform};
pub use pressure::Pressure;
pub use stretch::Stretch;
pub use term::{Absent, Displacement, Parameter, Term};

use crate::mesh::{Mesh, Vec3, MAX_DEGREE};
use crate::state::{unit_normal, Shell};

/// Energy split by term. Absent terms stay exactly zero.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Energies {
    pub stretch: f64,
    pub bend: f64,
    pub line_tension: f64,
    pub pressure: f64,
}

/// Output names of the terms, in the order of `Energies::values`.
pub const TERM_NAMES: [&str; 4] = ["stretch", "bend", "line_tension", "pressure"];

/// Vertices from which an energy-gradient evaluation (the quench's, HMC's) runs on the
/// rayon pool (`Model::energy_gradient_smoothed_par`). Measured for the quench on 2 idle
/// cores (lab/performance.md): at N = 6 042 no gain (the sequential two-loop recursion
/// and line search are as long as the gradient), at N = 36 002 1.35-1.6x in wall time;
/// the threshold sits between.
pub const PAR_MIN_VERTICES: usize = 20_000;

impl Energies {
    #[inline(always)]
    pub fn total(&self) -> f64 {
        self.stretch + self.bend + self.line_tension + self.pressure
    }
    pub fn values(&self) -> [f64; 4] {
        [self.stretch, self.bend, self.line_tension, self.pressure]
    }
    pub fn from_values(v: [f64; 4]) -> Energies {
        Energies {
            stretch: v[0],
            bend: v[1],
            line_tension: v[2],
            pressure: v[3],
        }
    }
}

impl Add for Energies {
    type Output = Energies;
    #[inline(always)]
    fn add(self, o: Energies) -> Energies {
        Energies {
            stretch: self.stretch + o.stretch,
            bend: self.bend + o.bend,
            line_tension: self.line_tension + o.line_tension,
            pressure: self.pressure + o.pressure,
        }
    }
}

impl AddAssign for Energies {
    #[inline(always)]
    fn add_assign(&mut self, o: Energies) {
        *self = *self + o;
    }
}

impl Sub for Energies {
    type Output = Energies;
    fn sub(self, o: Energies) -> Energies {
        Energies::from_values(std::array::from_fn(|k| self.values()[k] - o.values()[k]))
    }
}

#[derive(Debug, Clone)]
pub struct Model<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    pub mesh: Arc<Mesh>,
    pub material: M,
    pub bend: B,
    pub line_tension: L,
    pub pressure: P,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Model<M, B, L, P> {
    pub fn new(mesh: Arc<Mesh>, material: M, bend: B, line_tension: L, pressure: P) -> Self {
        Model {
            mesh,
            material,
            bend,
            line_tension,
            pressure,
        }
    }

    /// The same model with parameter `p` set to `value` (None if no term has `p`).
    pub fn with_parameter(&self, p: Parameter, value: f64) -> Option<Self> {
        let mut m = self.clone();
        if let Some(b) = self.bend.with_parameter(p, value) {
            m.bend = b;
            return Some(m);
        }
        if let Some(l) = self.line_tension.with_parameter(p, value) {
            m.line_tension = l;
            return Some(m);
        }
        None
    }

    /// Names of the terms present, in output order.
    pub fn term_names(&self) -> Vec<&'static str> {
        let mut v = vec![<Stretch as Term<M>>::NAME];
        for (present, name) in [
            (B::PRESENT, B::NAME),
            (L::PRESENT, L::NAME),
            (P::PRESENT, P::NAME),
        ] {
            if present {
                v.push(name);
            }
        }
        v
    }

    pub fn energies(&self, s: &Shell) -> Energies {
        let (mesh, m) = (&*self.mesh, &self.material);
        Energies {
            stretch: Stretch.total(mesh, s, m),
            bend: self.bend.total(mesh, s, m),
            line_tension: self.line_tension.total(mesh, s, m),
            pressure: self.pressure.total(mesh, s, m),
        }
    }

    /// Fills `mv` with the move of vertex v to `new` (its new star normals) and returns
    /// the energy change. `mv` is caller-owned scratch, reused from move to move.
    #[inline(always)]
    pub fn propose(&self, s: &Shell, v: usize, new: Vec3, mv: &mut Displacement) -> Energies {
        let mesh = &*self.mesh;
        let st = mesh.star(v);
        let ring = &mesh.star_ring[st.clone()];
        let rot = &mesh.star_rotation[st];
        let d = ring.len();
        // One check up front lets the compiler drop the per-slot bounds checks.
        assert!(d <= MAX_DEGREE && rot.len() == d);
        mv.v = v;
        mv.new = new;
        for k in 0..d {
            let a = &s.x[ring[k] as usize];
            let b = &s.x[ring[if k + 1 == d { 0 } else { k + 1 }] as usize];
            // The stored order of triangle (v, a, b) is one of its rotations.
            mv.normals[k] = match rot[k] {
                0 => unit_normal(&new, a, b),
                1 => unit_normal(b, &new, a),
                _ => unit_normal(a, b, &new),
            };
        }
        let m = &self.material;
        Energies {
            stretch: Stretch.delta_move(mesh, s, m, mv),
            bend: self.bend.delta_move(mesh, s, m, mv),
            line_tension: if L::POSITIONAL {
                self.line_tension.delta_move(mesh, s, m, mv)
            } else {
                0.0
            },
            pressure: if P::POSITIONAL {
                self.pressure.delta_move(mesh, s, m, mv)
            } else {
                0.0
            },
        }
    }

    #[inline(always)]
    pub fn apply(&self, s: &mut Shell, mv: &Displacement) {
        let st = self.mesh.star(mv.v);
        s.x[mv.v] = mv.new;
        for (k, &t) in self.mesh.star_triangle[st].iter().enumerate() {
            s.normals[t as usize] = mv.normals[k];
        }
    }

    /// Energy change if vertices i and j exchanged their types.
    #[inline(always)]
    pub fn swap_delta(&self, s: &Shell, i: usize, j: usize) -> Energies {
        let (mesh, m) = (&*self.mesh, &self.material);
        Energies {
            stretch: Stretch.delta_swap(mesh, s, m, i, j),
            bend: if B::TYPE_DEPENDENT {
                self.bend.delta_swap(mesh, s, m, i, j)
            } else {
                0.0
            },
            line_tension: if L::TYPE_DEPENDENT {
                self.line_tension.delta_swap(mesh, s, m, i, j)
            } else {
                0.0
            },
            pressure: if P::TYPE_DEPENDENT {
                self.pressure.delta_swap(mesh, s, m, i, j)
            } else {
                0.0
            },
        }
    }

    /// Where a non-finite energy comes from: the term and a vertex it involves (None
    /// when every contribution is finite). Used to stop a run with a diagnostic.
    pub fn diagnose_non_finite(&self, s: &Shell) -> Option<(&'static str, usize)> {
        let mesh = &*self.mesh;
        if let Some(v) = s.x.iter().position(|x| !x.iter().all(|c| c.is_finite())) {
            return Some(("positions", v));
        }
        for &[a, b] in &mesh.edges {
            let (a, b) = (a as usize, b as usize);
            let l = crate::state::distance(&s.x[a], &s.x[b]);
            if !(0.5 * self.material.eps_edge(s.types[a], s.types[b]) * (l - 1.0) * (l - 1.0))
                .is_finite()
            {
                return Some(("stretch", a));
            }
        }
        if B::PRESENT {
            for (t, tri) in mesh.triangles.iter().enumerate() {
                if !s.normals[t].iter().all(|c| c.is_finite()) {
                    return Some((B::NAME, tri[0] as usize));
                }
            }
        }
        let e = self.energies(s);
        for (k, v) in e.values().iter().enumerate() {
            if !v.is_finite() {
                return Some((TERM_NAMES[k], 0));
            }
        }
        None
    }

    /// dE/dx of every position-dependent term; `scratch` needs one entry per triangle.
    pub fn gradient(&self, s: &Shell, grad: &mut [Vec3], scratch: &mut Vec<Vec3>) {
        self.gradient_smoothed(s, 0.0, grad, scratch)
    }

    /// Whether some term has kinks (critical-angle bending).
    pub fn kinked(&self) -> bool {
        B::KINKED || L::KINKED || P::KINKED
    }

    /// The energies with every kinked term smoothed over width `w` (w = 0: `energies`).
    pub fn energies_smoothed(&self, s: &Shell, w: f64) -> Energies {
        let (mesh, m) = (&*self.mesh, &self.material);
        Energies {
            stretch: Stretch.total(mesh, s, m),
            bend: self.bend.total_smoothed(mesh, s, m, w),
            line_tension: self.line_tension.total_smoothed(mesh, s, m, w),
            pressure: self.pressure.total_smoothed(mesh, s, m, w),
        }
    }

    /// `energies_smoothed(s, w)` and its gradient into `grad` in one pass where the terms
    /// allow (the quench's evaluation); `scratch` needs one entry per triangle.
    pub fn energy_gradient_smoothed(
        &self,
        s: &Shell,
        w: f64,
        grad: &mut [Vec3],
        scratch: &mut Vec<Vec3>,
    ) -> Energies {
        self.energy_gradient_with(s, w, grad, scratch, false)
    }

    /// `energy_gradient_smoothed` with its passes on the rayon pool: the same energies
    /// and gradient to the bit on any number of threads (each vertex, triangle and edge
    /// adds its contributions in the order of the sequential scatter; the sums run in
    /// the sequential order). `scratch` is resized to 2 E entries.
    pub fn energy_gradient_smoothed_par(
        &self,
        s: &Shell,
        w: f64,
        grad: &mut [Vec3],
        scratch: &mut Vec<Vec3>,
    ) -> Energies {
        self.energy_gradient_with(s, w, grad, scratch, true)
    }

    fn energy_gradient_with(
        &self,
        s: &Shell,
        w: f64,
        grad: &mut [Vec3],
        scratch: &mut Vec<Vec3>,
        par: bool,
    ) -> Energies {
        use rayon::prelude::*;
        let (mesh, m) = (&*self.mesh, &self.material);
        // One term's energy and its gradient added into `grad`, on the pool or not.
        fn add<M: Material, T: Term<M>>(
            t: &T,
            (mesh, s, m, w, par): (&Mesh, &Shell, &M, f64, bool),
            grad: &mut [Vec3],
            scratch: &mut [Vec3],
        ) -> f64 {
            if !T::POSITIONAL {
                t.total_smoothed(mesh, s, m, w)
            } else if par {
                t.add_energy_gradient_par(mesh, s, m, grad, scratch, w)
            } else {
                t.add_energy_gradient_smoothed(mesh, s, m, grad, scratch, w)
            }
        }
        if par {
            scratch.resize(2 * mesh.edges.len(), Vec3::zeros());
            grad.par_iter_mut().for_each(|g| *g = Vec3::zeros());
        } else {
            scratch.resize(mesh.triangles.len(), Vec3::zeros());
            grad.iter_mut().for_each(|g| *g = Vec3::zeros());
        }
        let c = (mesh, s, m, w, par);
        Energies {
            stretch: add(&Stretch, c, grad, scratch),
            bend: add(&self.bend, c, grad, scratch),
            line_tension: add(&self.line_tension, c, grad, scratch),
            pressure: add(&self.pressure, c, grad, scratch),
        }
    }

    /// The gradient of `energies_smoothed(s, w)`; `scratch` needs one entry per triangle.
    pub fn gradient_smoothed(&self, s: &Shell, w: f64, grad: &mut [Vec3], scratch: &mut Vec<Vec3>) {
        let (mesh, m) = (&*self.mesh, &self.material);
        scratch.resize(mesh.triangles.len(), Vec3::zeros());
        grad.iter_mut().for_each(|g| *g = Vec3::zeros());
        Stretch.add_gradient(mesh, s, m, grad, scratch);
        self.bend
            .add_gradient_smoothed(mesh, s, m, grad, scratch, w);
        if L::POSITIONAL {
            self.line_tension
                .add_gradient_smoothed(mesh, s, m, grad, scratch, w);
        }
        if P::POSITIONAL {
            self.pressure
                .add_gradient_smoothed(mesh, s, m, grad, scratch, w);
        }
    }
}
