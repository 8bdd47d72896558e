//! The exports read by the programs they are for (python/tests/check_readers.py):
//! meshio (.vtu in every encoding, .ply binary and ASCII), the .vtp appended layout
//! decoded independently, ASE (extended XYZ, all frames and one), MDAnalysis (the H5MD
//! view through OUT.psf and OUT.slot<K>.h5md, both slots, and a run killed part-way),
//! gsd (vesica.to_gsd). Values are compared with the HDF5 datasets: bit for bit where
//! the format stores f64, to float32 where it stores that (MDAnalysis, GSD).
//!
//! Without python3 the test is skipped with a notice; a missing Python module fails it
//! under CI (scripts/setup.sh installs them) and is skipped with a notice elsewhere.

use std::path::Path;

use super::*;
use crate::common::{command, s, vesica, Run, KILL_AT};

fn export(h5: &Path, out: &Path, extra: &[&str]) {
    let o = vesica()
        .args(["export", s(h5), "-o", s(out)])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "export {extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn outside_readers_read_every_export_as_stored() {
    let _serial = SERIAL.hold();
    if !command("python3")
        .arg("-c")
        .arg("import h5py")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        println!("notice: python3 with h5py not available: skipped the outside readers");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let h5 = make_run(d);
    for (name, extra) in [
        ("bin", vec![]),
        ("b64", vec!["--encoding", "base64"]),
        ("zlib", vec!["--compress"]),
        ("b64zlib", vec!["--encoding", "base64", "--compress"]),
        ("ascii", vec!["--encoding", "ascii"]),
    ] {
        let mut vtu = vec!["--format", "vtk", "--slot", "1"];
        vtu.extend(&extra);
        export(&h5, &d.join(format!("{name}.vtu")), &vtu);
        if name != "ascii" {
            let mut vtp = vec!["--format", "vtk"];
            vtp.extend(&extra);
            export(&h5, &d.join(format!("{name}.vtp")), &vtp);
        }
    }
    export(&h5, &d.join("bin.ply"), &["--format", "ply", "--slot", "1"]);
    export(
        &h5,
        &d.join("ascii.ply"),
        &["--format", "ply", "--slot", "1", "--encoding", "ascii"],
    );
    export(
        &h5,
        &d.join("all.xyz"),
        &["--format", "xyz", "--slot", "1", "--all-frames"],
    );
    export(&h5, &d.join("final.xyz"), &["--format", "xyz"]);
    // The binary default is the smaller file.
    let size = |n: &str| std::fs::metadata(d.join(n)).unwrap().len();
    assert!(size("bin.vtu") < size("ascii.vtu"));
    assert!(size("bin.ply") < size("ascii.ply"));

    // A run killed part-way (SIGKILL after the 4th flush): its view holds the frames
    // written so far.
    let scene = scene().write(d, "killed.toml");
    let o = Run::new(&scene)
        .output(&d.join("killed.h5"))
        .env(KILL_AT, "flush#4")
        .outcome();
    assert!(!o.status.success(), "the killed run was not killed");

    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("python");
    let mut c = command("python3");
    c.arg(python.join("tests/check_readers.py"))
        .arg(d)
        .env("PYTHONPATH", &python);
    if std::env::var_os("CI").is_none() {
        c.env("VESICA_ALLOW_MISSING", "1");
    }
    let out = c.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    print!("{text}");
    assert!(
        out.status.success(),
        "check_readers.py: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The H5MD view grows with the run (no Python needed): after a kill part-way it has as
/// many rows as /frames and /samples, and its values are theirs; a resume finishes the
/// run and the view has every row, and OUT.psf names every vertex and edge.
#[test]
fn the_h5md_view_grows_with_the_run_and_survives_a_kill() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = scene().write(d, "s.toml");
    let out = d.join("g.h5");
    let o = Run::new(&scene)
        .output(&out)
        .env(KILL_AT, "flush#6")
        .outcome();
    assert!(!o.status.success(), "not killed");
    let rows = |f: &hdf5::File, name: &str| f.dataset(name).unwrap().shape()[0];
    let killed_frames;
    {
        let f = hdf5::File::open(&out).unwrap();
        killed_frames = rows(&f, "frames/positions");
        assert!((1..5).contains(&killed_frames), "{killed_frames} frames");
        for k in 0..2 {
            let v = f
                .dataset(&format!("particles/slot{k}/position/value"))
                .unwrap();
            assert_eq!(v.shape()[0], killed_frames, "slot {k}: the view's rows");
            let x: Vec<f64> = v.read_raw().unwrap();
            let all: Vec<f64> = f.dataset("frames/positions").unwrap().read_raw().unwrap();
            let n = v.shape()[1];
            for fr in 0..killed_frames {
                let want = &all[(fr * 2 + k) * n * 3..(fr * 2 + k + 1) * n * 3];
                assert!(
                    x[fr * n * 3..(fr + 1) * n * 3] == *want,
                    "slot {k} frame {fr}"
                );
            }
            let e = f
                .dataset(&format!("observables/slot{k}/total/value"))
                .unwrap();
            assert_eq!(e.shape()[0], rows(&f, "samples/energy/total"));
        }
    }
    let o = vesica().args(["resume", s(&out), "-q"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = hdf5::File::open(&out).unwrap();
    assert_eq!(rows(&f, "frames/positions"), 5);
    assert_eq!(rows(&f, "particles/slot1/position/value"), 5);
    assert_eq!(rows(&f, "particles/slot1/species/value"), 5);
    let n = f.dataset("mesh/initial_positions").unwrap().shape()[0];
    let e = f.dataset("mesh/edges").unwrap().shape()[0];
    let psf = std::fs::read_to_string(d.join("g.psf")).unwrap();
    assert!(psf.starts_with("PSF"), "{}", &psf[..20]);
    assert!(psf.contains(&format!("\n{n:>10} !NATOM\n")));
    assert!(psf.contains(&format!("\n{e:>10} !NBOND: bonds\n")));
    assert_eq!(psf.lines().filter(|l| l.contains(" VES 1 VES ")).count(), n);
    for k in 0..2 {
        assert!(d.join(format!("g.slot{k}.h5md")).is_file());
    }
}

/// --encoding / --compress where they do not apply: exit 2, one line, nothing written.
#[test]
fn encodings_a_format_cannot_have_are_refused_and_write_nothing() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let h5 = make_run(d);
    for (out, args, needle) in [
        (
            "a.xyz",
            vec!["--format", "xyz", "--encoding", "binary"],
            "text only",
        ),
        ("a.ply", vec!["--format", "ply", "--compress"], "--compress"),
        (
            "a.ply",
            vec!["--format", "ply", "--encoding", "base64"],
            "base64",
        ),
        (
            "a.vtk",
            vec!["--format", "vtk", "--encoding", "binary"],
            "text only",
        ),
        (
            "a.vtu",
            vec!["--format", "vtk", "--encoding", "ascii", "--compress"],
            "--compress",
        ),
        ("a.xdmf", vec!["--format", "xdmf", "--compress"], "XDMF"),
    ] {
        let o = vesica()
            .args(["export", s(&h5), "-o", s(&d.join(out))])
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains(needle),
            "{args:?}: {needle:?} missing in {err}"
        );
        assert!(!d.join(out).exists(), "{args:?} wrote {out}");
    }
}
