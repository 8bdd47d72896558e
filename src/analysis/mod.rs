//! Shape analysis of a shell: size, asphericity, the twelve defects, the distribution of
//! dihedral angles, facets, ridges, and a shape class.
//!
//! Everything here is a pure function of the mesh and one configuration: no file is
//! read or written. Reading a slot of a vesica file and storing the [`Report`] under
//! `/analysis/slot<K>` (docs/format.md) is `crate::format::analysis`.
//!
//! Files: `measure` (geometric measures), `shape` ([`analyze`]: the measures of one
//! configuration gathered into a [`Report`]), `classify` (the shape class), `report`
//! (the [`Report`] type and its printed form); the thresholds and rules are here.
//!
//! # Angles and thresholds
//!
//! The dihedral angle of an edge is the angle between the unit normals of its two
//! triangles (0 = flat). Thresholds that depend on the resolution of the mesh are given
//! in units of the *sphere angle* theta_s = l / (sqrt(3) R_A): the angle between
//! neighbouring normals on a sphere of the same area (radius R_A = sqrt(area / 4 pi))
//! and mean edge length l (adjacent centroids are l / sqrt(3) apart). It is 2.9 degrees
//! on a (12,3) shell, 5.0 on (6,3), 6.6 on (6,0). In the continuum limit a shape's
//! dihedral angles scale like l, as theta_s does, so these ratios do not depend on the
//! mesh as long as it resolves the shape.
//!
//! - crease (facet boundary): dihedral angle >= [`FLAT_FACTOR`] theta_s = 1.5 theta_s.
//!   Facets are the connected regions of triangles joined across the other ("flat")
//!   edges. A smooth shell without creases (a sphere) is one facet. The faces of the
//!   annealed icosahedra measured below are gently curved (most in-face edges are at
//!   0.3 - 1.2 theta_s), so a stricter threshold would break them up: at 1.0 theta_s
//!   they split into 2-6 large pieces, at 1.5 theta_s they are exactly the 20 faces.
//!   A face is a facet of its own only if every ridge around it is a crease all along:
//!   one flatter edge joins it to its neighbour. Sharp icosahedra with ridges broken in
//!   places (short anneals, critical-angle shells) thus report 1 - 15 large facets, and
//!   tens of small ones (>= 6 triangles, enclosed by creases); a gently buckled shell
//!   without creases is 1 facet. The class does not rest on these counts for
//!   icosahedra; the printed report adds a note saying so whenever an icosahedron's
//!   counts are not both 20 ([`Report::facet_note`]).
//! - ridge edge: dihedral angle > [`RIDGE_FACTOR`] theta_s = 4 theta_s;
//! - bent edge (`bent_fraction`): dihedral angle > theta_c for critical-angle runs,
//!   otherwise > [`DEFAULT_BENT_DEG`] = 10 degrees;
//! - inverted edge: dihedral angle > 90 degrees.
//!
//! # Shape classes
//!
//! Decided in this order, the first that applies ([`CLASS_CRITERIA`] is the same text,
//! written into every report):
//!
//! 1. **crumpled**: `mean_curvature_ratio` >= 3.5 or `inverted_fraction` >= 2%. The ratio
//!    is sum_e l_e theta_e / (8 pi R_A), the total (unsigned) mean curvature over that of
//!    the sphere of equal area; Minkowski's inequality makes it >= 1 for convex shells
//!    (1 for the sphere, 1.05 for the icosahedron); lattice-scale zig-zag along ridges
//!    brings annealed icosahedra to 1.0-1.6, the faceted critical-angle shell to 2.1,
//!    while a shell rough at the lattice scale has curvature of both signs everywhere
//!    (T = 1: 13.9). The threshold was 3 until Fig. 6 at N = 6042 put measured shapes
//!    into the gap between 2.1 and 13.9 (docs/reproduce.md): critical-angle shells at
//!    3.0 - 3.3 are polyhedra with large flat facets whose defects alone are crumpled
//!    pockets (gamma 1000 - 31620, theta_c 4 - 10 degrees), those from 3.6 up are folded
//!    all over (theta_c 1 - 4 degrees); 3.5 separates the two.
//! 2. **sphere**: asphericity < 5e-5 and no ridges (total ridge length < 10% of the 30
//!    geodesics). The paper finds the shell spherical below gamma ~ 150 and buckled
//!    from ~200; annealed (12,3) shells give A = 2.7e-5 at gamma = 170, 7.5e-5 at 250
//!    and 3.9e-4 at 500; (18,10) shells (runs/fig6_calibration.toml) 1.4e-6 at 100 and
//!    1.8e-5 at 170. The ridge condition came with Fig. 6 at N = 6042: with theta_c at
//!    or below the sphere angle, low-gamma shells stay round (A 2e-5 - 4e-5) but break
//!    into hundreds of small flat facets with sharp folds between them (ridge length
//!    2.7 - 2.8 times the geodesics', 260 - 290 ridge junctions), a faceted shell that
//!    the asphericity alone called a sphere; they are irregular polyhedra by rule 3.
//! 3. **irregular polyhedron**, if any of:
//!    - (a) >= 3 ridge junctions away from the defects (corners that are not defects);
//!    - (b) ridges (total length >= 10% of the 30 geodesics) of which less than 60%
//!      lie on the defect-to-defect geodesics (chance: ~35% on (12,3));
//!    - (c) more than 24 large facets;
//!    - (d) fewer than 10 defects at corners and not 16-24 large facets, on a shell with
//!      ridges (ridge length >= 10% of the geodesics). A smooth shell without ridges is
//!      not a polyhedron at all: on (18,10) a Seung-Nelson shell just past buckling
//!      (gamma = 250: A 6.3e-5, no crease, one-ring enrichment below 1.25 at every
//!      defect, because a finer mesh's one-ring is a smaller share of the buckled cap)
//!      was an "irregular polyhedron" by (d) alone; it is a smooth icosahedron.
//!
//!    The critical-angle regime (paper Fig. 7): folds that do not follow the lines
//!    between defects, more facets than 20.
//! 4. **icosahedron** otherwise (its curvature sits at the defects, its ridges on the
//!    lines between them):
//!    - **sharp icosahedron** if `corner_sharpness` >= 5.5 (the sharpest crease next to
//!      the median defect, in theta_s). Calibrated to put the boundary at the paper's
//!      gamma ~ 2000: annealed (12,3) shells give 4.8 at gamma = 1500, 5.5 at 2000, 8.6
//!      at 3500, 14.6 at 20000; (18,10) shells (runs/fig6_calibration.toml) 4.4 at 1500,
//!      5.2 at 2000, 7.0 at 3500, 13.7 at 10000: the same boundary. An exact
//!      icosahedron's crease is 41.8 degrees, so it counts as sharp on meshes with
//!      theta_s < 7.6 degrees ((6,0) and finer: 6.3). Until Fig. 6 at N = 6042 this also
//!      asked for 16-24 large facets; critical-angle icosahedra at gamma >= 3000 with
//!      corners 30 - 60 theta_s sharp have ridges with gaps (or crumpled corners) that
//!      merge faces, 1 - 15 large facets, and were called smooth.
//!    - **smooth icosahedron** otherwise (the paper's buckled regime, gamma 200-1500).
//!
//! A defect is "at a corner" when the angle deficit (discrete Gaussian curvature) of its
//! closed one-ring is at least 1.25 times the one-ring's share of 720 degrees
//! (`defect_curvature_enrichment` >= 1.25; sphere 0.6-1.1, gamma = 250: 1.3-1.6,
//! 500: 3.5, 3500: 21, exact (6,0) icosahedron 5).
//!
//! Facets use only triangles whose three vertices are of type 0 when the shell has
//! several types (the hard, dominant component).
//!
//! Calibration (20 000-sweep anneals of runs/buckling.toml, (12,3), seed 1):
//!
//! | gamma | A | defect `R/<R>` | corner sharpness | large facets | class |
//! |---|---|---|---|---|---|
//! | 170 | 2.7e-5 | 1.009 | 1.3 | 1 | sphere |
//! | 250 | 7.5e-5 | 1.018 | 1.6 | 1 | smooth icosahedron |
//! | 500 | 3.9e-4 | 1.048 | 2.4 | 20 | smooth icosahedron |
//! | 1500 | 1.22e-3 | 1.100 | 4.8 | 20 | smooth icosahedron |
//! | 2000 | 1.35e-3 | 1.110 | 5.5 | 20 | sharp icosahedron (at the boundary) |
//! | 3500 | 1.51e-3 | 1.129 | 8.6 | 20 | sharp icosahedron |
//! | 20000 | 1.62e-3 | 1.126 | 14.6 | 21 | sharp icosahedron |
//!
//! runs/critical_angle.toml (theta_c = 5 degrees, 20 000 sweeps): 34 large facets, 47
//! ridge junctions off the defects, 47% of the ridge length on the geodesics: irregular
//! polyhedron. A constant-T = 1 run: mean-curvature ratio 13.9: crumpled. The coarse
//! (6,3) shell of tests/io/analysis.rs at gamma = 3500 (20 000 sweeps): corner sharpness
//! 7.6 with only 9 large facets (several ridges between faces stay below 1.5 theta_s):
//! a sharp icosahedron since the facet count left the rule (it was called smooth).

mod classify;
mod measure;
mod report;
mod shape;

pub use classify::classify;
pub use measure::*;
pub use report::Report;
pub use shape::{analyze, analyze_shell, analyze_with};

/// Crease threshold for facets, in units of the sphere angle.
pub const FLAT_FACTOR: f64 = 1.5;
/// Ridge threshold, in units of the sphere angle.
pub const RIDGE_FACTOR: f64 = 4.0;
/// Bent-edge threshold when the run did not use critical-angle bending.
pub const DEFAULT_BENT_DEG: f64 = 10.0;
/// Edges folded beyond this are "inverted".
pub const INVERTED_DEG: f64 = 90.0;
/// Histogram bins over [0, 180] degrees.
pub const HISTOGRAM_BINS: usize = 180;
/// A facet counts when it has at least this many triangles.
pub const MIN_FACET_TRIANGLES: usize = 6;
/// A large facet has at least this fraction of the area of an icosahedral face
/// (total area / 20).
pub const LARGE_FACET_FACE_FRACTION: f64 = 0.25;
/// Half-width of the band around each defect-to-defect geodesic, in mean edge lengths.
pub const GEODESIC_BAND_WIDTH: f64 = 0.75;
/// ... but at least this fraction of `<R>`: where a ridge runs beside its geodesic is a
/// property of the continuum shape, so on fine meshes the band scales with the shell.
/// 0.065 <R> is 0.74 edge lengths on (12,3), where the band was calibrated, and 1.3 on
/// (18,10), where 0.75 edge lengths put only 44% of a Seung-Nelson gamma = 1500
/// icosahedron's ridges on its geodesics (runs/fig6_calibration.toml).
pub const GEODESIC_BAND_RADIUS: f64 = 0.065;
/// A ridge junction is "at a defect" when one of its vertices is within this distance
/// of a defect, in units of `<R>` (but at least two mean edge lengths).
pub const JUNCTION_DEFECT_RADIUS: f64 = 0.2;

pub const CLASS_CRUMPLED_CURVATURE: f64 = 3.5;
pub const CLASS_CRUMPLED_INVERTED: f64 = 0.02;
pub const CLASS_SPHERE_ASPHERICITY: f64 = 5e-5;
pub const CLASS_CORNER_ENRICHMENT: f64 = 1.25;
pub const CLASS_IRREGULAR_JUNCTIONS: u64 = 3;
pub const CLASS_RIDGE_MIN_LENGTH: f64 = 0.1;
pub const CLASS_RIDGE_ON_GEODESICS: f64 = 0.6;
pub const CLASS_FACETS_MIN: u64 = 16;
pub const CLASS_FACETS_MAX: u64 = 24;
pub const CLASS_ICOSAHEDRON_CORNERS: u64 = 10;
pub const CLASS_SHARP_CORNER: f64 = 5.5;

/// The classification rules as written into every report.
pub const CLASS_CRITERIA: &str = "\
theta_s = sphere_angle_deg; the first rule that applies:
1 crumpled: mean_curvature_ratio >= 3.5 or inverted_fraction >= 0.02 (convex shells: >= 1; sphere 1, icosahedron 1.05)
2 sphere: asphericity < 5e-5 and ridge_length < 0.1 geodesic_length (paper: spherical below gamma ~ 150; (12,3) anneals: 2.7e-5 at gamma 170, 7.5e-5 at 250)
3 irregular polyhedron if any of: (a) ridge_junctions_off_defects >= 3; (b) ridge_length >= 0.1 geodesic_length and ridge_on_geodesics < 0.6; (c) large_facet_count > 24; (d) defects_at_corners < 10 and large_facet_count outside 16-24 and ridge_length >= 0.1 geodesic_length (paper: critical-angle bending)
4 icosahedron otherwise:
4a sharp icosahedron: corner_sharpness >= 5.5 (paper: gamma > ~2000)
4b smooth icosahedron: otherwise (paper: gamma 200-1500)
geodesic band: within max(0.75 l, 0.065 <R>) of a defect-to-defect geodesic; facets: regions joined across edges of dihedral < 1.5 theta_s, large = area >= area/80; ridges: dihedral > 4 theta_s; defect at a corner: defect_curvature_enrichment >= 1.25";

/// What the run says about the shell (all optional for constructed shapes).
#[derive(Debug, Clone, Default)]
pub struct AnalysedRun {
    pub source: String,
    pub slot: usize,
    pub gamma: Option<f64>,
    /// `"seung-nelson"` or `"critical"`.
    pub bend: Option<String>,
    pub theta_c_deg: Option<f64>,
}

/// The analysis thresholds (defaults: the `pub const`s of this module). Only for
/// studying their effect: the classification rules assume the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    pub flat_factor: f64,
    pub ridge_factor: f64,
    pub default_bent_deg: f64,
    pub min_facet_triangles: usize,
    pub large_facet_face_fraction: f64,
    pub geodesic_band_width: f64,
    pub corner_enrichment: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            flat_factor: FLAT_FACTOR,
            ridge_factor: RIDGE_FACTOR,
            default_bent_deg: DEFAULT_BENT_DEG,
            min_facet_triangles: MIN_FACET_TRIANGLES,
            large_facet_face_fraction: LARGE_FACET_FACE_FRACTION,
            geodesic_band_width: GEODESIC_BAND_WIDTH,
            corner_enrichment: CLASS_CORNER_ENRICHMENT,
        }
    }
}
