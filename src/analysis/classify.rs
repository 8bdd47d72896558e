//! The shape class of a report, by the rules of [`CLASS_CRITERIA`].

use super::*;

/// The shape class of a report and the reason, by the rules of [`CLASS_CRITERIA`].
pub fn classify(r: &Report) -> (&'static str, String) {
    if r.mean_curvature_ratio >= CLASS_CRUMPLED_CURVATURE {
        return (
            "crumpled",
            format!(
                "mean_curvature_ratio {:.3} >= {CLASS_CRUMPLED_CURVATURE}",
                r.mean_curvature_ratio
            ),
        );
    }
    if r.inverted_fraction >= CLASS_CRUMPLED_INVERTED {
        return (
            "crumpled",
            format!(
                "inverted_fraction {:.4} >= {CLASS_CRUMPLED_INVERTED}",
                r.inverted_fraction
            ),
        );
    }
    let smooth = r.ridge_length < CLASS_RIDGE_MIN_LENGTH * r.geodesic_length;
    if r.asphericity < CLASS_SPHERE_ASPHERICITY && smooth {
        return (
            "sphere",
            format!(
                "asphericity {:.3e} < {CLASS_SPHERE_ASPHERICITY:.0e} and ridge length {:.1} < {CLASS_RIDGE_MIN_LENGTH} of the geodesics' {:.1}",
                r.asphericity, r.ridge_length, r.geodesic_length
            ),
        );
    }
    let base = if smooth {
        format!(
            "not crumpled (mean_curvature_ratio {:.3}), not a sphere (asphericity {:.3e})",
            r.mean_curvature_ratio, r.asphericity
        )
    } else {
        format!(
            "not crumpled (mean_curvature_ratio {:.3}), not a sphere (asphericity {:.3e}, ridge length {:.1})",
            r.mean_curvature_ratio, r.asphericity, r.ridge_length
        )
    };
    let twenty = (CLASS_FACETS_MIN..=CLASS_FACETS_MAX).contains(&r.large_facet_count);
    let mut irregular = Vec::new();
    if r.ridge_junctions_off_defects >= CLASS_IRREGULAR_JUNCTIONS {
        irregular.push(format!(
            "(a) {} ridge junctions off the defects >= {CLASS_IRREGULAR_JUNCTIONS}",
            r.ridge_junctions_off_defects
        ));
    }
    if r.ridge_length >= CLASS_RIDGE_MIN_LENGTH * r.geodesic_length
        && r.ridge_on_geodesics < CLASS_RIDGE_ON_GEODESICS
    {
        irregular.push(format!(
            "(b) ridge length {:.1} with only {:.1}% on the geodesics (< {}%)",
            r.ridge_length,
            100.0 * r.ridge_on_geodesics,
            100.0 * CLASS_RIDGE_ON_GEODESICS
        ));
    }
    if r.large_facet_count > CLASS_FACETS_MAX {
        irregular.push(format!(
            "(c) {} large facets > {CLASS_FACETS_MAX}",
            r.large_facet_count
        ));
    }
    if r.defects_at_corners < CLASS_ICOSAHEDRON_CORNERS && !twenty && !smooth {
        irregular.push(format!(
            "(d) {} defects at corners < {CLASS_ICOSAHEDRON_CORNERS}, {} large facets (not {CLASS_FACETS_MIN}-{CLASS_FACETS_MAX}) and ridges",
            r.defects_at_corners, r.large_facet_count
        ));
    }
    if !irregular.is_empty() {
        return (
            "irregular polyhedron",
            format!("{base}; {}", irregular.join("; ")),
        );
    }
    let ico = format!(
        "{base}; icosahedral: {} defects at corners, {} large facets, {} ridge junctions off the defects, {:.1}% of the ridge length on the geodesics",
        r.defects_at_corners,
        r.large_facet_count,
        r.ridge_junctions_off_defects,
        100.0 * r.ridge_on_geodesics
    );
    if r.corner_sharpness >= CLASS_SHARP_CORNER {
        (
            "sharp icosahedron",
            format!(
                "{ico}; corner_sharpness {:.2} >= {CLASS_SHARP_CORNER}",
                r.corner_sharpness
            ),
        )
    } else {
        (
            "smooth icosahedron",
            format!(
                "{ico}; not sharp: corner_sharpness {:.2} < {CLASS_SHARP_CORNER}",
                r.corner_sharpness
            ),
        )
    }
}
