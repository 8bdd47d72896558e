//! Topology and geometry of the icosadeltahedral meshes against their formulas.

use vesica::mesh::{counts, Mesh};

fn meshes() -> Vec<(u32, u32)> {
    let mut v: Vec<(u32, u32)> = (0..=12u32)
        .flat_map(|p| (0..=12 - p).map(move |q| (p, q)))
        .filter(|&(p, q)| p + q > 0)
        .collect();
    v.extend([(12, 3), (18, 10), (25, 0), (30, 30)]);
    v
}

fn check(p: u32, q: u32) {
    let m = Mesh::icosadeltahedron(p, q);
    let (n, f, e) = counts(p, q);
    assert_eq!(m.n_vertices(), n, "N for ({p},{q})");
    assert_eq!(m.triangles.len(), f, "F for ({p},{q})");
    assert_eq!(m.edges.len(), e, "E for ({p},{q})");
    assert_eq!(n as i64 - e as i64 + f as i64, 2, "Euler characteristic");
    let five: Vec<u32> = (0..n)
        .filter(|&v| m.degree(v) == 5)
        .map(|v| v as u32)
        .collect();
    let six = (0..n).filter(|&v| m.degree(v) == 6).count();
    assert_eq!(five.len(), 12, "five-fold vertices of ({p},{q})");
    assert_eq!(six, n - 12, "six-fold vertices of ({p},{q})");
    assert_eq!(m.defects, five);
    // Every edge in exactly two triangles, traversed once in each direction.
    let mut uses = std::collections::HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            *uses.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    for &[a, b] in &m.edges {
        assert_eq!(uses.get(&(a, b)), Some(&1), "edge {a}-{b} of ({p},{q})");
        assert_eq!(uses.get(&(b, a)), Some(&1), "edge {b}-{a} of ({p},{q})");
    }
    assert_eq!(uses.len(), 2 * e);
    // Outward orientation: each normal points away from the centre, volume positive.
    let x = &m.positions;
    let mut volume = 0.0;
    for t in &m.triangles {
        let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
        let normal = (b - a).cross(&(c - a));
        assert!(
            normal.dot(&(a + b + c)) > 0.0,
            "inward triangle {t:?} in ({p},{q})"
        );
        volume += a.dot(&b.cross(&c)) / 6.0;
    }
    assert!(volume > 0.0);
    let mean: f64 = m
        .edges
        .iter()
        .map(|e| (x[e[0] as usize] - x[e[1] as usize]).norm())
        .sum::<f64>()
        / e as f64;
    assert!((mean - 1.0).abs() < 1e-12, "mean edge {mean} of ({p},{q})");
    // All vertices on one sphere of the recorded radius.
    for v in x {
        assert!((v.norm() - m.radius).abs() < 1e-9 * m.radius);
    }
    // Rings: cyclic, each slot's triangle is (v, n_k, n_k+1), the outer one shares the rim.
    for v in 0..n {
        let ring = m.ring(v);
        let s = m.star(v);
        for (k, slot) in s.clone().enumerate() {
            let a = ring[k];
            let b = ring[(k + 1) % ring.len()];
            let t = m.triangles[m.star_triangle[slot] as usize];
            let rot = [t, [t[1], t[2], t[0]], [t[2], t[0], t[1]]];
            assert!(rot.contains(&[v as u32, a, b]));
            let o = m.triangles[m.star_outer_triangle[slot] as usize];
            assert!(o.contains(&a) && o.contains(&b) && !o.contains(&(v as u32)));
            let edge = m.edges[m.star_spoke_edge[slot] as usize];
            assert_eq!(edge, [(v as u32).min(a), (v as u32).max(a)]);
        }
    }
}

#[test]
fn every_small_mesh_and_the_papers_meshes_match_their_formulas() {
    for (p, q) in meshes() {
        check(p, q);
    }
}

#[test]
fn papers_radii() {
    // Paper: (12,3) has N = 1892, R ~ 11.5; (18,10) and (25,0) have N ~ 6000, R ~ 20.5.
    let m = Mesh::icosadeltahedron(12, 3);
    assert_eq!(m.n_vertices(), 1892);
    assert!((m.radius - 11.5).abs() < 0.3, "R = {}", m.radius);
    for (p, q) in [(18, 10), (25, 0)] {
        let m = Mesh::icosadeltahedron(p, q);
        assert!((m.radius - 20.5).abs() < 0.5, "R({p},{q}) = {}", m.radius);
    }
}

#[test]
fn chiral_meshes_are_mirror_images() {
    // (p,q) and (q,p) are enantiomers: same counts, same sorted edge-length spectrum.
    let lengths = |m: &Mesh| {
        let mut l: Vec<f64> = m
            .edges
            .iter()
            .map(|e| (m.positions[e[0] as usize] - m.positions[e[1] as usize]).norm())
            .collect();
        l.sort_by(f64::total_cmp);
        l
    };
    let a = Mesh::icosadeltahedron(5, 2);
    let b = Mesh::icosadeltahedron(2, 5);
    for (x, y) in lengths(&a).iter().zip(lengths(&b)) {
        assert!((x - y).abs() < 1e-9);
    }
}
