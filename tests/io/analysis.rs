//! Shape analysis on constructed shapes with known answers, and on a shell annealed
//! through the command line, stored in and read back from its file.

use std::path::Path;

use rand::{Rng, SeedableRng};
use vesica::analysis::{analyze, AnalysedRun, Report};
use vesica::format::analysis::{analyze_file, read_report};
use vesica::mesh::{Mesh, Vec3};

/// A child run spawned while another test has an HDF5 file open here would inherit its
/// lock (HDF5 opens without close-on-exec): the tests touching files run one at a time.
static SERIAL: crate::common::Serial = crate::common::Serial::new();

fn info() -> AnalysedRun {
    AnalysedRun::default()
}

/// The projected icosadeltahedron: a sphere up to the lattice.
#[test]
fn sphere_is_a_sphere() {
    for (p, q) in [(6, 3), (12, 3)] {
        let mesh = Mesh::icosadeltahedron(p, q);
        let r = analyze(&mesh, &mesh.positions, &[], &info());
        assert_eq!(r.shape_class, "sphere", "({p},{q}): {}", r.class_reason);
        assert!(r.asphericity < 1e-6, "A = {}", r.asphericity);
        assert!((r.mean_radius - mesh.radius).abs() < 1e-9 * mesh.radius);
        for d in &r.defect_radius_ratio {
            assert!((d - 1.0).abs() < 1e-6, "defect at {d} <R>");
        }
        // Volume and area close to the sphere's (the triangles are chords).
        let (rr, pi) = (r.mean_radius, std::f64::consts::PI);
        assert!(
            (r.area / (4.0 * pi * rr * rr) - 1.0).abs() < 0.01,
            "area {}",
            r.area
        );
        assert!((r.volume / (4.0 / 3.0 * pi * rr.powi(3)) - 1.0).abs() < 0.015);
        assert!((r.reduced_volume - 1.0).abs() < 0.003);
        // Angles: all near the sphere angle, nothing bent, no ridges, no corners; the
        // whole smooth shell is one facet.
        assert_eq!(r.dihedral_counts.iter().sum::<u64>(), r.n_edges);
        assert_eq!(r.dihedral_counts.len() + 1, r.dihedral_bin_edges_deg.len());
        assert!((r.dihedral_mean_deg / r.sphere_angle_deg - 1.0).abs() < 0.02);
        assert!(r.dihedral_max_deg < 1.2 * r.sphere_angle_deg);
        assert_eq!(r.bent_threshold_from, "default");
        assert_eq!(r.bent_fraction, 0.0);
        assert_eq!(r.inverted_fraction, 0.0);
        assert_eq!(r.ridge_edges, 0);
        assert_eq!(r.ridge_count, 0);
        assert_eq!(r.defects_at_corners, 0);
        assert_eq!(r.facet_count, 1);
        assert_eq!(r.facet_sizes, vec![r.n_triangles]);
        assert!((r.mean_curvature_ratio - 1.0).abs() < 0.01);
        assert_eq!(r.geodesic_pairs, 30);
        // Invariant under translation and rotation (not scale: A is a ratio anyway).
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let moved: Vec<Vec3> = mesh
            .positions
            .iter()
            .map(|v| rot * v + Vec3::new(5.0, -3.0, 40.0))
            .collect();
        let r2 = analyze(&mesh, &moved, &[], &info());
        assert_eq!(r2.shape_class, "sphere");
        assert!((r2.asphericity - r.asphericity).abs() < 1e-9);
        assert!((r2.volume - r.volume).abs() < 1e-9 * r.volume);
    }
}

/// The (6,0) triangulation left on the flat faces of an icosahedron: 20 faces of 36
/// triangles, 30 straight ridges of 6 edges at the exact dihedral angle, 12 corners.
/// A round shell made of small flat facets (the (18,10) lattice pushed radially onto the
/// 320 planes tangent at the face centres of a (4,0) icosadeltahedron) is nearly as
/// round as a sphere by the asphericity, but it has a ridge network: not a sphere.
#[test]
fn faceted_round_shell_is_not_a_sphere() {
    let mesh = Mesh::icosadeltahedron(18, 10);
    let coarse = Mesh::icosadeltahedron(4, 0);
    let planes: Vec<(Vec3, f64)> = coarse
        .triangles
        .iter()
        .map(|t| {
            let c = (coarse.positions[t[0] as usize]
                + coarse.positions[t[1] as usize]
                + coarse.positions[t[2] as usize])
                / 3.0;
            (c.normalize(), c.norm() / coarse.radius)
        })
        .collect();
    // The boundary of the intersection of the half-spaces n.x <= d along each ray.
    let faceted: Vec<Vec3> = mesh
        .positions
        .iter()
        .map(|v| {
            let u = v.normalize();
            let t = planes
                .iter()
                .filter(|(n, _)| n.dot(&u) > 0.0)
                .map(|(n, d)| d / n.dot(&u))
                .fold(f64::INFINITY, f64::min);
            u * t * mesh.radius
        })
        .collect();
    let r = analyze(&mesh, &faceted, &[], &info());
    assert!(
        r.asphericity < 5e-5,
        "A = {:e}: the test needs a round shell",
        r.asphericity
    );
    assert!(
        r.ridge_length > 0.5 * r.geodesic_length,
        "ridges {} of {}",
        r.ridge_length,
        r.geodesic_length
    );
    assert!(r.mean_curvature_ratio < 3.0);
    assert_eq!(r.shape_class, "irregular polyhedron", "{}", r.class_reason);
}

#[test]
fn flat_icosahedron_is_sharp() {
    let mesh = Mesh::icosadeltahedron_flat(6, 0);
    let r = analyze(&mesh, &mesh.positions, &[], &info());
    assert_eq!(r.shape_class, "sharp icosahedron", "{}", r.class_reason);
    // Facets: exactly 20 of equal size, covering the shell.
    assert_eq!(r.facet_count, 20);
    assert_eq!(r.large_facet_count, 20);
    assert_eq!(r.facet_sizes, vec![36; 20]);
    assert!((r.facet_area_fraction_top20 - 1.0).abs() < 1e-12);
    // Ridges: the 180 edges on the icosahedron's 30 edges, bent by 180 - 138.19 deg.
    // They meet at the corners, so they form ONE connected network; cut at the 12
    // junctions (the corners) they are 30 segments of 6 edges.
    let exterior = 180.0 - (-(5f64.sqrt()) / 3.0).acos().to_degrees();
    assert!(
        (r.dihedral_max_deg - exterior).abs() < 1e-6,
        "{}",
        r.dihedral_max_deg
    );
    assert_eq!(r.ridge_edges, 180);
    assert_eq!(r.ridge_count, 1);
    assert_eq!(r.ridge_segments, 30);
    assert_eq!(r.ridge_junctions, 12);
    assert_eq!(r.ridge_junctions_off_defects, 0);
    assert!((r.ridge_length - 180.0 * r.mean_edge_length).abs() < 1e-6);
    assert_eq!(r.ridge_on_geodesics, 1.0);
    assert_eq!(r.geodesic_ridge_coverage, 1.0);
    assert_eq!(r.dihedral_counts[41], 180);
    assert_eq!(r.dihedral_counts[0], r.n_edges - 180);
    // Every defect at a corner: all the Gaussian curvature (60 deg each) is there, and
    // they are the farthest vertices from the centre.
    assert_eq!(r.defects_at_corners, 12);
    assert!((r.defect_curvature_fraction - 1.0).abs() < 1e-9);
    for d in &r.defect_deficit_deg {
        assert!((d - 60.0).abs() < 1e-9, "deficit {d}");
    }
    let c = vesica::mesh::centroid(&mesh.positions);
    let farthest = mesh
        .positions
        .iter()
        .map(|v| (v - c).norm())
        .fold(0.0, f64::max);
    for &ratio in &r.defect_radius_ratio {
        assert!((ratio * r.mean_radius - farthest).abs() < 1e-9);
    }
    // Icosahedron of edge a = 6 (mean edge length 1 after scaling, up to the spread).
    assert!(
        (r.reduced_volume - 0.9103).abs() < 5e-4,
        "{}",
        r.reduced_volume
    );
    assert!((r.mean_curvature_ratio - 1.0496).abs() < 2e-3);
    assert!(r.corner_sharpness > 5.5);
}

/// Facets use only all-type-0 triangles on a shell with several types.
#[test]
fn facets_skip_soft_triangles() {
    let mesh = Mesh::icosadeltahedron_flat(6, 0);
    // A vertex in the middle of a face (degree 6, far from the corners).
    let v = (0..mesh.n_vertices())
        .max_by(|&a, &b| {
            let d = |i: usize| {
                mesh.defects
                    .iter()
                    .map(|&k| (mesh.positions[i] - mesh.positions[k as usize]).norm())
                    .fold(f64::INFINITY, f64::min)
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let mut types = vec![0u8; mesh.n_vertices()];
    types[v] = 1;
    let r = analyze(&mesh, &mesh.positions, &types, &info());
    assert!(r.facet_type0_only);
    assert_eq!(r.facet_count, 20);
    assert_eq!(r.facet_sizes.iter().sum::<u64>(), 720 - 6);
    assert_eq!(r.facet_sizes[19], 30);
    let plain = analyze(&mesh, &mesh.positions, &[], &info());
    assert!(!plain.facet_type0_only);
}

/// A sphere with large seeded random displacements (half an edge length per
/// component): rough everywhere, folded in places.
#[test]
fn noisy_shell_is_crumpled() {
    let _serial = SERIAL.hold();
    let mesh = Mesh::icosadeltahedron(12, 3);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let amp = 0.5;
    let x: Vec<Vec3> = mesh
        .positions
        .iter()
        .map(|v| {
            v + Vec3::new(
                rng.random_range(-amp..amp),
                rng.random_range(-amp..amp),
                rng.random_range(-amp..amp),
            )
        })
        .collect();
    let r = analyze(&mesh, &x, &[], &info());
    assert_eq!(r.shape_class, "crumpled", "{}", r.class_reason);
    assert!(r.mean_curvature_ratio > 5.0, "{}", r.mean_curvature_ratio);
    assert!(r.inverted_fraction > 0.0);
    assert!(r.concave_fraction > 0.3);
    assert_eq!(r.large_facet_count, 0);
    // The total Gaussian curvature is topological: 720 degrees whatever the shape.
    let total: f64 = vesica::analysis::angle_deficits_deg(&mesh, &x).iter().sum();
    assert!((total - 720.0).abs() < 1e-6, "{total}");

    // Stored in a bare HDF5 file and read back, empty facet list included.
    assert!(r.facet_sizes.is_empty());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bare.h5");
    hdf5::File::create(&path).unwrap();
    vesica::format::analysis::write_report(&path, &r).unwrap();
    assert_eq!(read_report(&path, 0).unwrap(), r);
}

/// A buckled (6,3) shell: an anneal at fvk 3500 to T = 0.
fn scene() -> crate::common::Scene {
    crate::common::Scene::new()
        .seed(3)
        .mesh(6, 3)
        .material(2.0, 3500.0)
        .set("energy.bend", "seung-nelson")
        .set("sampler.kind", "anneal")
        .sweeps(20_000)
        .step(0.05)
        .schedule("linear", 1e-3, 0.0)
        .sample_every(1000)
        .frame_every(20_000)
}

fn anneal(dir: &Path) -> std::path::PathBuf {
    crate::common::run_scene(dir, "ico.toml", &scene(), "ico.h5")
}

/// A (6,3) shell annealed at gamma = 3500 through the CLI is an icosahedron; the
/// analysis written to /analysis/slot0 reads back to the same report, and writing again
/// replaces it.
#[test]
fn annealed_file_round_trip() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let file = anneal(dir.path());

    let r = analyze_file(&file, 0, true).unwrap();
    assert!(
        r.shape_class.ends_with("icosahedron"),
        "{}: {}",
        r.shape_class,
        r.class_reason
    );
    assert_eq!(r.gamma, Some(3500.0));
    assert_eq!(r.bend, "seung-nelson");
    assert_eq!(r.theta_c_deg, None);
    assert_eq!((r.mesh_p, r.mesh_q, r.n_vertices), (6, 3, 632));
    assert_eq!(r.defects_at_corners, 12);
    assert!(r.asphericity > 5e-4, "A = {}", r.asphericity);
    assert!(r.defect_radius_ratio_mean > 1.05);
    assert_eq!(r.ridge_junctions_off_defects, 0);

    // Read back: the same numbers, bit for bit.
    let back = read_report(&file, 0).unwrap();
    assert_eq!(back, r);

    // The layout h5py sees: a group per slot, scalars as attributes, vectors as datasets.
    {
        let f = hdf5::File::open(&file).unwrap();
        let g = f.group("analysis/slot0").unwrap();
        let class: hdf5::types::VarLenUnicode =
            g.attr("shape_class").unwrap().read_scalar().unwrap();
        assert_eq!(class.as_str(), r.shape_class);
        let a: f64 = g.attr("asphericity").unwrap().read_scalar().unwrap();
        assert_eq!(a, r.asphericity);
        assert_eq!(g.dataset("defect_positions").unwrap().shape(), vec![12, 3]);
        assert_eq!(g.dataset("dihedral_counts").unwrap().shape(), vec![180]);
        assert!(g.attr("theta_c_deg").is_err(), "None fields are left out");
        // The run's own records are untouched.
        let status = crate::common::attr_text(&f, "status");
        assert_eq!(status, "complete");
    }

    // Again: the group is replaced, not duplicated, and reading without writing agrees.
    let again = analyze_file(&file, 0, true).unwrap();
    assert_eq!(again, r);
    assert_eq!(read_report(&file, 0).unwrap(), r);
    let f = hdf5::File::open(&file).unwrap();
    assert_eq!(
        f.group("analysis").unwrap().member_names().unwrap(),
        vec!["slot0"]
    );
    drop(f);
    assert_eq!(analyze_file(&file, 0, false).unwrap(), r);

    // JSON carries the same fields.
    let json: serde_json::Value = serde_json::to_value(&r).unwrap();
    assert_eq!(json["shape_class"], r.shape_class);
    assert_eq!(
        json["facet_sizes"].as_array().unwrap().len(),
        r.facet_sizes.len()
    );
    let from_json: Report = serde_json::from_value(json).unwrap();
    assert_eq!(from_json, r);
    assert!(r.to_string().contains(&r.shape_class));

    // A slot that does not exist, and a file that is not a vesica file.
    assert!(analyze_file(&file, 1, false).is_err());
    let junk = dir.path().join("junk.h5");
    std::fs::write(&junk, b"not hdf5").unwrap();
    assert!(analyze_file(&junk, 0, false).is_err());
}

/// An icosahedron whose facet counts are not its 20 faces says, under the facets, what a
/// user expecting 20 should read; one with exactly 20 and a sphere say nothing.
#[test]
fn facet_counts_other_than_twenty_get_a_note() {
    let flat = Mesh::icosadeltahedron_flat(6, 0);
    let r = analyze(&flat, &flat.positions, &[], &info());
    assert_eq!((r.facet_count, r.large_facet_count), (20, 20));
    assert_eq!(r.facet_note(), None);
    assert!(!r.to_string().contains("note:"));
    let round = Mesh::icosadeltahedron(6, 3);
    let s = analyze(&round, &round.positions, &[], &info());
    assert_eq!(s.shape_class, "sphere");
    assert_eq!(s.facet_note(), None);

    // runs/quickstart.toml cut to 2 000 sweeps: a sharp icosahedron whose creases also
    // enclose tens of small regions (facet_count far from 20).
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("q.h5");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("runs/quickstart.toml");
    crate::common::Run::new(&scene)
        .output(&out)
        .set("sampler.sweeps", 2000)
        .ok();
    let r = analyze_file(&out, 0, false).unwrap();
    assert!(r.shape_class.ends_with("icosahedron"), "{}", r.shape_class);
    assert!(r.facet_count > 30, "{}", r.facet_count);
    let text = String::from_utf8(crate::common::run_ok(&["analyze", out.to_str().unwrap()]).stdout)
        .unwrap();
    // Wrapped to lines of at most 88 columns under its first word; read as one.
    let lines: Vec<&str> = text.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with("    note: "))
        .unwrap();
    assert!(lines[at].len() <= 88 && lines[at + 1].starts_with("          "));
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    let want = format!(
        "note: an icosahedron has 20 faces: read large_facet_count ({}), not facet_count ({})",
        r.large_facet_count, r.facet_count
    );
    assert!(text.contains(&want), "{text}");
    assert!(
        text.contains(&format!("corner_sharpness {:.2}", r.corner_sharpness)),
        "{text}"
    );
    // The note sits under the facets line.
    let facets = text.find(" facets (").unwrap();
    assert!(text.find("note:").unwrap() > facets);
}
