//! The immutable topology of a closed triangulated shell, built once per run.
//!
//! Per-vertex "stars" are stored as compressed rows (offsets + flat arrays): for vertex
//! v with ring n_0 .. n_{d-1} (counter-clockwise seen from outside), slot k holds the
//! neighbour n_k, the triangle (v, n_k, n_{k+1}), the triangle across the rim edge
//! (n_k, n_{k+1}) and the edge (v, n_k). A displacement move reads nothing else.

pub mod colour;
mod hashed;
pub mod icosadeltahedron;
pub mod incidence;

use std::sync::OnceLock;

pub use colour::Colouring;
pub use incidence::Incidence;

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
    /// Vertex-edge, vertex-triangle and triangle-edge lists, computed on first use (only
    /// the parallel gradient needs them).
    incidence: OnceLock<Incidence>,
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
    ///
    /// Every lookup goes through per-vertex rows (a vertex's outgoing half-edges, then
    /// the edges it is the first vertex of), each at most a few entries long, instead of
    /// hash maps over the whole mesh: the cost is linear in N and stays in cache (hash
    /// tables of millions of entries made the build of a 4e5-vertex mesh 7.5x slower
    /// than four times the 1e5 build). The result is the same as the hash-map build's,
    /// array by array (tested against it).
    pub fn from_triangles(
        p: u32,
        q: u32,
        positions: &[Vec3],
        triangles: Vec<[u32; 3]>,
    ) -> Result<Mesh, MeshError> {
        let n = positions.len();
        // Outgoing half-edges (a -> b) of each vertex a: head b and triangle, in
        // triangle order.
        let mut out_off = vec![0u32; n + 1];
        for tri in &triangles {
            for &a in tri {
                out_off[a as usize + 1] += 1;
            }
        }
        for v in 0..n {
            out_off[v + 1] += out_off[v];
        }
        let slots = 3 * triangles.len();
        let mut fill: Vec<u32> = out_off[..n].to_vec();
        let mut out_head = vec![0u32; slots];
        let mut out_tri = vec![0u32; slots];
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let a = tri[k] as usize;
                let s = fill[a] as usize;
                out_head[s] = tri[(k + 1) % 3];
                out_tri[s] = t as u32;
                fill[a] += 1;
            }
        }
        drop(fill);
        let row = |a: u32| out_off[a as usize] as usize..out_off[a as usize + 1] as usize;
        // The triangle left of the half-edge a -> b.
        let half = |a: u32, b: u32| -> Option<u32> {
            let r = row(a);
            out_head[r.clone()]
                .iter()
                .position(|&h| h == b)
                .map(|i| out_tri[r.start + i])
        };
        for a in 0..n as u32 {
            let heads = &out_head[row(a)];
            for (i, &b) in heads.iter().enumerate() {
                if heads[..i].contains(&b) {
                    return Err(MeshError::NotManifold([a.min(b), a.max(b)], 3));
                }
                if half(b, a).is_none() {
                    return Err(MeshError::NotManifold([a.min(b), a.max(b)], 1));
                }
            }
        }
        let third = |t: u32, a: u32, b: u32| -> u32 {
            let tri = triangles[t as usize];
            tri.iter().copied().find(|&v| v != a && v != b).unwrap()
        };
        // Edges sorted: by first vertex, then second.
        let mut edges: Vec<[u32; 2]> = Vec::with_capacity(slots / 2);
        let mut edge_off = Vec::with_capacity(n + 1);
        edge_off.push(0u32);
        let mut heads: Vec<u32> = Vec::with_capacity(MAX_DEGREE);
        for a in 0..n as u32 {
            heads.clear();
            heads.extend(out_head[row(a)].iter().copied().filter(|&b| b > a));
            heads.sort_unstable();
            edges.extend(heads.iter().map(|&b| [a, b]));
            edge_off.push(edges.len() as u32);
        }
        let edge_index = |a: u32, b: u32| -> u32 {
            let (a, b) = (a.min(b), a.max(b));
            let s = edge_off[a as usize] as usize;
            let e = edge_off[a as usize + 1] as usize;
            (s + edges[s..e].iter().position(|x| x[1] == b).unwrap()) as u32
        };
        let mut edge_triangles = Vec::with_capacity(edges.len());
        let mut edge_wings = Vec::with_capacity(edges.len());
        for &[a, b] in &edges {
            let left = half(a, b).unwrap();
            let right = half(b, a).unwrap();
            edge_triangles.push([left, right]);
            edge_wings.push([third(left, a, b), third(right, a, b)]);
        }

        let mut star_offsets = Vec::with_capacity(n + 1);
        let mut star_ring = Vec::with_capacity(slots);
        let mut star_triangle = Vec::with_capacity(slots);
        let mut star_outer_triangle = Vec::with_capacity(slots);
        let mut star_spoke_edge = Vec::with_capacity(slots);
        let mut star_rotation = Vec::with_capacity(slots);
        let mut defects = Vec::new();
        star_offsets.push(0u32);
        for v in 0..n as u32 {
            let r = row(v);
            let d = r.len();
            if d > MAX_DEGREE {
                return Err(MeshError::DegreeTooHigh(v, d));
            }
            if d != 6 {
                defects.push(v);
            }
            let (hs, ts) = (&out_head[r.clone()], &out_tri[r]);
            // Start at the smallest neighbour so the ring order is canonical.
            let mut cur = *hs.iter().min().ok_or(MeshError::BrokenRing(v))?;
            for _ in 0..d {
                let i = hs
                    .iter()
                    .position(|&h| h == cur)
                    .ok_or(MeshError::BrokenRing(v))?;
                let (a, t) = (hs[i], ts[i]);
                // Triangle (v, a, b): b follows a around v.
                let b = third(t, v, a);
                star_ring.push(a);
                star_triangle.push(t);
                star_outer_triangle.push(half(b, a).unwrap());
                star_spoke_edge.push(edge_index(v, a));
                let rot = triangles[t as usize].iter().position(|&i| i == v).unwrap();
                star_rotation.push(rot as u8);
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
            incidence: OnceLock::new(),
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

    /// The mesh's incidence lists (`incidence::Incidence`), computed once on first use.
    pub fn incidence(&self) -> &Incidence {
        self.incidence.get_or_init(|| Incidence::new(self))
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
        prefetch(&self.star_offsets[v]);
        for i in [start, end] {
            prefetch(&self.star_ring[i]);
            prefetch(&self.star_triangle[i]);
            prefetch(&self.star_outer_triangle[i]);
            prefetch(&self.star_rotation[i]);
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
            + self.incidence.get().map_or(0, Incidence::heap_bytes)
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

/// A hint to the memory system (no effect on any value).
#[inline(always)]
pub fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally; the address is a valid reference.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((p as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-vertex-row build gives the hash-map build's mesh, array by array.
    #[test]
    fn the_linear_build_gives_the_same_mesh_as_the_hash_map_build() {
        for (p, q) in [
            (1, 0),
            (1, 1),
            (2, 1),
            (5, 5),
            (7, 4),
            (12, 3),
            (18, 10),
            (25, 0),
        ] {
            let (x, triangles) = icosadeltahedron::build_with(p, q, true);
            let a = Mesh::from_triangles(p, q, &x, triangles.clone()).unwrap();
            let b = Mesh::from_triangles_hashed(p, q, &x, triangles).unwrap();
            let what = format!("({p},{q})");
            assert_eq!(a.triangles, b.triangles, "{what}");
            assert_eq!(a.edges, b.edges, "{what}");
            assert_eq!(a.edge_triangles, b.edge_triangles, "{what}");
            assert_eq!(a.edge_wings, b.edge_wings, "{what}");
            assert_eq!(a.star_offsets, b.star_offsets, "{what}");
            assert_eq!(a.star_ring, b.star_ring, "{what}");
            assert_eq!(a.star_triangle, b.star_triangle, "{what}");
            assert_eq!(a.star_outer_triangle, b.star_outer_triangle, "{what}");
            assert_eq!(a.star_spoke_edge, b.star_spoke_edge, "{what}");
            assert_eq!(a.star_rotation, b.star_rotation, "{what}");
            assert_eq!(a.defects, b.defects, "{what}");
            assert_eq!(a.corners_first, b.corners_first, "{what}");
            assert_eq!(a.radius.to_bits(), b.radius.to_bits(), "{what}");
        }
    }

    #[test]
    fn bad_triangulations_are_refused() {
        let (x, mut t) = icosadeltahedron::build_with(2, 0, true);
        let last = t.pop().unwrap();
        assert!(matches!(
            Mesh::from_triangles(2, 0, &x, t.clone()),
            Err(MeshError::NotManifold(_, 1))
        ));
        t.push(last);
        t.push(last);
        assert!(matches!(
            Mesh::from_triangles(2, 0, &x, t),
            Err(MeshError::NotManifold(_, 3))
        ));
    }
}
