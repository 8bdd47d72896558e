//! What every energy term provides. Terms are generic parameters of `Model`, so the
//! inner loop is monomorphised: an absent term (`Absent`) compiles to nothing.

use super::material::Material;
use crate::mesh::{Mesh, Vec3, MAX_DEGREE};
use crate::state::Shell;

/// A proposed displacement of vertex `v` to `new`, with the new unit normals of the
/// triangles of its star (slot k = triangle (v, n_k, n_k+1)), computed once per move.
#[derive(Debug, Clone)]
pub struct Displacement {
    pub v: usize,
    pub new: Vec3,
    pub normals: [Vec3; MAX_DEGREE],
}

/// A scene value a parameter ladder can vary from slot to slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parameter {
    /// Gamma of the line tension.
    LineTension,
    /// The critical angle of critical-angle bending, in degrees.
    CriticalAngleDeg,
}

pub trait Term<M: Material>: Send + Sync + Clone + 'static {
    /// Name used in the output file (`/final/energy/<NAME>`).
    const NAME: &'static str;
    /// False only for `Absent`.
    const PRESENT: bool = true;
    /// Whether the term depends on positions (else moves and gradients skip it).
    const POSITIONAL: bool = true;
    /// Whether the term depends on types (else swaps skip it).
    const TYPE_DEPENDENT: bool = true;

    fn total(&self, mesh: &Mesh, shell: &Shell, m: &M) -> f64;
    fn delta_move(&self, mesh: &Mesh, shell: &Shell, m: &M, mv: &Displacement) -> f64;
    /// Change when vertices i and j (of different types) exchange their types.
    fn delta_swap(&self, mesh: &Mesh, shell: &Shell, m: &M, i: usize, j: usize) -> f64;
    /// Adds dE/dx to `grad`; `scratch` has one entry per triangle.
    fn add_gradient(
        &self,
        mesh: &Mesh,
        shell: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
    );
    /// Whether the term has kinks (critical-angle saturation): the quench then minimises
    /// it smoothed (`total_smoothed`, `add_gradient_smoothed`) with the width shrinking.
    const KINKED: bool = false;
    /// The term smoothed over width `w` (w = 0, and every smooth term: `total`).
    fn total_smoothed(&self, mesh: &Mesh, shell: &Shell, m: &M, _w: f64) -> f64 {
        self.total(mesh, shell, m)
    }
    /// The gradient of `total_smoothed`.
    fn add_gradient_smoothed(
        &self,
        mesh: &Mesh,
        shell: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        _w: f64,
    ) {
        self.add_gradient(mesh, shell, m, grad, scratch)
    }
    /// `total_smoothed` and `add_gradient_smoothed` at once (one pass where the term can).
    fn add_energy_gradient_smoothed(
        &self,
        mesh: &Mesh,
        shell: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) -> f64 {
        self.add_gradient_smoothed(mesh, shell, m, grad, scratch, w);
        self.total_smoothed(mesh, shell, m, w)
    }
    /// `add_energy_gradient_smoothed` with the work on the rayon pool where the term
    /// can, the same energy and gradient to the bit (the default: the sequential pass).
    /// `scratch` has `2 E` entries (E = edges).
    fn add_energy_gradient_par(
        &self,
        mesh: &Mesh,
        shell: &Shell,
        m: &M,
        grad: &mut [Vec3],
        scratch: &mut [Vec3],
        w: f64,
    ) -> f64 {
        self.add_energy_gradient_smoothed(mesh, shell, m, grad, scratch, w)
    }
    /// This term with `p` set to `value`, if the term has that parameter.
    fn with_parameter(&self, _p: Parameter, _value: f64) -> Option<Self> {
        None
    }
}

impl Default for Displacement {
    fn default() -> Self {
        Displacement {
            v: 0,
            new: Vec3::zeros(),
            normals: [Vec3::zeros(); MAX_DEGREE],
        }
    }
}

/// The term a scene did not ask for: zero, at no cost.
#[derive(Debug, Clone, Copy, Default)]
pub struct Absent;

impl<M: Material> Term<M> for Absent {
    const NAME: &'static str = "absent";
    const PRESENT: bool = false;
    const POSITIONAL: bool = false;
    const TYPE_DEPENDENT: bool = false;
    #[inline(always)]
    fn total(&self, _: &Mesh, _: &Shell, _: &M) -> f64 {
        0.0
    }
    #[inline(always)]
    fn delta_move(&self, _: &Mesh, _: &Shell, _: &M, _: &Displacement) -> f64 {
        0.0
    }
    #[inline(always)]
    fn delta_swap(&self, _: &Mesh, _: &Shell, _: &M, _: usize, _: usize) -> f64 {
        0.0
    }
    fn add_gradient(&self, _: &Mesh, _: &Shell, _: &M, _: &mut [Vec3], _: &mut [Vec3]) {}
}

/// Calls `f(k, neighbour)` for each spoke of vertex `i` except the one to `skip`
/// (the partner of a swap, whose edge keeps the same pair of types).
#[inline(always)]
pub fn for_spokes_except(mesh: &Mesh, i: usize, skip: usize, mut f: impl FnMut(usize, usize)) {
    let s = mesh.star(i);
    for (k, &n) in mesh.star_ring[s].iter().enumerate() {
        if n as usize != skip {
            f(k, n as usize);
        }
    }
}
