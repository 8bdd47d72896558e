//! Readers from outside, where installed: python3's xml.etree parses every XML file
//! written, meshio reads PLY, .vtu and legacy .vtk (each skipped with a notice without).

use std::path::{Path, PathBuf};

use super::{Conf, Truth};

fn python_has(module: &str) -> bool {
    crate::common::command("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Every file parses with python's xml.etree (skipped with a notice without python3).
pub(super) fn python_xml_check(files: &[PathBuf]) {
    if !python_has("xml.etree.ElementTree") {
        println!("notice: python3 not available: skipped the xml.etree check");
        return;
    }
    let out = crate::common::command("python3")
        .args([
            "-c",
            "import sys, xml.etree.ElementTree as ET\nfor p in sys.argv[1:]: ET.parse(p)",
        ])
        .args(files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "xml.etree: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// meshio's reading of an exported file (PLY, .vtu, legacy .vtk) against the stored
/// configuration: points bit for bit, triangles, type and defect point data (skipped
/// with a notice when meshio is not installed).
pub(super) fn meshio_check(file: &Path, t: &Truth, c: &Conf) {
    if !python_has("meshio") {
        println!(
            "notice: python3 meshio not available: skipped the meshio check of {}",
            file.display()
        );
        return;
    }
    let script = "import sys, json, meshio\n\
        m = meshio.read(sys.argv[1])\n\
        print(json.dumps({'points': m.points.tolist(), \
        'triangles': m.cells_dict['triangle'].tolist(), \
        'data': {k: v.ravel().tolist() for k, v in m.point_data.items()}}))";
    let out = crate::common::command("python3")
        .args(["-c", script])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "meshio: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points: Vec<f64> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    assert_eq!(points, c.x, "meshio: points");
    let tri: Vec<i64> = v["triangles"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|x| x.as_i64().unwrap()))
        .collect();
    let stored: Vec<i64> = t.triangles.iter().map(|&v| v as i64).collect();
    assert_eq!(tri, stored, "meshio: triangles");
    let types: Vec<i64> = v["data"]["type"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as i64)
        .collect();
    let want: Vec<i64> = c.types.iter().map(|&v| v as i64).collect();
    assert_eq!(types, want, "meshio: type");
    let defect: Vec<i64> = v["data"]["defect"]
        .as_array()
        .unwrap_or_else(|| panic!("meshio: no defect point data in {}", file.display()))
        .iter()
        .map(|x| x.as_f64().unwrap() as i64)
        .collect();
    assert_eq!(defect, t.defect_flags(), "meshio: defect");
    println!("meshio read {} and agrees", file.display());
}
