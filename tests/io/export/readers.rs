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
use crate::common::{command, s, vesica, write_scene};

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
    let scene = write_scene(d, "killed.toml", SCENE);
    let o = vesica()
        .args(["run", s(&scene), "-o", s(&d.join("killed.h5")), "-q"])
        .env("VESICA_KILL_AT", "flush#4")
        .output()
        .unwrap();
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
