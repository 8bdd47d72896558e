//! [`analyze`]: every measure of one configuration, gathered into a [`Report`] and
//! classified.

use crate::mesh::{Mesh, Vec3};
use crate::state::Shell;

use super::*;

/// Analysis of a shell (its cached normals are not used).
pub fn analyze_shell(mesh: &Mesh, shell: &Shell, info: &AnalysedRun) -> Report {
    analyze(mesh, &shell.x, &shell.types, info)
}

/// Analysis of the configuration `x` (one position per mesh vertex) with vertex types
/// `types` (empty slice: all type 0).
pub fn analyze(mesh: &Mesh, x: &[Vec3], types: &[u8], info: &AnalysedRun) -> Report {
    analyze_with(mesh, x, types, info, &Thresholds::default())
}

/// [`analyze`] with other thresholds.
pub fn analyze_with(
    mesh: &Mesh,
    x: &[Vec3],
    types: &[u8],
    info: &AnalysedRun,
    th: &Thresholds,
) -> Report {
    assert_eq!(x.len(), mesh.n_vertices(), "one position per vertex");
    let (n, f, m) = (x.len(), mesh.triangles.len(), mesh.edges.len());
    let (mean_radius, asphericity) = radial(x);
    let c = crate::mesh::centroid(x);
    let volume = volume(mesh, x);
    let areas = triangle_areas(mesh, x);
    let area: f64 = areas.iter().sum();
    let r_a = (area / (4.0 * std::f64::consts::PI)).sqrt();
    let lengths = edge_lengths(mesh, x);
    let total_length: f64 = lengths.iter().sum();
    let mean_edge_length = total_length / m as f64;
    let sphere_angle_deg = (mean_edge_length / (3f64.sqrt() * r_a)).to_degrees();
    let angles = dihedral_angles_deg(mesh, x);
    let convex = convex_edges(mesh, x);
    let turning: Vec<f64> = lengths
        .iter()
        .zip(&angles)
        .map(|(l, a)| l * a.to_radians())
        .collect();
    let concave_fraction = turning
        .iter()
        .zip(&convex)
        .filter(|(_, &c)| !c)
        .map(|(t, _)| t)
        .sum::<f64>()
        / turning.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let mean_curvature_ratio = lengths
        .iter()
        .zip(&angles)
        .map(|(l, a)| l * a.to_radians())
        .sum::<f64>()
        / (8.0 * std::f64::consts::PI * r_a);

    // Defects.
    let deficits = angle_deficits_deg(mesh, x);
    let defect_indices = mesh.defects.clone();
    let defect_positions: Vec<[f64; 3]> = defect_indices
        .iter()
        .map(|&d| {
            let v = x[d as usize];
            [v.x, v.y, v.z]
        })
        .collect();
    let defect_radius_ratio: Vec<f64> = defect_indices
        .iter()
        .map(|&d| (x[d as usize] - c).norm() / mean_radius)
        .collect();
    let defect_radius_ratio_mean =
        defect_radius_ratio.iter().sum::<f64>() / defect_radius_ratio.len().max(1) as f64;
    let rings: Vec<Vec<u32>> = defect_indices
        .iter()
        .map(|&d| neighbourhood(mesh, d, 1))
        .collect();
    let defect_deficit_deg: Vec<f64> = rings
        .iter()
        .map(|r| r.iter().map(|&v| deficits[v as usize]).sum())
        .collect();
    let defect_curvature_enrichment: Vec<f64> = rings
        .iter()
        .zip(&defect_deficit_deg)
        .map(|(r, d)| d / (720.0 * r.len() as f64 / n as f64))
        .collect();
    let defects_at_corners = defect_curvature_enrichment
        .iter()
        .filter(|&&e| e >= th.corner_enrichment)
        .count() as u64;
    let mut in_ring = vec![false; n];
    for r in &rings {
        for &v in r {
            in_ring[v as usize] = true;
        }
    }
    let defect_curvature_fraction = (0..n)
        .filter(|&v| in_ring[v])
        .map(|v| deficits[v])
        .sum::<f64>()
        / 720.0;

    // Dihedral angles.
    let dihedral_bin_edges_deg: Vec<f64> = (0..=HISTOGRAM_BINS)
        .map(|k| 180.0 * k as f64 / HISTOGRAM_BINS as f64)
        .collect();
    let dihedral_counts = histogram_deg(&angles, HISTOGRAM_BINS);
    let dihedral_mean_deg = angles.iter().sum::<f64>() / m as f64;
    let dihedral_max_deg = angles.iter().copied().fold(0.0, f64::max);
    let dihedral_p99_deg = percentile(&angles, 0.99);
    let critical = info.bend.as_deref() == Some("critical");
    let (bent_threshold_deg, bent_threshold_from) = match (critical, info.theta_c_deg) {
        (true, Some(t)) if t.is_finite() => (t, "theta_c"),
        _ => (th.default_bent_deg, "default"),
    };
    let fraction_above = |t: f64| angles.iter().filter(|&&a| a > t).count() as f64 / m as f64;
    let bent_fraction = fraction_above(bent_threshold_deg);
    let inverted_fraction = fraction_above(INVERTED_DEG);

    // Facets.
    let several_types = types.iter().any(|&t| t != 0);
    let eligible: Vec<bool> = mesh
        .triangles
        .iter()
        .map(|t| !several_types || t.iter().all(|&v| types[v as usize] == 0))
        .collect();
    let facet_flat_deg = th.flat_factor * sphere_angle_deg;
    let all_facets = facets(mesh, &angles, &areas, &eligible, facet_flat_deg);
    let counted: Vec<&Facet> = all_facets
        .iter()
        .filter(|f| f.triangles.len() >= th.min_facet_triangles)
        .collect();
    let large_area = th.large_facet_face_fraction * area / 20.0;
    let large_facet_count = counted.iter().filter(|f| f.area >= large_area).count() as u64;
    let mut by_area: Vec<f64> = counted.iter().map(|f| f.area).collect();
    by_area.sort_by(|a, b| b.total_cmp(a));
    let facet_area_fraction_top20 = by_area.iter().take(20).sum::<f64>() / area;
    let facet_area_fraction = by_area.iter().sum::<f64>() / area;

    // Ridges.
    let ridge_deg = th.ridge_factor * sphere_angle_deg;
    let rid = ridges(mesh, &angles, &lengths, ridge_deg);
    let ridge_length: f64 = rid.edges.iter().map(|&e| lengths[e as usize]).sum();
    let reach = (JUNCTION_DEFECT_RADIUS * mean_radius).max(2.0 * mean_edge_length);
    let near_defect = |v: u32| {
        mesh.defects
            .iter()
            .any(|&d| (x[v as usize] - x[d as usize]).norm() <= reach)
    };
    let ridge_junctions_off_defects = rid
        .junctions
        .iter()
        .filter(|c| !c.iter().any(|&v| near_defect(v)))
        .count() as u64;
    let mut on_ridge = vec![false; n];
    for &e in &rid.edges {
        for v in mesh.edges[e as usize] {
            on_ridge[v as usize] = true;
        }
    }

    // Geodesics between neighbouring defects.
    let pairs = defect_pairs(mesh);
    let paths: Vec<Vec<u32>> = pairs
        .iter()
        .map(|&[a, b]| shortest_path(mesh, x, a, b))
        .collect();
    // In edge lengths on coarse meshes, in units of <R> on fine ones (see GEODESIC_BAND_RADIUS).
    let half_width =
        (th.geodesic_band_width * mean_edge_length).max(GEODESIC_BAND_RADIUS * mean_radius);
    let band = near_paths(mesh, x, &paths, half_width);
    let in_band = |w: &dyn Fn(usize) -> f64| {
        let (mut inside, mut all) = (0.0, 0.0);
        for (e, &near) in band.iter().enumerate() {
            let v = w(e);
            all += v;
            if near {
                inside += v;
            }
        }
        if all > 0.0 {
            inside / all
        } else {
            0.0
        }
    };
    let geodesic_band_fraction = in_band(&|e| lengths[e]);
    let geodesic_bend_share = in_band(&|e| 1.0 - angles[e].to_radians().cos());
    let geodesic_length: f64 = paths
        .iter()
        .flat_map(|p| p.windows(2))
        .map(|w| (x[w[0] as usize] - x[w[1] as usize]).norm())
        .sum();
    let interior: Vec<u32> = paths
        .iter()
        .flat_map(|p| p[1..p.len().saturating_sub(1).max(1)].iter().copied())
        .collect();
    let geodesic_ridge_coverage = if interior.is_empty() {
        0.0
    } else {
        interior.iter().filter(|&&v| on_ridge[v as usize]).count() as f64 / interior.len() as f64
    };
    let corner_crease: Vec<f64> = defect_indices
        .iter()
        .map(|&d| {
            let mut near = vec![false; n];
            for v in neighbourhood(mesh, d, 2) {
                near[v as usize] = true;
            }
            (0..m)
                .filter(|&e| near[mesh.edges[e][0] as usize] && near[mesh.edges[e][1] as usize])
                .map(|e| angles[e])
                .fold(0.0, f64::max)
        })
        .collect();
    let corner_sharpness = if corner_crease.is_empty() {
        0.0
    } else {
        percentile(&corner_crease, 0.5) / sphere_angle_deg
    };
    let ridge_on_geodesics = if ridge_length > 0.0 {
        rid.edges
            .iter()
            .filter(|&&e| band[e as usize])
            .map(|&e| lengths[e as usize])
            .sum::<f64>()
            / ridge_length
    } else {
        0.0
    };

    let mut report = Report {
        source: info.source.clone(),
        slot: info.slot as u64,
        mesh_p: mesh.p as u64,
        mesh_q: mesh.q as u64,
        n_vertices: n as u64,
        n_triangles: f as u64,
        n_edges: m as u64,
        gamma: info.gamma.filter(|g| g.is_finite()),
        bend: info.bend.clone().unwrap_or_else(|| "unknown".into()),
        theta_c_deg: info.theta_c_deg.filter(|t| critical && t.is_finite()),
        mean_radius,
        asphericity,
        volume,
        area,
        reduced_volume: volume / (4.0 / 3.0 * std::f64::consts::PI * r_a.powi(3)),
        mean_edge_length,
        sphere_angle_deg,
        mean_curvature_ratio,
        concave_fraction,
        defect_indices,
        defect_positions,
        defect_radius_ratio,
        defect_radius_ratio_mean,
        defect_deficit_deg,
        defect_curvature_enrichment,
        defects_at_corners,
        defect_curvature_fraction,
        dihedral_bin_edges_deg,
        dihedral_counts,
        dihedral_mean_deg,
        dihedral_max_deg,
        dihedral_p99_deg,
        bent_threshold_deg,
        bent_threshold_from: bent_threshold_from.into(),
        bent_fraction,
        inverted_fraction,
        facet_flat_deg,
        facet_type0_only: several_types,
        facet_count: counted.len() as u64,
        facet_sizes: counted.iter().map(|f| f.triangles.len() as u64).collect(),
        large_facet_count,
        facet_area_fraction_top20,
        facet_area_fraction,
        ridge_deg,
        ridge_count: rid.networks.len() as u64,
        ridge_segments: rid.segments.len() as u64,
        ridge_junctions: rid.junctions.len() as u64,
        ridge_junctions_off_defects,
        ridge_length,
        ridge_edges: rid.edges.len() as u64,
        geodesic_pairs: pairs.len() as u64,
        geodesic_length,
        geodesic_ridge_coverage,
        geodesic_band_fraction,
        geodesic_bend_share,
        ridge_on_geodesics,
        corner_sharpness,
        shape_class: String::new(),
        class_reason: String::new(),
        class_criteria: CLASS_CRITERIA.into(),
    };
    let (class, reason) = classify(&report);
    report.shape_class = class.into();
    report.class_reason = reason;
    report
}
