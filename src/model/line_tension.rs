//! Line tension: E_lt = Gamma x (number of edges joining vertices of unlike types).
//! This convention (Gamma per unlike edge, no length factor) is written into the output
//! file as the root attribute `line_tension_convention`.

use super::material::Material;
use super::term::{for_spokes_except, Displacement, Term};
use crate::mesh::{Mesh, Vec3};
use crate::state::Shell;

pub const CONVENTION: &str = "Gamma per edge joining unlike types";

#[derive(Debug, Clone, Copy)]
pub struct LineTension {
    pub gamma: f64,
}

impl<M: Material> Term<M> for LineTension {
    const NAME: &'static str = "line_tension";
    const POSITIONAL: bool = false;

    fn total(&self, mesh: &Mesh, s: &Shell, _: &M) -> f64 {
        let unlike = mesh
            .edges
            .iter()
            .filter(|&&[a, b]| s.types[a as usize] != s.types[b as usize])
            .count();
        self.gamma * unlike as f64
    }

    #[inline(always)]
    fn delta_move(&self, _: &Mesh, _: &Shell, _: &M, _: &Displacement) -> f64 {
        0.0
    }

    fn delta_swap(&self, mesh: &Mesh, s: &Shell, _: &M, i: usize, j: usize) -> f64 {
        let (ti, tj) = (s.types[i], s.types[j]);
        let mut change = 0i32;
        for (v, from, to, other) in [(i, ti, tj, j), (j, tj, ti, i)] {
            for_spokes_except(mesh, v, other, |_, n| {
                let tn = s.types[n];
                change += (to != tn) as i32 - (from != tn) as i32;
            });
        }
        self.gamma * change as f64
    }

    fn add_gradient(&self, _: &Mesh, _: &Shell, _: &M, _: &mut [Vec3], _: &mut [Vec3]) {}
    fn with_parameter(&self, p: super::term::Parameter, value: f64) -> Option<Self> {
        (p == super::term::Parameter::LineTension).then_some(LineTension { gamma: value })
    }
}
