//! Live files without SWMR and SWMR files killed hard: every reader (info, export,
//! analyze, energy, the Python package) opens a run that is being written, read-only,
//! and sees it up to its last flush (analyze measures the last frame; energy says there
//! is no final state yet); the .xdmf beside it exists from its first
//! checkpoint and grows; the readers change nothing (the run ends bitwise as one nobody
//! watched). A SWMR run killed with SIGKILL opens read-only in Python and in vesica's
//! readers, and `vesica resume` recovers it by itself (no h5clear).

use std::path::Path;
use std::process::Output;
use std::time::Duration;

use crate::common::*;

/// One test at a time (children inherit the HDF5 files this process has open).
static SERIAL: Serial = Serial::new();

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The watched anneal, long (80 000 sweeps), frames and checkpoints every 4000.
fn live() -> Scene {
    Scene::watched()
        .seed(4)
        .sweeps(80_000)
        .frame_every(4000)
        .checkpoint_every(4000)
}

/// `vesica export H5 --format vtk --frame -1 -o OUT`: the last frame flushed.
fn export_last_frame(h5: &Path, out: &Path) -> Output {
    outcome(&[
        "export",
        s(h5),
        "--format",
        "vtk",
        "--frame",
        "-1",
        "-o",
        s(out),
    ])
}

/// python3 with the tree's package; None (and a note) where python3 or h5py is missing.
fn python(code: &str, file: &Path) -> Option<Output> {
    let o = command("python3")
        .args(["-c", code, s(file)])
        .env("PYTHONPATH", Path::new(ROOT).join("python"))
        .output()
        .ok()?;
    if stderr(&o).contains("No module named 'h5py'")
        || stderr(&o).contains("No module named 'numpy'")
    {
        eprintln!("SKIPPED the Python reader: h5py is not installed (scripts/setup.sh)");
        return None;
    }
    Some(o)
}

const PY_LIVE: &str = r#"
import sys, h5py, vesica
path = sys.argv[1]
try:
    h5py.File(path, "r").close()
    plain = "opened"
except OSError as e:
    plain = "refused: " + " ".join(str(e).split())[:80]
s = vesica.open(path).samples()
assert len(s) >= 2, len(s)
print("rows", len(s), "| plain h5py:", plain)
"#;

#[test]
fn every_reader_opens_a_run_being_written_and_the_run_is_unchanged() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = live().write(dir.path(), "live.toml");
    let h5 = dir.path().join("live.h5");
    let mut child = spawn_run(&scene, &h5, Duration::from_millis(300));
    let xdmf = dir.path().join("live.xdmf");
    // The description beside the run: written at the first checkpoint, growing.
    assert!(xdmf.exists(), "no .xdmf beside the live run");
    let text = std::fs::read_to_string(&xdmf).unwrap();
    assert!(text.contains("live.h5:/frames/positions"), "{text}");
    assert!(text.contains("slot0_frame0"));

    let info = outcome(&["info", s(&h5)]);
    assert!(info.status.success(), "{}", stderr(&info));
    assert!(
        stdout(&info).contains("running") && stdout(&info).contains("writer"),
        "{}",
        stdout(&info)
    );
    let e = dir.path().join("e.xdmf");
    let o = outcome(&["export", s(&h5), "--format", "xdmf", "-o", s(&e)]);
    assert!(o.status.success(), "export xdmf: {}", stderr(&o));
    let last = dir.path().join("last.vtp");
    let o = export_last_frame(&h5, &last);
    assert!(o.status.success(), "export vtk: {}", stderr(&o));
    assert!(std::fs::metadata(&last).unwrap().len() > 1000);
    // energy compares the final state's stored energies: there is none yet.
    let o = outcome(&["energy", s(&h5)]);
    assert_eq!(o.status.code(), Some(2), "energy: {}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("is being written by process") && e.contains("no final state yet"),
        "energy: {e}"
    );
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    // analyze measures the last frame flushed, and writes nothing.
    let o = outcome(&["analyze", s(&h5)]);
    assert!(o.status.success(), "analyze: {}", stderr(&o));
    assert!(
        stdout(&o).contains("the run is being written, not complete; nothing written")
            && stdout(&o).contains("class:"),
        "{}",
        stdout(&o)
    );
    if let Some(o) = python(PY_LIVE, &h5) {
        assert!(o.status.success(), "python: {}", stderr(&o));
        eprintln!("python: {}", stdout(&o).trim());
    }
    let alive = child.try_wait().unwrap().is_none();
    let st = child.wait().unwrap();
    assert!(st.success(), "the run failed beside its readers");
    if !alive {
        eprintln!("note: the run ended before the last reader; the readers still saw it live");
    }
    let grown = std::fs::read_to_string(&xdmf).unwrap();
    assert!(grown.contains("slot0_frame20") && grown.contains("final_slot0"));
    // Nothing the readers did reached the file.
    let quiet = dir.path().join("quiet.h5");
    Run::new(&scene).output(&quiet).ok();
    assert_same_datasets(&h5, &quiet, "beside live readers");
    let f = hdf5::File::open(&h5).unwrap();
    assert!(!f.link_exists("analysis"), "analyze wrote into a live file");
}

const PY_KILLED: &str = r#"
import sys, vesica
r = vesica.open(sys.argv[1])
s = r.samples()
# The rows up to the last flush before the kill (the first at least, with its energy).
assert len(s) >= 1, len(s)
assert (s.filter(like="total").to_numpy() > 0).all(), s
print("rows", len(s))
"#;

#[test]
fn a_swmr_run_killed_hard_opens_read_only_and_resumes_by_itself() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = live().swmr().sweeps(40_000).write(dir.path(), "k.toml");
    let h5 = dir.path().join("k.h5");
    let mut child = spawn_run(&scene, &h5, Duration::from_millis(200));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    if !vesica::format::swmr::is_marked(&h5) {
        eprintln!("the run ended before the kill; nothing to recover");
        return;
    }
    let before = std::fs::read(&h5).unwrap();
    let info = outcome(&["info", s(&h5)]);
    assert!(info.status.success(), "{}", stderr(&info));
    assert!(
        stdout(&info).contains("no process writes it"),
        "{}",
        stdout(&info)
    );
    let last = dir.path().join("k.vtp");
    let o = export_last_frame(&h5, &last);
    assert!(o.status.success(), "export: {}", stderr(&o));
    if let Some(o) = python(PY_KILLED, &h5) {
        assert!(o.status.success(), "python: {}", stderr(&o));
        assert!(!stderr(&o).contains("not an HDF5 file"));
    }
    assert!(
        std::fs::read(&h5).unwrap() == before,
        "a reader wrote to the killed file"
    );
    assert!(
        vesica::format::swmr::is_marked(&h5),
        "readers leave the mark to resume"
    );
    // Recovered by `vesica resume` alone, with no hdf5-tools on the PATH.
    let o = vesica()
        .args(["resume", s(&h5), "-q"])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert!(o.status.success(), "resume: {}", stderr(&o));
    assert_eq!(status_of(&h5), "complete");
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).ok();
    assert_same_datasets(&h5, &whole, "after a SIGKILL of a SWMR run and a resume");
}
