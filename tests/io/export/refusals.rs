//! What export refuses, each in one line naming the file and writing nothing: bad
//! files, bad slots and frames, bad output names and places, existing outputs (replaced
//! only with force), and a failure midway through a series leaving no file.

use std::collections::BTreeSet;
use std::path::Path;

use super::export_ascii as export;
use super::ply::read_ply;
use super::vtk::read_vtp;
use super::*;
use vesica::export::Format;

#[test]
fn bad_files_and_bad_indices_are_one_line_refusals_that_write_nothing() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let outdir = dir.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    let out = outdir.join("x.vtp");
    let e = |h5: &Path, f: Format, o: &Path, slot, frame, all| {
        export(h5, f, o, slot, frame, all, false)
    };

    let missing = dir.path().join("nope.h5");
    refused(
        e(&missing, Format::Vtk, &out, 0, None, false),
        &missing,
        "cannot read",
    );
    let junk = dir.path().join("junk.h5");
    std::fs::write(&junk, "not hdf5\n").unwrap();
    refused(
        e(&junk, Format::Ply, &out, 0, None, false),
        &junk,
        "not an HDF5 file",
    );
    let other = dir.path().join("other.h5");
    hdf5::File::create(&other)
        .unwrap()
        .create_group("mesh")
        .unwrap();
    refused(
        e(&other, Format::Vtk, &out, 0, None, false),
        &other,
        "not a vesica file",
    );
    let other2 = dir.path().join("other2.h5");
    {
        let f = hdf5::File::create(&other2).unwrap();
        vesica::os::h5::attr_str(&f, "format", "something-else").unwrap();
    }
    refused(
        e(&other2, Format::Vtk, &out, 0, None, false),
        &other2,
        "not a vesica file",
    );

    refused(
        e(&h5, Format::Vtk, &out, 2, None, false),
        &h5,
        "no slot 2: the file has 2 slot(s)",
    );
    refused(
        e(&h5, Format::Ply, &out, 5, Some(0), false),
        &h5,
        "no slot 5",
    );
    refused(e(&h5, Format::Vtk, &out, 9, None, true), &h5, "no slot 9");
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(5), false),
        &h5,
        "no frame 5: the file stores 5 frame(s)",
    );
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(-6), false),
        &h5,
        "no frame -6",
    );
    refused(
        e(&h5, Format::Vtk, &out, 0, Some(1), true),
        &h5,
        "exclude each other",
    );

    // Output names.
    let vtk = outdir.join("x.obj");
    refused(
        e(&h5, Format::Vtk, &vtk, 0, None, false),
        &vtk,
        "name the output NAME.vtp",
    );
    refused(
        e(&h5, Format::Vtk, &vtk, 0, None, true),
        &vtk,
        "name the output NAME.pvd",
    );
    let x = outdir.join("x.vtp");
    refused(
        e(&h5, Format::Xdmf, &x, 0, None, false),
        &x,
        "name the output NAME.xdmf",
    );
    refused(
        e(&h5, Format::Xdmf, &outdir.join("x.xdmf"), 0, Some(0), false),
        &h5,
        "drop --frame",
    );
    let txt = outdir.join("x.txt");
    refused(e(&h5, Format::Ply, &txt, 0, None, false), &txt, "NAME.ply");
    let nowhere = dir.path().join("no_such_dir").join("x.vtp");
    refused(
        e(&h5, Format::Vtk, &nowhere, 0, None, false),
        &nowhere,
        "cannot write",
    );
    let nowhere_series = dir.path().join("no_such_dir").join("t.pvd");
    let first = dir.path().join("no_such_dir").join("t_0000.vtp");
    refused(
        e(&h5, Format::Vtk, &nowhere_series, 0, None, true),
        &first,
        "cannot write",
    );
    let a_dir = outdir.join("d.ply");
    std::fs::create_dir(&a_dir).unwrap();
    refused(
        export(&h5, Format::Ply, &a_dir, 0, None, false, true),
        &a_dir,
        "is a directory",
    );
    std::fs::remove_dir(&a_dir).unwrap();

    // A run that is not complete has no final state, but its frames export.
    let running = copy_run(&h5, dir.path(), "running.h5");
    {
        let f = hdf5::File::open_rw(&running).unwrap();
        vesica::os::h5::attr_str(&f, "status", "running").unwrap();
    }
    refused(
        e(&running, Format::Vtk, &out, 0, None, false),
        &running,
        "not complete",
    );
    // No frames stored.
    let empty = copy_run(&h5, dir.path(), "empty.h5");
    {
        let f = hdf5::File::open_rw(&empty).unwrap();
        f.dataset("frames/positions")
            .unwrap()
            .resize([0, 2, 132, 3])
            .unwrap();
        f.dataset("frames/types")
            .unwrap()
            .resize([0, 2, 132])
            .unwrap();
        f.dataset("frames/step").unwrap().resize([0]).unwrap();
    }
    refused(
        e(&empty, Format::Vtk, &out, 0, Some(0), false),
        &empty,
        "no frames stored",
    );
    refused(
        e(&empty, Format::Ply, &out, 0, None, true),
        &empty,
        "no frames stored",
    );

    assert!(files_in(&outdir).is_empty(), "{:?}", files_in(&outdir));
    assert!(!dir.path().join("no_such_dir").exists());

    let t = Truth::read(&h5);
    let last = outdir.join("last.ply");
    export(&running, Format::Ply, &last, 1, Some(-1), false, false).unwrap();
    check(
        &read_ply(&last),
        &t,
        &t.frame(4, 1),
        "last frame of an incomplete run",
    );
}

#[test]
fn existing_outputs_are_refused_without_force_and_replaced_with_it() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    let t = Truth::read(&h5);
    let out = dir.path().join("a.vtp");
    export(&h5, Format::Vtk, &out, 0, None, false, false).unwrap();
    let before = std::fs::read(&out).unwrap();
    refused(
        export(&h5, Format::Vtk, &out, 1, None, false, false),
        &out,
        "already exists",
    );
    assert_eq!(std::fs::read(&out).unwrap(), before, "untouched");
    export(&h5, Format::Vtk, &out, 1, None, false, true).unwrap();
    check(
        &read_vtp(&out),
        &t,
        &t.final_conf(1),
        "a.vtp replaced by slot 1",
    );

    // A series: one existing frame file blocks the whole export.
    let sd = dir.path().join("series");
    std::fs::create_dir(&sd).unwrap();
    let blocker = sd.join("traj_0002.vtp");
    std::fs::write(&blocker, "keep me").unwrap();
    refused(
        export(&h5, Format::Vtk, &sd.join("traj.pvd"), 0, None, true, false),
        &blocker,
        "already exists",
    );
    assert_eq!(files_in(&sd), BTreeSet::from(["traj_0002.vtp".to_string()]));
    assert_eq!(std::fs::read_to_string(&blocker).unwrap(), "keep me");
    // An existing collection file blocks it too.
    std::fs::remove_file(&blocker).unwrap();
    let pvd = sd.join("traj.pvd");
    std::fs::write(&pvd, "old").unwrap();
    refused(
        export(&h5, Format::Vtk, &sd.join("traj"), 0, None, true, false),
        &pvd,
        "already exists",
    );
    assert_eq!(files_in(&sd).len(), 1);
    std::fs::write(&blocker, "keep me").unwrap();
    let written = export(&h5, Format::Vtk, &pvd, 0, None, true, true).unwrap();
    assert_eq!(written.len(), t.k() + 1);
    check(
        &read_vtp(&blocker),
        &t,
        &t.frame(2, 0),
        "traj_0002.vtp replaced",
    );
    assert_eq!(files_in(&sd).len(), t.k() + 1);
}

#[test]
fn a_failure_midway_through_a_series_leaves_no_file() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let h5 = make_run(dir.path());
    // Frame 3 of slot 0 gets a NaN at vertex 5: frames 0..2 are written first.
    let bad = copy_run(&h5, dir.path(), "nan.h5");
    {
        let f = hdf5::File::open_rw(&bad).unwrap();
        let ds = f.dataset("frames/positions").unwrap();
        let mut x: Vec<f64> = ds.read_raw().unwrap();
        x[((3 * 2) * 132 + 5) * 3 + 1] = f64::NAN;
        ds.write_raw(&x).unwrap();
    }
    for format in [Format::Vtk, Format::Ply] {
        let sd = dir.path().join(format!("{format:?}"));
        std::fs::create_dir(&sd).unwrap();
        let msg = refused(
            export(&bad, format, &sd.join("traj"), 0, None, true, false),
            &bad,
            "frame 3 (step 225) of slot 0: vertex 5 has a non-finite coordinate",
        );
        assert!(files_in(&sd).is_empty(), "{msg}: left {:?}", files_in(&sd));
        // The same frame alone is refused; slot 1 is intact and exports.
        refused(
            export(&bad, format, &sd.join("one"), 0, Some(3), false, false),
            &bad,
            "non-finite",
        );
        assert!(files_in(&sd).is_empty());
        let ok = export(&bad, format, &sd.join("traj"), 1, None, true, false).unwrap();
        assert_eq!(files_in(&sd).len(), ok.len());
    }
}
