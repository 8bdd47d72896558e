//! Which edges and triangles touch each vertex, and which edges bound each triangle,
//! each list in increasing index order: what a gradient needs to be gathered per vertex
//! (or per triangle) in parallel and still add its contributions in the order of the
//! sequential scatter over edges and triangles, so that the sum is the same to the bit
//! (`model::parallel`).

use super::Mesh;

#[derive(Debug, Clone, Default)]
pub struct Incidence {
    /// Vertex v's edges are `vertex_edges[vertex_edge_start[v]..vertex_edge_start[v + 1]]`,
    /// each `e << 1 | end` (end 0: v is the edge's first vertex, 1: its second).
    pub vertex_edge_start: Vec<u32>,
    pub vertex_edges: Vec<u32>,
    /// Vertex v's triangles, each `t << 2 | corner` (v = triangles[t][corner]).
    pub vertex_triangle_start: Vec<u32>,
    pub vertex_triangles: Vec<u32>,
    /// Triangle t's three edges, each `e << 1 | side` (side 0: t is the edge's first
    /// triangle in `edge_triangles`, 1: its second).
    pub triangle_edges: Vec<[u32; 3]>,
}

/// Counting sort of (key, value) pairs produced in increasing value order: CSR lists,
/// each in that order.
fn csr(n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n + 1];
    for (k, _) in pairs.clone() {
        start[k as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut out = vec![0u32; start[n] as usize];
    for (k, v) in pairs {
        out[fill[k as usize] as usize] = v;
        fill[k as usize] += 1;
    }
    (start, out)
}

impl Incidence {
    pub fn new(mesh: &Mesh) -> Incidence {
        let n = mesh.n_vertices();
        let edge_ends = mesh
            .edges
            .iter()
            .enumerate()
            .flat_map(|(e, &[a, b])| [(a, (e as u32) << 1), (b, (e as u32) << 1 | 1)]);
        let (vertex_edge_start, vertex_edges) = csr(n, edge_ends);
        let corners =
            mesh.triangles.iter().enumerate().flat_map(|(t, tri)| {
                (0..3u32).map(move |c| (tri[c as usize], (t as u32) << 2 | c))
            });
        let (vertex_triangle_start, vertex_triangles) = csr(n, corners);
        let sides = mesh
            .edge_triangles
            .iter()
            .enumerate()
            .flat_map(|(e, &[ti, tj])| [(ti, (e as u32) << 1), (tj, (e as u32) << 1 | 1)]);
        let (start, list) = csr(mesh.triangles.len(), sides);
        let triangle_edges = (0..mesh.triangles.len())
            .map(|t| {
                let s = &list[start[t] as usize..start[t + 1] as usize];
                assert_eq!(s.len(), 3, "triangle {t} has {} edges", s.len());
                [s[0], s[1], s[2]]
            })
            .collect();
        Incidence {
            vertex_edge_start,
            vertex_edges,
            vertex_triangle_start,
            vertex_triangles,
            triangle_edges,
        }
    }

    pub fn edges_of(&self, v: usize) -> &[u32] {
        &self.vertex_edges
            [self.vertex_edge_start[v] as usize..self.vertex_edge_start[v + 1] as usize]
    }

    pub fn triangles_of(&self, v: usize) -> &[u32] {
        &self.vertex_triangles
            [self.vertex_triangle_start[v] as usize..self.vertex_triangle_start[v + 1] as usize]
    }

    pub fn heap_bytes(&self) -> usize {
        4 * (self.vertex_edge_start.capacity()
            + self.vertex_edges.capacity()
            + self.vertex_triangle_start.capacity()
            + self.vertex_triangles.capacity())
            + 12 * self.triangle_edges.capacity()
    }
}
