//! The one finish stage (src/io/finish.rs): a SIGKILL at each step of the finish (the
//! `VESICA_KILL_AT` hook, deterministic) leaves either a complete file or one that
//! `vesica resume` finishes, bitwise as an uninterrupted run, with nothing left behind;
//! sweep points are finished by the same stage (H5MD view and .xdmf like `vesica run`).

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{
    assert_same_datasets, s, status_of, vesica, write_scene, Scene, Serial, KILL_AT,
};

/// Runs here spawn children; one test at a time keeps the machine's two cores for them.
static SERIAL: Serial = Serial::new();

/// The steps of the finish, in order ([`vesica::format::writer::finish`]).
pub const FINISH_POINTS: [&str; 8] = [
    "finish:running-closed",
    "finish:start",
    "finish:copied",
    "finish:records",
    "finish:h5md",
    "finish:closed",
    "finish:xdmf",
    "finish:renamed",
];

/// Tempering without a schedule: `vesica run` keeps its checkpoint for `--extend`.
pub fn tempering() -> Scene {
    Scene::tempering()
        .mesh(2, 1)
        .fractions(&[0.8, 0.2])
        .sweeps(40)
        .replicas(3)
        .sample_every(10)
        .frame_every(20)
        .checkpoint_every(10)
}

/// Annealing with a quench: not extendable, so a complete run keeps no checkpoint.
pub fn anneal_quench() -> Scene {
    Scene::tiny()
        .seed(5)
        .sweeps(40)
        .step(0.05)
        .quench()
        .schedule("exponential", 1e-3, 1e-5)
        .sample_every(10)
        .frame_every(20)
        .checkpoint_every(10)
}

/// `vesica ARGS`, with `VESICA_KILL_AT = kill` when given.
pub fn vesica_at(args: &[&str], kill: Option<&str>) -> Output {
    let mut c = vesica();
    c.args(args);
    if let Some(k) = kill {
        c.env(KILL_AT, k);
    }
    c.output().expect("run vesica")
}

pub fn killed(o: &Output) -> bool {
    o.status.signal() == Some(libc::SIGKILL)
}

pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The names in `dir`, sorted.
pub fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `vesica info --json OUT`'s advice (`next`).
pub fn advice(out: &Path) -> String {
    let o = vesica_at(&["info", "--json", s(out)], None);
    assert!(o.status.success(), "info {}: {}", out.display(), text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["next"].as_str().unwrap_or_default().to_string()
}

/// The reference: `scene` run without interruption into `dir/out.h5`.
pub fn reference(dir: &Path, scene: &Path) -> PathBuf {
    let out = dir.join("out.h5");
    let o = vesica_at(&["run", s(scene), "-o", s(&out), "-q"], None);
    assert!(o.status.success(), "{}", text(&o));
    out
}

/// Follows `vesica info`'s advice until the file is complete (at most a few steps):
/// `vesica resume`, or `vesica run SCENE --force` when the file cannot be resumed.
pub fn recover(out: &Path, scene: &Path, what: &str) {
    for _ in 0..3 {
        let next = if out.exists() {
            let o = vesica_at(&["info", "--json", s(out)], None);
            if o.status.success() {
                let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
                v["next"].as_str().unwrap_or_default().to_string()
            } else {
                // An unreadable file: the message itself must say what to do.
                text(&o)
            }
        } else {
            "run the scene again".to_string()
        };
        let o = if next.contains("vesica resume") {
            vesica_at(&["resume", s(out), "-q"], None)
        } else if next.contains("run the scene again") || next.contains("--force") {
            vesica_at(&["run", s(scene), "-o", s(out), "-q", "--force"], None)
        } else if next.contains("nothing to resume") {
            return;
        } else {
            panic!("{what}: no advice to follow: {next}");
        };
        assert!(
            o.status.success(),
            "{what}: following `{next}`: {}",
            text(&o)
        );
    }
    let next = advice(out);
    assert!(next.contains("nothing to resume"), "{what}: still {next}");
}

/// The finished run in `dir` matches the reference in `ref_dir`: the same files, the
/// same datasets bit for bit, the same XDMF text.
pub fn assert_like_reference(dir: &Path, ref_dir: &Path, what: &str) {
    assert_eq!(names(dir), names(ref_dir), "{what}: the files left");
    let (out, r) = (dir.join("out.h5"), ref_dir.join("out.h5"));
    assert_eq!(status_of(&out), "complete", "{what}");
    assert_same_datasets(&r, &out, what);
    assert_eq!(
        std::fs::read_to_string(dir.join("out.xdmf")).unwrap(),
        std::fs::read_to_string(ref_dir.join("out.xdmf")).unwrap(),
        "{what}: the XDMF description"
    );
}

#[test]
fn a_kill_at_each_step_of_the_finish_is_finished_by_resume() {
    let _s = SERIAL.hold();
    let root = tempfile::tempdir().unwrap();
    for (name, scene, keeps) in [
        ("tempering", tempering(), true),
        ("anneal-quench", anneal_quench(), false),
    ] {
        let scene = scene.write(root.path(), &format!("{name}.toml"));
        let ref_dir = root.path().join(format!("{name}-ref"));
        std::fs::create_dir(&ref_dir).unwrap();
        reference(&ref_dir, &scene);
        // (out.psf and out.slot<K>.h5md: the topology and views for MDAnalysis.)
        let mut want: Vec<String> = vec!["out.h5".into()];
        if keeps {
            want.push("out.h5.checkpoint".into());
        }
        want.push("out.psf".into());
        let slots = if keeps { 3 } else { 1 };
        want.extend((0..slots).map(|k| format!("out.slot{k}.h5md")));
        want.push("out.xdmf".into());
        assert_eq!(
            names(&ref_dir),
            want,
            "{name}: an uninterrupted run's files"
        );
        for point in FINISH_POINTS {
            let what = format!("{name}, killed at {point}");
            let dir = root
                .path()
                .join(format!("{name}-{}", point.replace(':', "-")));
            std::fs::create_dir(&dir).unwrap();
            let out = dir.join("out.h5");
            let o = vesica_at(&["run", s(&scene), "-o", s(&out), "-q"], Some(point));
            assert!(killed(&o), "{what}: not killed: {}", text(&o));
            let next = advice(&out);
            if point == "finish:renamed" {
                // Complete already; the lock file (and without --extend the checkpoint)
                // is what is left to tidy.
                assert_eq!(status_of(&out), "complete", "{what}");
                assert!(next.contains("vesica resume"), "{what}: {next}");
                assert_eq!(next.contains("checkpoint"), !keeps, "{what}: {next}");
                let o = vesica_at(&["resume", s(&out), "-q"], None);
                assert!(o.status.success(), "{what}: {}", text(&o));
                assert!(text(&o).contains("already complete; removed"), "{what}");
            } else {
                // Never half-finished: the running file, which resume finishes.
                assert_eq!(status_of(&out), "running", "{what}");
                assert!(next.contains("vesica resume"), "{what}: {next}");
                let o = vesica_at(&["resume", s(&out), "-q"], None);
                assert!(o.status.success(), "{what}: {}", text(&o));
            }
            assert_like_reference(&dir, &ref_dir, &what);
        }
    }
}

const SWEEP: &str = r#"
base = "anneal.toml"
[grid]
"material.fvk" = [300.0, 600.0]
"#;

#[test]
fn sweep_points_are_finished_by_the_same_stage() {
    let _s = SERIAL.hold();
    let root = tempfile::tempdir().unwrap();
    anneal_quench().write(root.path(), "anneal.toml");
    let sweep = write_scene(root.path(), "sweep.toml", SWEEP);
    let dir = root.path().join("sw");
    // Killed in the finish of its first point: the same sweep again completes it.
    let o = vesica_at(
        &["sweep", s(&sweep), "-o", s(&dir), "-q", "--jobs", "1"],
        Some("finish:h5md"),
    );
    assert!(killed(&o), "not killed: {}", text(&o));
    assert_eq!(status_of(&dir.join("point_000.h5")), "running");
    let o = vesica_at(
        &["sweep", s(&sweep), "-o", s(&dir), "-q", "--jobs", "1"],
        None,
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        names(&dir),
        [
            "point_000.h5",
            "point_000.psf",
            "point_000.slot0.h5md",
            "point_000.xdmf",
            "point_001.h5",
            "point_001.psf",
            "point_001.slot0.h5md",
            "point_001.xdmf",
            "summary.csv",
            "summary.h5"
        ]
    );
    for k in 0..2 {
        let p = dir.join(format!("point_00{k}.h5"));
        assert_eq!(status_of(&p), "complete");
        let f = hdf5::File::open(&p).unwrap();
        // The H5MD view, as `vesica run` writes it.
        let pos = f.dataset("particles/slot0/position/value").unwrap();
        assert_eq!(pos.shape(), [3, 72, 3]);
        let frames: Vec<f64> = f.dataset("frames/positions").unwrap().read_raw().unwrap();
        let view: Vec<f64> = pos.read_raw().unwrap();
        assert_eq!(view, frames, "the view maps the frames");
        let xdmf = std::fs::read_to_string(dir.join(format!("point_00{k}.xdmf"))).unwrap();
        assert!(
            xdmf.contains(&format!("point_00{k}.h5:/final/positions")),
            "{xdmf}"
        );
    }
    // A complete point killed after its finish keeps no checkpoint or lock once the
    // sweep has looked at it again.
    let p = dir.join("point_001.h5");
    std::fs::write(dir.join("point_001.h5.checkpoint"), b"left by a kill").unwrap();
    std::fs::write(dir.join("point_001.h5.lock"), b"").unwrap();
    let o = vesica_at(
        &["sweep", s(&sweep), "-o", s(&dir), "-q", "--jobs", "1"],
        None,
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(!dir.join("point_001.h5.checkpoint").exists());
    assert!(!dir.join("point_001.h5.lock").exists());
    assert_eq!(status_of(&p), "complete");
}
