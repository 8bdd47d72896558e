//! The H5MD view (`vesica::format::h5md::add_h5md_view`) of a tempering run made here:
//! the vesica layout stays bit for bit as it was, the view is replaced whole when added
//! again, and python/tests/check_h5md.py checks it against the H5MD 1.1 rules with
//! h5py (and MDAnalysis where installed). The Python part is skipped, with a message,
//! only when python3 is missing.

use crate::common::*;
use std::path::Path;

use vesica::format::h5md::{add_h5md_view, remove_h5md_view, H5MD_GROUPS};

/// One at a time: a child spawned by one test would inherit HDF5 files (and their
/// locks) that another test has open in this process.
static SERIAL: Serial = Serial::new();

fn make_run(dir: &Path) -> std::path::PathBuf {
    run_scene(dir, "t.toml", &Scene::tempering(), "t.h5")
}

#[test]
fn the_view_adds_only_its_groups_and_is_replaced_whole() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    // `vesica run` added a view at the end: take it away to start from the plain layout.
    {
        let f = hdf5::File::open_rw(&h5).unwrap();
        assert!(
            f.group("h5md").is_ok(),
            "a complete run holds the H5MD view"
        );
        remove_h5md_view(&f).unwrap();
    }
    let before = datasets(&h5);
    {
        let f = hdf5::File::open_rw(&h5).unwrap();
        add_h5md_view(&f, Some("A. Tester")).unwrap();
        // Added again (as after a resumed run grew): replaced, not duplicated.
        add_h5md_view(&f, Some("A. Tester")).unwrap();
    }
    let after = datasets(&h5);
    let view = |name: &str| {
        H5MD_GROUPS
            .iter()
            .any(|g| name.starts_with(&format!("/{g}/")))
    };
    let kept: Vec<_> = after.iter().filter(|d| !view(&d.0)).cloned().collect();
    assert_eq!(kept.len(), before.len(), "only view datasets were added");
    for (a, b) in before.iter().zip(&kept) {
        assert_eq!(a.0, b.0);
        assert!(a.1 == b.1, "{} changed", a.0);
    }
    // The view reads the same bytes as the slices it maps.
    let f = hdf5::File::open(&h5).unwrap();
    let pos: Vec<f64> = f.dataset("frames/positions").unwrap().read_raw().unwrap();
    let shape = f.dataset("frames/positions").unwrap().shape();
    let (k, r, n) = (shape[0], shape[1], shape[2]);
    assert_eq!(r, 4);
    for slot in 0..r {
        let v = f
            .dataset(&format!("particles/slot{slot}/position/value"))
            .unwrap();
        assert_eq!(v.shape(), vec![k, n, 3]);
        let got: Vec<f64> = v.read_raw().unwrap();
        let want: Vec<f64> = (0..k)
            .flat_map(|i| {
                let row = (i * r + slot) * n * 3;
                pos[row..row + n * 3].to_vec()
            })
            .collect();
        assert_eq!(got, want, "slot {slot}");
    }
    let total: Vec<f64> = f
        .dataset("observables/slot2/total/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let e: Vec<f64> = f
        .dataset("samples/energy/total")
        .unwrap()
        .read_raw()
        .unwrap();
    assert_eq!(
        total,
        e.iter().skip(2).step_by(r).copied().collect::<Vec<_>>()
    );
    drop(f);
    // Removing it restores the file's own layout.
    {
        let f = hdf5::File::open_rw(&h5).unwrap();
        remove_h5md_view(&f).unwrap();
    }
    assert_same_datasets_list(&before, &datasets(&h5));
}

fn assert_same_datasets_list(a: &[(String, Vec<u8>)], b: &[(String, Vec<u8>)]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.0, y.0);
        assert!(x.1 == y.1, "{} differs", x.0);
    }
}

#[test]
fn the_view_follows_the_h5md_rules_and_mdanalysis_reads_it() {
    let _serial = SERIAL.hold();
    if !crate::common::command("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        eprintln!("SKIPPED: python3 is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    {
        let f = hdf5::File::open_rw(&h5).unwrap();
        add_h5md_view(&f, None).unwrap();
    }
    let o = crate::common::command("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("python/tests/check_h5md.py"))
        .arg(&h5)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "check_h5md.py: {out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains(" passed, 0 failed"), "{out}");
    println!("{out}");
}

#[test]
fn a_file_without_the_vesica_series_gets_no_partial_view() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    {
        let f = hdf5::File::open_rw(&h5).unwrap();
        f.unlink("samples/temperature").unwrap();
        let e = add_h5md_view(&f, None).unwrap_err().to_string();
        assert!(e.contains("samples/temperature"), "{e}");
        for g in H5MD_GROUPS {
            assert!(!f.link_exists(g), "{g} left behind");
        }
    }
}
