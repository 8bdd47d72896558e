//! The immutable topology of a closed triangulated shell, built once per run.
//!
//! Per-vertex "stars" are stored as compressed rows (offsets + flat arrays): for vertex
//! v with ring n_0 .. n_{d-1} (counter-clockwise seen from outside), slot k holds the
//! neighbour n_k, the triangle (v, n_k, n_{k+1}), the triangle across the rim edge
//! (n_k, n_{k+1}) and the edge (v, n_k). A displacement move reads nothing else.

pub mod colour;
pub mod icosadeltahedron;

use std::collections::HashMap;
use std::sync::OnceLock;

pub use colour::Colouring;

pub type Vec3 = nalgebra::Vector3<f64>;

/// Largest vertex degree a mesh may have (icosadeltahedra have 5 and 6); moves keep
/// per-star scratch on the stack with this size.
pub const MAX_DEGREE: usize = 8;

/// Largest p + q of an icosadeltahedral (p, q) mesh any command accepts (N = 10 T + 2
/// with T = p^2 + p q + q^2: at p + q = 200, N is at most 400 002). The one limit every
/// check of the mesh size uses; scene validation enforces it.
pub const MAX_P_PLUS_Q: u32 = 200;

#[derive(Debug, Clone)]
pub struct Mesh {
    pub p: u32,
    pub q: u32,
    /// Starting configuration: the projected sphere scaled to mean edge length 1.
    pub positions: Vec<Vec3>,
    /// Counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Sorted pairs, first < second.
    pub edges: Vec<[u32; 2]>,
    /// The two triangles sharing each edge: [left of (a->b), right of (a->b)].
    pub edge_triangles: Vec<[u32; 2]>,
    /// The vertex opposite each edge in each of its two triangles.
    pub edge_wings: Vec<[u32; 2]>,
    pub star_offsets: Vec<u32>,
    pub star_ring: Vec<u32>,
    pub star_triangle: Vec<u32>,
    pub star_outer_triangle: Vec<u32>,
    pub star_spoke_edge: Vec<u32>,
    /// Where v sits in the stored vertex order of its star triangle (0, 1 or 2), so a
    /// move can evaluate the normal in that canonical order without a table lookup.
    pub star_rotation: Vec<u8>,
    /// Vertices of degree other than six (the twelve five-fold disclinations).
    pub defects: Vec<u32>,
    /// Mean vertex distance from the centroid of the starting sphere.
    pub radius: f64,
    /// Whether vertices 0..12 have five spokes and all others six (the builder's
    /// layout), so star v starts at 5v or 6v - 12 without reading `star_offsets`.
    corners_first: bool,
    /// The distance-2 colouring, computed on first use (only the colour order needs it).
    colouring: OnceLock<Colouring>,
}

/// Errors in a hand-made triangulation (the builder itself never produces them).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("edge {0:?} is shared by {1} triangles (a closed surface needs 2)")]
    NotManifold([u32; 2], usize),
    #[error("vertex {0} has degree {1}, more than the supported {MAX_DEGREE}")]
    DegreeTooHigh(u32, usize),
    #[error("the ring of vertex {0} is not a single cycle")]
    BrokenRing(u32),
}

impl Mesh {
    /// The icosadeltahedral (p,q) shell, mean edge length 1.
    pub fn icosadeltahedron(p: u32, q: u32) -> Mesh {
        Self::icosadeltahedron_with(p, q, true)
    }

    /// The same triangulation with its vertices left on the flat faces of an
    /// icosahedron (scaled to mean edge length 1): a sharp, faceted reference shape.
    pub fn icosadeltahedron_flat(p: u32, q: u32) -> Mesh {
        Self::icosadeltahedron_with(p, q, false)
    }

    fn icosadeltahedron_with(p: u32, q: u32, project: bool) -> Mesh {
        let (mut x, mut triangles) = icosadeltahedron::build_with(p, q, project);
        // The builder grows both by pushing; a run keeps them for its whole length.
        x.shrink_to_fit();
        triangles.shrink_to_fit();
        let mut mesh = Mesh::from_triangles(p, q, &x, triangles)
            .expect("the icosadeltahedron builder made an invalid mesh");
        let mean: f64 = mesh
            .edges
            .iter()
            .map(|e| (x[e[0] as usize] - x[e[1] as usize]).norm())
            .sum::<f64>()
            / mesh.edges.len() as f64;
        for v in x.iter_mut() {
            *v /= mean;
        }
        mesh.radius = mean_radius(&x);
        mesh.positions = x;
        mesh
    }

    /// Topology from any closed, consistently oriented triangulation.
    pub fn from_triangles(
        p: u32,
        q: u32,
        positions: &[Vec3],
        triangles: Vec<[u32; 3]>,
    ) -> Result<Mesh, MeshError> {
        let n = positions.len();
        let mut half: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3);
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if half.insert((a, b), t as u32).is_some() {
                    return Err(MeshError::NotManifold([a.min(b), a.max(b)], 3));
                }
            }
        }
        let third = |t: u32, a: u32, b: u32| -> u32 {
            let tri = triangles[t as usize];
            tri.iter().copied().find(|&v| v != a && v != b).unwrap()
        };
        let mut edges: Vec<[u32; 2]> = half
            .keys()
            .filter(|(a, b)| a < b)
            .map(|&(a, b)| [a, b])
            .collect();
        edges.sort_unstable();
        edges.shrink_to_fit();
        let mut edge_index: HashMap<(u32, u32), u32> = HashMap::with_capacity(edges.len());
        let mut edge_triangles = Vec::with_capacity(edges.len());
        let mut edge_wings = Vec::with_capacity(edges.len());
        for (e, &[a, b]) in edges.iter().enumerate() {
            let left = half[&(a, b)];
            let right = *half.get(&(b, a)).ok_or(MeshError::NotManifold([a, b], 1))?;
            edge_index.insert((a, b), e as u32);
            edge_triangles.push([left, right]);
            edge_wings.push([third(left, a, b), third(right, a, b)]);
        }
        if half.keys().any(|&(a, b)| !half.contains_key(&(b, a))) {
            let &(a, b) = half
                .keys()
                .find(|&&(a, b)| !half.contains_key(&(b, a)))
                .unwrap();
            return Err(MeshError::NotManifold([a.min(b), a.max(b)], 1));
        }

        // Successor of each neighbour around a vertex: triangle (v, a, b) puts b after a.
        let mut succ: Vec<Vec<(u32, u32, u32)>> = vec![Vec::new(); n];
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                succ[tri[k] as usize].push((tri[(k + 1) % 3], tri[(k + 2) % 3], t as u32));
            }
        }
        let mut star_offsets = Vec::with_capacity(n + 1);
        // Every triangle is in the star of each of its three corners.
        let slots = 3 * triangles.len();
        let mut star_ring = Vec::with_capacity(slots);
        let mut star_triangle = Vec::with_capacity(slots);
        let mut star_outer_triangle = Vec::with_capacity(slots);
        let mut star_spoke_edge = Vec::with_capacity(slots);
        let mut star_rotation = Vec::with_capacity(slots);
        let mut defects = Vec::new();
        star_offsets.push(0u32);
        for v in 0..n as u32 {
            let s = &succ[v as usize];
            let d = s.len();
            if d > MAX_DEGREE {
                return Err(MeshError::DegreeTooHigh(v, d));
            }
            if d != 6 {
                defects.push(v);
            }
            // Start at the smallest neighbour so the ring order is canonical.
            let mut cur = s
                .iter()
                .map(|e| e.0)
                .min()
                .ok_or(MeshError::BrokenRing(v))?;
            for _ in 0..d {
                let &(a, b, t) = s
                    .iter()
                    .find(|e| e.0 == cur)
                    .ok_or(MeshError::BrokenRing(v))?;
                star_ring.push(a);
                star_triangle.push(t);
                star_outer_triangle.push(half[&(b, a)]);
                star_spoke_edge.push(edge_index[&(v.min(a), v.max(a))]);
                let r = triangles[t as usize].iter().position(|&i| i == v).unwrap();
                star_rotation.push(r as u8);
                cur = b;
            }
            if cur != star_ring[star_offsets[v as usize] as usize] {
                return Err(MeshError::BrokenRing(v));
            }
            star_offsets.push(star_ring.len() as u32);
        }
        let corners_first = n >= 12
            && (0..=n)
                .all(|v| star_offsets[v] as usize == if v <= 12 { 5 * v } else { 6 * v - 12 });
        Ok(Mesh {
            p,
            q,
            positions: positions.to_vec(),
            triangles,
            edges,
            edge_triangles,
            edge_wings,
            star_offsets,
            star_ring,
            star_triangle,
            star_outer_triangle,
            star_spoke_edge,
            star_rotation,
            corners_first,
            colouring: OnceLock::new(),
            defects,
            radius: mean_radius(positions),
        })
    }

    /// The mesh's distance-2 colouring (`colour::distance2_colouring`), computed once
    /// on first use and shared by every chain on this mesh.
    pub fn colouring(&self) -> &Colouring {
        self.colouring
            .get_or_init(|| colour::distance2_colouring(self))
    }

    /// The colouring if something has asked for it already (a colour-order chain).
    pub fn computed_colouring(&self) -> Option<&Colouring> {
        self.colouring.get()
    }

    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    pub fn degree(&self, v: usize) -> usize {
        (self.star_offsets[v + 1] - self.star_offsets[v]) as usize
    }

    /// Hints the memory system to fetch vertex v's star (ring, triangles, rotations):
    /// what a displacement of v reads first. Values are unaffected.
    #[inline(always)]
    pub fn prefetch_star(&self, v: usize) {
        // The start without a dependent load where the layout allows it: icosadeltahedra
        // list their twelve five-fold corners first, every other vertex has six spokes.
        let start = if self.corners_first {
            if v < 12 {
                5 * v
            } else {
                6 * v - 12
            }
        } else {
            self.star_offsets[v] as usize
        };
        let end = (start + 6).min(self.star_ring.len() - 1);
        crate::mc::prefetch(&self.star_offsets[v]);
        for i in [start, end] {
            crate::mc::prefetch(&self.star_ring[i]);
            crate::mc::prefetch(&self.star_triangle[i]);
            crate::mc::prefetch(&self.star_outer_triangle[i]);
            crate::mc::prefetch(&self.star_rotation[i]);
        }
    }

    /// Index range of vertex v's star in the flat star arrays.
    #[inline]
    pub fn star(&self, v: usize) -> std::ops::Range<usize> {
        self.star_offsets[v] as usize..self.star_offsets[v + 1] as usize
    }

    pub fn ring(&self, v: usize) -> &[u32] {
        &self.star_ring[self.star(v)]
    }

    /// Bytes the mesh holds on the heap (capacities, not lengths): what a run pays per
    /// mesh, shared by all its chains.
    pub fn heap_bytes(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        b(&self.positions)
            + b(&self.triangles)
            + b(&self.edges)
            + b(&self.edge_triangles)
            + b(&self.edge_wings)
            + b(&self.star_offsets)
            + b(&self.star_ring)
            + b(&self.star_triangle)
            + b(&self.star_outer_triangle)
            + b(&self.star_spoke_edge)
            + b(&self.star_rotation)
            + b(&self.defects)
            + self.colouring.get().map_or(0, Colouring::heap_bytes)
    }
}

/// Mean distance of the vertices from their centroid.
pub fn mean_radius(x: &[Vec3]) -> f64 {
    let c = centroid(x);
    x.iter().map(|v| (v - c).norm()).sum::<f64>() / x.len() as f64
}

pub fn centroid(x: &[Vec3]) -> Vec3 {
    x.iter().fold(Vec3::zeros(), |a, v| a + v) / x.len() as f64
}

/// Number of vertices, triangles and edges of the (p,q) icosadeltahedron.
pub fn counts(p: u32, q: u32) -> (usize, usize, usize) {
    let t = (p * p + p * q + q * q) as usize;
    (10 * t + 2, 20 * t, 30 * t)
}
