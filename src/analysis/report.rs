//! The analysis of one configuration ([`Report`]) and its printed form.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::MIN_FACET_TRIANGLES;

/// The analysis of one configuration. Every field is stored in the file under its own
/// name (vectors as datasets, scalars and strings as attributes; `None` is omitted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// File analysed ("" for a configuration given directly) and slot.
    pub source: String,
    pub slot: u64,
    pub mesh_p: u64,
    pub mesh_q: u64,
    pub n_vertices: u64,
    pub n_triangles: u64,
    pub n_edges: u64,
    /// Foppl-von Karman number of the run (root attribute `gamma`).
    pub gamma: Option<f64>,
    /// Bending model of the run: "seung-nelson", "critical" or "unknown".
    pub bend: String,
    pub theta_c_deg: Option<f64>,

    /// `<R>`: mean vertex distance from the centroid.
    pub mean_radius: f64,
    /// `<(R_i - <R>)^2> / <R>^2`.
    pub asphericity: f64,
    pub volume: f64,
    pub area: f64,
    /// V / (4 pi R_A^3 / 3): 1 for a sphere, 0.910 for an icosahedron.
    pub reduced_volume: f64,
    pub mean_edge_length: f64,
    /// theta_s = l / (sqrt(3) R_A) in degrees (module docs).
    pub sphere_angle_deg: f64,
    /// sum_e l_e theta_e / (8 pi R_A): >= 1 for convex shells.
    pub mean_curvature_ratio: f64,
    /// Share of sum_e l_e theta_e on concave (valley) edges: 0 for a convex shell.
    pub concave_fraction: f64,

    /// The five-fold vertices (mesh order), their positions, and their distance from
    /// the centroid over `<R>`.
    pub defect_indices: Vec<u32>,
    pub defect_positions: Vec<[f64; 3]>,
    pub defect_radius_ratio: Vec<f64>,
    pub defect_radius_ratio_mean: f64,
    /// Angle deficit (Gaussian curvature) of each defect's closed one-ring, degrees.
    pub defect_deficit_deg: Vec<f64>,
    /// That deficit over the one-ring's share of the total, 720 (ring vertices) / N: the
    /// Gaussian curvature at the defect relative to a uniform sphere (1 for the sphere).
    pub defect_curvature_enrichment: Vec<f64>,
    /// Defects whose enrichment is >= CLASS_CORNER_ENRICHMENT.
    pub defects_at_corners: u64,
    /// Share of the total deficit (720 degrees) held by the twelve one-rings.
    pub defect_curvature_fraction: f64,

    /// Histogram of the dihedral angles: bin edges (degrees, HISTOGRAM_BINS + 1) and
    /// counts of edges.
    pub dihedral_bin_edges_deg: Vec<f64>,
    pub dihedral_counts: Vec<u64>,
    pub dihedral_mean_deg: f64,
    pub dihedral_max_deg: f64,
    pub dihedral_p99_deg: f64,
    /// Bent edges: threshold, where it comes from ("theta_c" or "default"), fraction of
    /// edges beyond it.
    pub bent_threshold_deg: f64,
    pub bent_threshold_from: String,
    pub bent_fraction: f64,
    /// Fraction of edges with dihedral > 90 degrees.
    pub inverted_fraction: f64,

    /// Facets: the crease threshold (degrees; facets are joined across edges below
    /// it); whether only all-type-0 triangles were used (the shell has several types);
    /// the number of facets of >= MIN_FACET_TRIANGLES triangles and their sizes in
    /// triangles, largest first; large facets (area >= LARGE_FACET_FACE_FRACTION x
    /// area / 20); the share of the total area in the 20 largest and in all counted
    /// facets.
    pub facet_flat_deg: f64,
    pub facet_type0_only: bool,
    pub facet_count: u64,
    pub facet_sizes: Vec<u64>,
    pub large_facet_count: u64,
    pub facet_area_fraction_top20: f64,
    pub facet_area_fraction: f64,

    /// Ridges, edges bent beyond `ridge_deg` (degrees). `ridge_count`: connected
    /// networks of ridge edges (two edges sharing a vertex are connected), so an
    /// icosahedron whose 30 ridges meet at its corners has ONE; `ridge_segments`: the
    /// same edges cut at the junctions (vertices where >= 3 ridge edges meet; touching
    /// junction vertices form one junction cluster, counted in `ridge_junctions`), so
    /// the icosahedron has 30 segments and 12 junctions.
    pub ridge_deg: f64,
    pub ridge_count: u64,
    pub ridge_segments: u64,
    pub ridge_junctions: u64,
    /// Junction clusters with no vertex within JUNCTION_DEFECT_RADIUS x `<R>` (at least two
    /// mean edge lengths) of a defect: corners that are not defects.
    pub ridge_junctions_off_defects: u64,
    pub ridge_length: f64,
    pub ridge_edges: u64,

    /// Geodesics: the neighbouring defect pairs (found from the topology: 30 on an
    /// icosadeltahedron) joined by shortest paths along the edges of the shell.
    pub geodesic_pairs: u64,
    /// Their total length.
    pub geodesic_length: f64,
    /// Fraction of their interior vertices that touch a ridge edge.
    pub geodesic_ridge_coverage: f64,
    /// The band: edges whose midpoint is within max(GEODESIC_BAND_WIDTH x l,
    /// GEODESIC_BAND_RADIUS x <R>) of a geodesic.
    /// Its share of the edge length (what a uniform spread would put there), of the
    /// bending energy sum (1 - cos theta), and of the ridge length.
    pub geodesic_band_fraction: f64,
    pub geodesic_bend_share: f64,
    pub ridge_on_geodesics: f64,
    /// Median over the defects of the largest dihedral angle among the edges within two
    /// edges of the defect, in units of theta_s: how sharp the corners are.
    pub corner_sharpness: f64,

    /// "sphere", "smooth icosahedron", "sharp icosahedron", "irregular polyhedron" or
    /// "crumpled"; why; and the rules (CLASS_CRITERIA).
    pub shape_class: String,
    pub class_reason: String,
    pub class_criteria: String,
}

impl Report {
    /// For an icosahedron whose facet counts are not simply its 20 faces: what they mean,
    /// for a user expecting 20 (printed under the facets). None otherwise.
    pub fn facet_note(&self) -> Option<String> {
        if !self.shape_class.ends_with("icosahedron")
            || (self.facet_count == 20 && self.large_facet_count == 20)
        {
            return None;
        }
        Some(format!(
            "an icosahedron has 20 faces: read large_facet_count ({}), not facet_count ({}), \
             which also counts small regions (>= {MIN_FACET_TRIANGLES} triangles, under a \
             quarter of a face) that creases enclose. A facet is a region closed off by \
             creases (dihedral >= {:.3} deg): a face whose ridge has a gap (one flatter \
             edge) is one facet with its neighbour, a crease across a face splits it, and a \
             gently buckled shell without creases is 1 facet; so large_facet_count is 20 \
             only when the 30 ridges are unbroken creases. Whether an icosahedron is smooth \
             or sharp does not depend on these counts: it rests on the {} defects at \
             corners, the ridges \
             ({:.1}% of their length on the defect-to-defect geodesics, {} junctions off \
             the defects) and corner_sharpness {:.2} (sharp from {}).",
            self.large_facet_count,
            self.facet_count,
            self.facet_flat_deg,
            self.defects_at_corners,
            100.0 * self.ridge_on_geodesics,
            self.ridge_junctions_off_defects,
            self.corner_sharpness,
            super::CLASS_SHARP_CORNER
        ))
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let src = if self.source.is_empty() {
            "(configuration)".to_string()
        } else {
            format!("{} slot {}", self.source, self.slot)
        };
        writeln!(
            f,
            "{src}: ({},{}) mesh, N = {}, F = {}, E = {}",
            self.mesh_p, self.mesh_q, self.n_vertices, self.n_triangles, self.n_edges
        )?;
        let gamma = self.gamma.map_or("unknown".into(), |g| format!("{g}"));
        let theta = self
            .theta_c_deg
            .map_or(String::new(), |t| format!(", theta_c = {t} deg"));
        writeln!(f, "  gamma = {gamma}, bending {}{theta}", self.bend)?;
        writeln!(f, "  class: {}", self.shape_class)?;
        writeln!(f, "    because {}", self.class_reason)?;
        writeln!(
            f,
            "  <R> = {:.4}  asphericity = {:.3e}  area = {:.2}  volume = {:.2}  reduced volume = {:.4}",
            self.mean_radius, self.asphericity, self.area, self.volume, self.reduced_volume
        )?;
        writeln!(
            f,
            "  mean edge = {:.4}  sphere angle theta_s = {:.3} deg  mean-curvature ratio = {:.4} ({:.1}% concave)",
            self.mean_edge_length,
            self.sphere_angle_deg,
            self.mean_curvature_ratio,
            100.0 * self.concave_fraction
        )?;
        let (lo, hi) = self
            .defect_radius_ratio
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        writeln!(
            f,
            "  defects: R/<R> mean {:.4} (min {lo:.4}, max {hi:.4}); {} of {} at corners; one-rings hold {:.1}% of the curvature; corner sharpness {:.2} theta_s",
            self.defect_radius_ratio_mean,
            self.defects_at_corners,
            self.defect_indices.len(),
            100.0 * self.defect_curvature_fraction,
            self.corner_sharpness
        )?;
        for (k, &d) in self.defect_indices.iter().enumerate() {
            let p = self.defect_positions[k];
            writeln!(
                f,
                "    {d:>6}  ({:>9.4}, {:>9.4}, {:>9.4})  R/<R> = {:.4}  one-ring deficit {:>6.2} deg (x{:.2} the sphere's)",
                p[0],
                p[1],
                p[2],
                self.defect_radius_ratio[k],
                self.defect_deficit_deg[k],
                self.defect_curvature_enrichment[k]
            )?;
        }
        writeln!(
            f,
            "  dihedral angles: mean {:.3}  p99 {:.3}  max {:.3} deg; bent > {} deg ({}): {:.2}%; inverted (> 90 deg): {:.2}%",
            self.dihedral_mean_deg,
            self.dihedral_p99_deg,
            self.dihedral_max_deg,
            self.bent_threshold_deg,
            self.bent_threshold_from,
            100.0 * self.bent_fraction,
            100.0 * self.inverted_fraction
        )?;
        let total: u64 = self.dihedral_counts.iter().sum();
        let last = self
            .dihedral_counts
            .iter()
            .rposition(|&c| c > 0)
            .unwrap_or(0);
        let width = 180.0 / self.dihedral_counts.len().max(1) as f64;
        let peak = self
            .dihedral_counts
            .iter()
            .copied()
            .max()
            .unwrap_or(1)
            .max(1);
        for (k, &c) in self.dihedral_counts.iter().enumerate().take(last + 1) {
            let bar = ((c as f64 / peak as f64) * 40.0).ceil() as usize;
            writeln!(
                f,
                "    {:>5.1}-{:<5.1} {:>6} {:>6.2}% {}",
                k as f64 * width,
                (k + 1) as f64 * width,
                c,
                100.0 * c as f64 / total.max(1) as f64,
                "#".repeat(bar)
            )?;
        }
        let sizes: Vec<String> = self
            .facet_sizes
            .iter()
            .take(30)
            .map(|s| s.to_string())
            .collect();
        let more = if self.facet_sizes.len() > 30 {
            ", ..."
        } else {
            ""
        };
        writeln!(
            f,
            "  facets (dihedral < {:.3} deg{}): {} of >= {MIN_FACET_TRIANGLES} triangles, {} large; 20 largest hold {:.1}% of the area, all {:.1}%",
            self.facet_flat_deg,
            if self.facet_type0_only { ", type-0 triangles only" } else { "" },
            self.facet_count,
            self.large_facet_count,
            100.0 * self.facet_area_fraction_top20,
            100.0 * self.facet_area_fraction
        )?;
        writeln!(f, "    sizes: [{}{more}]", sizes.join(", "))?;
        if let Some(note) = self.facet_note() {
            // Wrapped at 88 columns, continued under its first word.
            let mut line = String::from("    note:");
            for word in note.split(' ') {
                if line.len() + 1 + word.len() > 88 && line.len() > 10 {
                    writeln!(f, "{line}")?;
                    line = String::from("         ");
                }
                line.push(' ');
                line.push_str(word);
            }
            writeln!(f, "{line}")?;
        }
        writeln!(
            f,
            "  ridges (dihedral > {:.3} deg): {} edges, length {:.2}; {} networks, {} segments between {} junctions ({} away from the defects)",
            self.ridge_deg,
            self.ridge_edges,
            self.ridge_length,
            self.ridge_count,
            self.ridge_segments,
            self.ridge_junctions,
            self.ridge_junctions_off_defects
        )?;
        writeln!(
            f,
            "  {} defect-to-defect geodesics, length {:.2}, {:.1}% of their vertices on ridges; their band holds {:.1}% of the edge length, {:.1}% of the bending, {:.1}% of the ridge length",
            self.geodesic_pairs,
            self.geodesic_length,
            100.0 * self.geodesic_ridge_coverage,
            100.0 * self.geodesic_band_fraction,
            100.0 * self.geodesic_bend_share,
            100.0 * self.ridge_on_geodesics
        )?;
        writeln!(f, "  class criteria:")?;
        for line in self.class_criteria.lines() {
            writeln!(f, "    {line}")?;
        }
        Ok(())
    }
}
