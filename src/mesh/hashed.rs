//! The hash-map topology build that `Mesh::from_triangles` replaced, kept for its
//! test: the new build must give the same arrays.
#![cfg(test)]

use std::collections::HashMap;
use std::sync::OnceLock;

use super::{mean_radius, Mesh, MeshError, Vec3, MAX_DEGREE};

impl Mesh {
    /// The hash-map build `from_triangles` replaced (the reference its tests compare with).
    pub(crate) fn from_triangles_hashed(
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
            incidence: OnceLock::new(),
            defects,
            radius: mean_radius(positions),
        })
    }
}
