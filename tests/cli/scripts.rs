//! The Python post-processing scripts on a file made here.

use crate::common::*;

fn python(args: &[&str]) -> std::process::Output {
    let o = crate::common::command("python3")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("python3 is needed for the scripts (run scripts/setup.sh)");
    assert!(
        o.status.success(),
        "python3 {args:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn assert_png(p: &std::path::Path) {
    let bytes = std::fs::read(p).unwrap();
    assert!(
        bytes.len() > 10_000,
        "{} is too small to be a picture",
        p.display()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn snapshot_and_run_plots_draw_a_real_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_scene(dir.path(), "t.toml", &Scene::tempering(), "t.h5");
    let (h5, snap, frame, run) = (
        out.to_str().unwrap(),
        dir.path().join("s.png"),
        dir.path().join("f.png"),
        dir.path().join("r.png"),
    );
    python(&[
        "scripts/snapshot.py",
        h5,
        "-o",
        snap.to_str().unwrap(),
        "--slot",
        "3",
    ]);
    python(&[
        "scripts/snapshot.py",
        h5,
        "-o",
        frame.to_str().unwrap(),
        "--frame",
        "-1",
    ]);
    python(&["scripts/plot_run.py", h5, "-o", run.to_str().unwrap()]);
    let pt = dir.path().join("pt.png");
    python(&["scripts/plot_tempering.py", h5, "-o", pt.to_str().unwrap()]);
    for p in [&snap, &frame, &run, &pt] {
        assert_png(p);
    }
    // A slot that does not exist is a usage error (exit 2), not a traceback.
    let o = crate::common::command("python3")
        .args([
            "scripts/snapshot.py",
            h5,
            "-o",
            snap.to_str().unwrap(),
            "--slot",
            "9",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("Traceback"));
}

#[test]
fn phase_diagram_and_buckling_curve_draw_real_runs() {
    let dir = tempfile::tempdir().unwrap();
    let base = Scene::small().write(dir.path(), "base.toml");
    let sweep = write_scene(
        dir.path(),
        "s.toml",
        "base = \"base.toml\"\n[grid]\n\"material.fvk\" = [50.0, 3000.0]\n\"sampler.step\" = [0.03, 0.05]\n[set]\n\"sampler.sweeps\" = 100\n",
    );
    let _ = base;
    let out = dir.path().join("sweep");
    run_ok(&[
        "sweep",
        sweep.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    let png = dir.path().join("phase.png");
    python(&[
        "scripts/phase_diagram.py",
        out.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_png(&png);
    let curve = dir.path().join("curve.png");
    let scene = dir.path().join("base.toml");
    python(&[
        "scripts/buckling_curve.py",
        "-o",
        curve.to_str().unwrap(),
        "--scene",
        scene.to_str().unwrap(),
        "--gammas",
        "50",
        "500",
        "5000",
        "--sweeps",
        "100",
        "--vesica",
        env!("CARGO_BIN_EXE_vesica"),
    ]);
    assert_png(&curve);
    let csv = std::fs::read_to_string(dir.path().join("curve.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
}

/// compare_runs.py: a run equals its rerun bit for bit; another seed differs (exit 1).
#[test]
fn compare_runs_tells_identical_runs_from_different_ones() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    let out = |name: &str, seed: &str| {
        let p = dir.path().join(name);
        Run::new(&scene).output(&p).seed(seed).ok();
        p.to_str().unwrap().to_string()
    };
    let (a, b, c) = (out("a.h5", "1"), out("b.h5", "1"), out("c.h5", "2"));
    let o = python(&["scripts/compare_runs.py", &a, &b]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(" 0 differ"));
    let o = crate::common::command("python3")
        .args(["scripts/compare_runs.py", &a, &c])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}
