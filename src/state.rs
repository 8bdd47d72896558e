//! The mutable configuration of one shell: positions, vertex types and the cached unit
//! normal of every triangle (the cache that makes a move O(degree)).

use crate::mesh::{Mesh, Vec3};

/// Elements (triangles, edges, vertices) per task of a parallel pass over the mesh: a
/// few microseconds of work, so that a task costs more than handing it to a thread.
pub const PAR_MIN_LEN: usize = 512;

/// The working form of a configuration, for the move loop (the normals cached); what a
/// file or checkpoint stores is `format::reader::Configuration` or `mc::ChainState`, from
/// which a `Shell` is rebuilt bit for bit by `Shell::new`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shell {
    pub x: Vec<Vec3>,
    pub types: Vec<u8>,
    pub normals: Vec<Vec3>,
}

/// Unit normal of the triangle (a, b, c), counter-clockwise = outward. Always evaluated
/// in the triangle's stored vertex order, so that a cached normal and a fresh
/// recomputation agree to the last bit.
#[inline(always)]
pub fn unit_normal(a: &Vec3, b: &Vec3, c: &Vec3) -> Vec3 {
    // Written out by component: this is the innermost arithmetic of every move.
    let (ux, uy, uz) = (b.x - a.x, b.y - a.y, b.z - a.z);
    let (vx, vy, vz) = (c.x - a.x, c.y - a.y, c.z - a.z);
    let (mx, my, mz) = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx);
    let inv = 1.0 / (mx * mx + my * my + mz * mz).sqrt();
    Vec3::new(mx * inv, my * inv, mz * inv)
}

/// a . b by component (the same bits as nalgebra's dot, without its generic loop).
#[inline(always)]
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// |a - b| by component.
#[inline(always)]
pub fn distance(a: &Vec3, b: &Vec3) -> f64 {
    let (x, y, z) = (a.x - b.x, a.y - b.y, a.z - b.z);
    (x * x + y * y + z * z).sqrt()
}

impl Shell {
    pub fn new(mesh: &Mesh, x: Vec<Vec3>, types: Vec<u8>) -> Shell {
        assert_eq!(x.len(), mesh.n_vertices());
        assert_eq!(types.len(), mesh.n_vertices());
        let mut s = Shell {
            x,
            types,
            normals: vec![Vec3::zeros(); mesh.triangles.len()],
        };
        s.refresh_normals(mesh);
        s
    }

    pub fn refresh_normals(&mut self, mesh: &Mesh) {
        let x = &self.x;
        for (n, t) in self.normals.iter_mut().zip(&mesh.triangles) {
            *n = unit_normal(&x[t[0] as usize], &x[t[1] as usize], &x[t[2] as usize]);
        }
    }

    /// `refresh_normals` on the rayon pool: the same normals, bit for bit.
    pub fn refresh_normals_par(&mut self, mesh: &Mesh) {
        use rayon::prelude::*;
        let x = &self.x;
        self.normals
            .par_iter_mut()
            .zip(&mesh.triangles)
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(n, t)| {
                *n = unit_normal(&x[t[0] as usize], &x[t[1] as usize], &x[t[2] as usize]);
            });
    }

    #[inline(always)]
    pub fn triangle_normal(&self, t: &[u32; 3]) -> Vec3 {
        unit_normal(
            &self.x[t[0] as usize],
            &self.x[t[1] as usize],
            &self.x[t[2] as usize],
        )
    }

    /// Bytes the shell holds on the heap (positions, types, cached normals).
    pub fn heap_bytes(&self) -> usize {
        self.x.capacity() * std::mem::size_of::<Vec3>()
            + self.types.capacity()
            + self.normals.capacity() * std::mem::size_of::<Vec3>()
    }

    /// Largest deviation of a cached normal from a fresh computation (0 when in sync).
    pub fn normal_cache_error(&self, mesh: &Mesh) -> f64 {
        self.normals
            .iter()
            .zip(&mesh.triangles)
            .map(|(n, t)| (n - self.triangle_normal(t)).norm())
            .fold(0.0, f64::max)
    }

    /// Enclosed volume: a sum of signed tetrahedra on the origin.
    pub fn volume(&self, mesh: &Mesh) -> f64 {
        mesh.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    &self.x[t[0] as usize],
                    &self.x[t[1] as usize],
                    &self.x[t[2] as usize],
                );
                a.dot(&b.cross(c))
            })
            .sum::<f64>()
            / 6.0
    }

    pub fn area(&self, mesh: &Mesh) -> f64 {
        mesh.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    &self.x[t[0] as usize],
                    &self.x[t[1] as usize],
                    &self.x[t[2] as usize],
                );
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum()
    }
}
