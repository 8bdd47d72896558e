//! VTK export read back exactly: XML PolyData (.vtp) of the final state and of single
//! frames, .pvd series with the steps as timesteps, UnstructuredGrid (.vtu) and legacy
//! ASCII .vtk, each with a reader of its own below.

use std::path::{Path, PathBuf};

use super::export_ascii as export;
use super::outside_readers::{meshio_check, python_xml_check};
use super::xml::parse_xml;
use super::*;
use vesica::export::Format;

pub(super) fn read_vtp(file: &Path) -> Parsed {
    read_vtk_xml(file, false)
}

fn read_vtu(file: &Path) -> Parsed {
    read_vtk_xml(file, true)
}

/// XML PolyData or (`unstructured`) UnstructuredGrid with triangle cells.
fn read_vtk_xml(file: &Path, unstructured: bool) -> Parsed {
    let text = std::fs::read_to_string(file).unwrap();
    let root = parse_xml(&text);
    assert_eq!(root.name, "VTKFile");
    let kind = if unstructured {
        "UnstructuredGrid"
    } else {
        "PolyData"
    };
    assert_eq!(root.attr("type"), kind);
    let poly = root.one(kind);
    let piece = poly.one("Piece");
    let n: usize = piece.attr("NumberOfPoints").parse().unwrap();
    let f: usize = if unstructured {
        piece.attr("NumberOfCells").parse().unwrap()
    } else {
        for k in ["NumberOfVerts", "NumberOfLines", "NumberOfStrips"] {
            assert_eq!(piece.attr(k), "0");
        }
        piece.attr("NumberOfPolys").parse().unwrap()
    };
    let points = piece.one("Points").one("DataArray");
    assert_eq!(points.attr("NumberOfComponents"), "3");
    assert_eq!(points.attr("type"), "Float64");
    let x: Vec<f64> = points.numbers();
    assert_eq!(x.len(), 3 * n, "{}: Points", file.display());
    let polys = piece.one(if unstructured { "Cells" } else { "Polys" });
    let connectivity: Vec<i64> = polys.array("connectivity").numbers();
    let offsets: Vec<i64> = polys.array("offsets").numbers();
    if unstructured {
        let types: Vec<i64> = polys.array("types").numbers();
        assert_eq!(types, vec![5; f], "every cell a VTK_TRIANGLE (5)");
    }
    assert_eq!(offsets.len(), f);
    assert_eq!(connectivity.len() as i64, *offsets.last().unwrap());
    for (i, o) in offsets.iter().enumerate() {
        assert_eq!(*o, 3 * (i as i64 + 1), "every cell a triangle");
    }
    let pd = piece.one("PointData");
    let int_array = |name: &str| -> Vec<i64> {
        let a = pd.array(name);
        assert!(a.attr("type").starts_with("Int") || a.attr("type").starts_with("UInt"));
        let v: Vec<i64> = a.numbers();
        assert_eq!(v.len(), n, "PointData {name}");
        v
    };
    let types = int_array("type");
    let defect = int_array("defect");
    let distance: Vec<f64> = pd.array("distance").numbers();
    let time = poly.all("FieldData").first().map(|fd| {
        let a = fd.array("TimeValue");
        let v: Vec<f64> = a.numbers();
        assert_eq!(v.len(), 1);
        v[0]
    });
    Parsed {
        x,
        triangles: connectivity,
        types,
        defect,
        distance,
        time,
    }
}

// ---------------------------------------------------------------------------------
// A small legacy VTK reader (ASCII, UNSTRUCTURED_GRID of triangles, POINT_DATA scalars)

fn read_legacy_vtk(file: &Path) -> Parsed {
    let text = std::fs::read_to_string(file).unwrap();
    let mut lines = text.lines();
    let version = lines.next().unwrap();
    assert!(
        version.starts_with("# vtk DataFile Version "),
        "{version:?}"
    );
    let header = lines.next().unwrap();
    assert!(header.len() <= 256, "header line of {} bytes", header.len());
    assert_eq!(lines.next(), Some("ASCII"));
    assert_eq!(lines.next(), Some("DATASET UNSTRUCTURED_GRID"));
    let mut tok = lines.flat_map(|l| l.split_whitespace());
    let mut next = || tok.next().expect("file ends early").to_string();
    let word = |want: &str, next: &mut dyn FnMut() -> String| {
        let w = next();
        assert_eq!(w, want);
    };
    word("POINTS", &mut next);
    let n: usize = next().parse().unwrap();
    assert_eq!(next(), "double");
    let x: Vec<f64> = (0..3 * n).map(|_| next().parse().unwrap()).collect();
    word("CELLS", &mut next);
    let f: usize = next().parse().unwrap();
    let size: usize = next().parse().unwrap();
    assert_eq!(size, 4 * f);
    let mut triangles = Vec::with_capacity(3 * f);
    for _ in 0..f {
        assert_eq!(next(), "3", "every cell a triangle");
        for _ in 0..3 {
            triangles.push(next().parse::<i64>().unwrap());
        }
    }
    word("CELL_TYPES", &mut next);
    assert_eq!(next().parse::<usize>().unwrap(), f);
    for _ in 0..f {
        assert_eq!(next(), "5", "VTK_TRIANGLE");
    }
    word("POINT_DATA", &mut next);
    assert_eq!(next().parse::<usize>().unwrap(), n);
    let scalars = |name: &str, ty: &str, next: &mut dyn FnMut() -> String| -> Vec<String> {
        assert_eq!(next(), "SCALARS");
        assert_eq!(next(), name);
        assert_eq!(next(), ty);
        assert_eq!(next(), "1");
        assert_eq!(next(), "LOOKUP_TABLE");
        assert_eq!(next(), "default");
        (0..n).map(|_| next()).collect()
    };
    let types = scalars("type", "int", &mut next);
    let defect = scalars("defect", "int", &mut next);
    let distance = scalars("distance", "double", &mut next);
    assert!(tok.next().is_none(), "data after POINT_DATA");
    Parsed {
        x,
        triangles,
        types: types.iter().map(|s| s.parse().unwrap()).collect(),
        defect: defect.iter().map(|s| s.parse().unwrap()).collect(),
        distance: distance.iter().map(|s| s.parse().unwrap()).collect(),
        time: None,
    }
}

// ---------------------------------------------------------------------------------
// Tests

#[test]
fn vtk_final_state_of_each_slot_reads_back_exactly() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    assert_eq!(t.r, 2);
    for slot in 0..t.r {
        let out = dir.path().join(format!("final{slot}.vtp"));
        let written = export(&h5, Format::Vtk, &out, slot, None, false, false).unwrap();
        assert_eq!(written, vec![out.clone()]);
        let p = read_vtp(&out);
        assert_eq!(p.time, Some(300.0));
        check(&p, &t, &t.final_conf(slot), &format!("final slot {slot}"));
        python_xml_check(&written);
    }
    // The two slots really differ (the check above is not vacuous about the slot).
    assert_ne!(t.final_conf(0).x, t.final_conf(1).x);
    // Without an extension, .vtp is added.
    let bare = dir.path().join("shape");
    let written = export(&h5, Format::Vtk, &bare, 0, None, false, false).unwrap();
    assert_eq!(written, vec![dir.path().join("shape.vtp")]);
    check(&read_vtp(&written[0]), &t, &t.final_conf(0), "shape.vtp");
}

#[test]
fn vtk_single_frames_by_positive_and_negative_index() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let k = t.k() as i64;
    assert_eq!(t.steps, vec![0, 75, 150, 225, 300]);
    for (f, index, slot) in [(1i64, 1usize, 0usize), (-1, 4, 1), (-k, 0, 0), (0, 0, 1)] {
        let out = dir.path().join(format!("frame_{f}_{slot}.vtp"));
        export(&h5, Format::Vtk, &out, slot, Some(f), false, false).unwrap();
        let p = read_vtp(&out);
        assert_eq!(p.time, Some(t.steps[index] as f64));
        check(
            &p,
            &t,
            &t.frame(index, slot),
            &format!("frame {f} slot {slot}"),
        );
    }
    // Frame 0 is the starting sphere, not the final state.
    assert_ne!(t.frame(0, 0).x, t.final_conf(0).x);
}

#[test]
fn vtk_all_frames_is_a_pvd_series_with_the_steps_as_timesteps() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let outdir = dir.path().join("series");
    std::fs::create_dir(&outdir).unwrap();
    for (slot, out) in [(0usize, outdir.join("traj.pvd")), (1, outdir.join("hot"))] {
        let written = export(&h5, Format::Vtk, &out, slot, None, true, false).unwrap();
        let stem = if slot == 0 { "traj" } else { "hot" };
        let mut expect: Vec<PathBuf> = (0..t.k())
            .map(|k| outdir.join(format!("{stem}_{k:04}.vtp")))
            .collect();
        let pvd = outdir.join(format!("{stem}.pvd"));
        expect.push(pvd.clone());
        assert_eq!(written, expect);
        python_xml_check(&written);

        let root = parse_xml(&std::fs::read_to_string(&pvd).unwrap());
        assert_eq!(root.name, "VTKFile");
        assert_eq!(root.attr("type"), "Collection");
        let sets = root.one("Collection").all("DataSet");
        assert_eq!(sets.len(), t.k(), "every frame listed");
        for (k, ds) in sets.iter().enumerate() {
            assert_eq!(
                ds.attr("timestep").parse::<f64>().unwrap(),
                t.steps[k] as f64
            );
            assert_eq!(ds.attr("part"), "0");
            let file = ds.attr("file");
            assert_eq!(file, format!("{stem}_{k:04}.vtp"));
            let p = read_vtp(&outdir.join(file));
            check(&p, &t, &t.frame(k, slot), &format!("{file} slot {slot}"));
        }
    }
    // Nothing else was left there (no temporaries).
    let names = files_in(&outdir);
    assert_eq!(names.len(), 2 * (t.k() + 1), "{names:?}");
}

#[test]
fn vtu_and_legacy_vtk_read_back_exactly_and_meshio_reads_them() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let vtu = dir.path().join("shape.vtu");
    assert_eq!(
        export(&h5, Format::Vtk, &vtu, 1, None, false, false).unwrap(),
        vec![vtu.clone()]
    );
    let p = read_vtu(&vtu);
    assert_eq!(p.time, Some(300.0));
    check(&p, &t, &t.final_conf(1), "shape.vtu");
    python_xml_check(std::slice::from_ref(&vtu));
    meshio_check(&vtu, &t, &t.final_conf(1));

    let vtk = dir.path().join("shape.vtk");
    export(&h5, Format::Vtk, &vtk, 0, Some(2), false, false).unwrap();
    check(&read_legacy_vtk(&vtk), &t, &t.frame(2, 0), "shape.vtk");
    let header = std::fs::read_to_string(&vtk).unwrap();
    assert!(
        header.lines().nth(1).unwrap().contains("step 150"),
        "the step is in the header line"
    );
    meshio_check(&vtk, &t, &t.frame(2, 0));

    // Series: .vtu frames with a .pvd collection; legacy frames without one.
    let outdir = dir.path().join("series");
    std::fs::create_dir(&outdir).unwrap();
    let written = export(
        &h5,
        Format::Vtk,
        &outdir.join("u.vtu"),
        1,
        None,
        true,
        false,
    )
    .unwrap();
    assert_eq!(written.len(), t.k() + 1);
    assert_eq!(written[t.k()], outdir.join("u.pvd"));
    let root = parse_xml(&std::fs::read_to_string(&written[t.k()]).unwrap());
    for (k, ds) in root.one("Collection").all("DataSet").iter().enumerate() {
        assert_eq!(ds.attr("file"), format!("u_{k:04}.vtu"));
        check(
            &read_vtu(&outdir.join(ds.attr("file"))),
            &t,
            &t.frame(k, 1),
            "u series",
        );
    }
    let written = export(
        &h5,
        Format::Vtk,
        &outdir.join("l.vtk"),
        0,
        None,
        true,
        false,
    )
    .unwrap();
    let expect: Vec<PathBuf> = (0..t.k())
        .map(|k| outdir.join(format!("l_{k:04}.vtk")))
        .collect();
    assert_eq!(written, expect, "legacy frames, no collection");
    for (k, f) in written.iter().enumerate() {
        check(&read_legacy_vtk(f), &t, &t.frame(k, 0), "l series");
    }
    meshio_check(&written[t.k() - 1], &t, &t.frame(t.k() - 1, 0));
}
