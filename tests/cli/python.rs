//! The Python package (python/vesica) and the notebook docs/examples/quickstart.ipynb
//! on run files made here. Skipped, with a message, only when python3 is missing; a
//! missing Python module (pandas, nbclient, ipykernel: scripts/setup.sh installs them)
//! is a failure.

use crate::common::*;
use std::path::Path;
use std::process::Output;
use std::time::Duration;

/// One at a time: a child spawned by one test would inherit HDF5 files (and their
/// locks) that another test has open in this process.
static SERIAL: Serial = Serial::new();

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn have_python() -> bool {
    match crate::common::command("python3").arg("--version").output() {
        Ok(o) if o.status.success() => true,
        _ => {
            eprintln!(
                "SKIPPED: python3 is not installed (scripts/setup.sh installs the Python side)"
            );
            false
        }
    }
}

/// python3 with the tree's package first on the path (not an installed, maybe older, copy).
fn python(args: &[&str]) -> Output {
    let o = crate::common::command("python3")
        .args(args)
        .current_dir(ROOT)
        .env("PYTHONPATH", Path::new(ROOT).join("python"))
        .env("VESICA", env!("CARGO_BIN_EXE_vesica"))
        .env("VESICA_CARGO_VERSION", env!("CARGO_PKG_VERSION"))
        .env("MPLBACKEND", "Agg")
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "python3 {args:?}:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

#[test]
fn package_reads_what_h5py_reads() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let t = run_scene(dir.path(), "t.toml", &Scene::tempering(), "t.h5");
    let a = run_scene(dir.path(), "a.toml", &Scene::small(), "a.h5");
    run_ok(&["analyze", t.to_str().unwrap()]);
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let o = python(&[
        "python/tests/check_package.py",
        t.to_str().unwrap(),
        a.to_str().unwrap(),
        work.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    let passed: usize = out
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no count in {out:?}"));
    assert!(passed > 300, "only {passed} checks ran: {out}");
    assert!(out.contains(" passed, 0 failed"), "{out}");
}

/// The package installed as a user would (pip, into a directory of its own, from a copy
/// of python/ so that no build files land in the tree): returns that directory.
fn install_package(dir: &Path) -> std::path::PathBuf {
    let src = dir.join("src");
    copy_package(&src);
    let site = dir.join("site");
    python(&[
        "-m",
        "pip",
        "install",
        "--quiet",
        "--no-deps",
        "--no-build-isolation",
        "--no-index",
        "--target",
        site.to_str().unwrap(),
        src.to_str().unwrap(),
    ]);
    site
}

/// python/ (pyproject.toml, README.md, the package and its example scenes) copied to `src`.
fn copy_package(src: &Path) {
    std::fs::create_dir_all(src.join("vesica/scenes")).unwrap();
    for f in ["pyproject.toml", "README.md"] {
        std::fs::copy(Path::new(ROOT).join("python").join(f), src.join(f)).unwrap();
    }
    for sub in ["vesica", "vesica/scenes"] {
        for e in std::fs::read_dir(Path::new(ROOT).join("python").join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "py" || x == "toml") {
                std::fs::copy(&p, src.join(sub).join(p.file_name().unwrap())).unwrap();
            }
        }
    }
}

/// The notebook copied to a directory of its own, outside the repository, and run there
/// with the package installed by pip (not this tree's sources: its scene comes from the
/// installed package data) and the binary found on the PATH (no VESICA).
#[test]
fn quickstart_notebook_executes_copied_anywhere() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let site = install_package(dir.path());
    let away = dir.path().join("elsewhere");
    std::fs::create_dir(&away).unwrap();
    let nb = away.join("quickstart.ipynb");
    std::fs::copy(Path::new(ROOT).join("docs/examples/quickstart.ipynb"), &nb).unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_vesica")).parent().unwrap();
    let o = crate::common::command("python3")
        .arg(Path::new(ROOT).join("python/tests/run_notebook.py"))
        .arg(&nb)
        .current_dir(dir.path())
        .env("PYTHONPATH", &site)
        .env_remove("VESICA")
        .env_remove("VESICA_NOTEBOOK_OUT")
        .env(
            "PATH",
            format!("{}:{}", bin.display(), std::env::var("PATH").unwrap()),
        )
        .env("MPLBACKEND", "Agg")
        .output()
        .expect("python3");
    let out = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{out}");
    assert!(out.contains("PNG outputs"), "{out}");
    // The notebook's run and pictures landed beside it (its working directory), not in
    // docs/.
    for name in [
        "quickstart.h5",
        "quickstart_snapshot.png",
        "quickstart_energy.png",
    ] {
        let p = away.join(name);
        let len = std::fs::metadata(&p)
            .unwrap_or_else(|e| panic!("{}: {e}\n{out}", p.display()))
            .len();
        assert!(len > 10_000, "{} has {len} bytes", p.display());
    }
    assert!(!Path::new(ROOT).join("docs/examples/quickstart.h5").exists());
    // The run the notebook made is the scene it names: 2000 sweeps, analysed.
    let f = hdf5::File::open(away.join("quickstart.h5")).unwrap();
    let step: i64 = f
        .group("final")
        .unwrap()
        .attr("step")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(step, 2000);
    assert!(f.group("analysis/slot0").is_ok());
    // The binary came from the PATH and the scene from the installed package.
    let executed = std::fs::read_to_string(away.join("quickstart.executed.ipynb")).unwrap();
    assert!(
        executed.contains("vesica run quickstart.toml -o quickstart.h5"),
        "{executed}"
    );
    let o = crate::common::command("python3")
        .args([
            "-c",
            "import vesica; print(vesica.binary()); print(vesica.example('quickstart.toml'))",
        ])
        .current_dir(&away)
        .env("PYTHONPATH", &site)
        .env_remove("VESICA")
        .env(
            "PATH",
            format!("{}:{}", bin.display(), std::env::var("PATH").unwrap()),
        )
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    let mut lines = said.lines();
    assert_eq!(lines.next(), Some(env!("CARGO_BIN_EXE_vesica")), "{said}");
    let scene = lines.next().unwrap_or_default();
    assert!(scene.starts_with(site.to_str().unwrap()), "{said}");
    // Without a binary anywhere: a VesicaError that is a FileNotFoundError, saying what to
    // do.
    let o = crate::common::command("python3")
        .args([
            "-c",
            "import vesica\ntry:\n    vesica.binary()\nexcept FileNotFoundError as e:\n    \
             print(isinstance(e, vesica.VesicaError), e)",
        ])
        .current_dir(&away)
        .env("PYTHONPATH", &site)
        .env_remove("VESICA")
        .env("PATH", path_without_vesica())
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        said.starts_with("True no vesica binary: set VESICA="),
        "{said}"
    );
}

/// This PATH without the directories that hold a `vesica`.
fn path_without_vesica() -> String {
    let path = std::env::var("PATH").unwrap();
    std::env::split_paths(&path)
        .filter(|d| !d.join("vesica").exists())
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(":")
}

/// The committed notebook carries its outputs (figures show where it is browsed) and
/// the cells its generator writes now.
#[test]
fn quickstart_notebook_is_committed_with_its_outputs() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh.ipynb");
    python(&[
        "python/tests/make_quickstart_notebook.py",
        "--no-execute",
        "-o",
        fresh.to_str().unwrap(),
    ]);
    let o = python(&[
        "python/tests/run_notebook.py",
        "--committed",
        "docs/examples/quickstart.ipynb",
        fresh.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("3 PNG outputs"));
    // The scene shipped with the package is runs/quickstart.toml.
    assert_eq!(
        std::fs::read(Path::new(ROOT).join("python/vesica/scenes/quickstart.toml")).unwrap(),
        std::fs::read(Path::new(ROOT).join("runs/quickstart.toml")).unwrap(),
        "python/vesica/scenes/quickstart.toml differs from runs/quickstart.toml: copy it"
    );
}

#[test]
fn package_builds_as_a_wheel() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.hold();
    // Built from a copy: setuptools writes build/ and *.egg-info beside the sources.
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    copy_package(&src);
    let wheels = dir.path().join("wheels");
    // Verbose: the build backend's own output (setuptools' warnings) is shown.
    let o = python(&[
        "-m",
        "pip",
        "wheel",
        "-v",
        "--no-deps",
        "--no-build-isolation",
        "--no-index",
        "--wheel-dir",
        wheels.to_str().unwrap(),
        src.to_str().unwrap(),
    ]);
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(said.contains("running bdist_wheel"), "{said}");
    assert!(
        !said.contains("DeprecationWarning") && !said.contains("deprecated"),
        "the build warns:\n{said}"
    );
    let wheel = std::fs::read_dir(&wheels)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "whl"))
        .expect("a wheel");
    // One version: the package's is the binary's.
    let name = wheel.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with(&format!("vesica-{}-", env!("CARGO_PKG_VERSION"))),
        "{name} against binary {}",
        env!("CARGO_PKG_VERSION")
    );
    // A wheel is a zip: list it with python's zipfile.
    let o = python(&[
        "-c",
        "import sys, zipfile; print('\\n'.join(zipfile.ZipFile(sys.argv[1]).namelist()))",
        wheel.to_str().unwrap(),
    ]);
    let names = String::from_utf8_lossy(&o.stdout);
    for m in [
        "vesica/__init__.py",
        "vesica/_h5.py",
        "vesica/run.py",
        "vesica/plot.py",
        "vesica/view.py",
        "vesica/scenes/quickstart.toml",
    ] {
        assert!(
            names.lines().any(|l| l == m),
            "{m} missing from the wheel:\n{names}"
        );
    }
    // The license as metadata (SPDX, PEP 639).
    let o = python(&[
        "-c",
        "import sys, zipfile; z = zipfile.ZipFile(sys.argv[1]); \
         print(z.read(next(n for n in z.namelist() if n.endswith('.dist-info/METADATA'))).decode())",
        wheel.to_str().unwrap(),
    ]);
    let meta = String::from_utf8_lossy(&o.stdout);
    assert!(meta.contains("License-Expression: MIT"), "{meta}");
}

/// vesica.open(path, swmr=True) on a run being written: each call sees the rows
/// written so far, and the run has no final state yet.
const LIVE: &str = r#"
import sys, time, vesica
run = vesica.open(sys.argv[1], swmr=True)
assert run.status == "running", run.status
first = len(run.samples())
for _ in range(50):
    time.sleep(0.1)
    now = len(run.samples())
    if now > first:
        break
assert now > first, f"no growth seen: {first} -> {now}"
df = run.samples()
assert (df["step"].diff().dropna() == 100).all(), df["step"].tolist()
fr = run.frames(0)
assert fr.positions.shape[1:] == (run.n_vertices, 3) and len(fr.steps) >= 1
try:
    run.final(0)
except vesica.VesicaError as e:
    assert "no final state yet" in str(e), e
else:
    raise AssertionError("final() of a running file")
print("grew", first, "->", now)
"#;

#[test]
fn package_reads_a_live_swmr_run() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    // Minutes long: still writing whatever the machine's speed.
    let scene = Scene::watched()
        .sweeps(2_000_000)
        .swmr()
        .write(dir.path(), "w.toml");
    let out = dir.path().join("w.h5");
    let mut child = spawn_run(&scene, &out, Duration::from_millis(200));
    let o = crate::common::command("python3")
        .args(["-c", LIVE, out.to_str().unwrap()])
        .env("PYTHONPATH", Path::new(ROOT).join("python"))
        .output()
        .unwrap();
    // The run is long (minutes) so that it is still writing whatever the machine's
    // speed; stop it once the reader is done: SIGINT checkpoints and exits 130.
    signal(&child, "INT");
    let done = child.wait().unwrap();
    assert!(
        o.status.success(),
        "reader failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(done.code(), Some(130), "the interrupted run");
}
