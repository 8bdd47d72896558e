//! Watching a run: with `output.swmr = true` h5py reads the file while it grows, and the
//! finished file holds the same datasets as a normal run; an interrupted SWMR run resumes.

use std::time::Duration;

use crate::common::*;

/// The tests run one at a time: a child spawned by one test would inherit HDF5 files
/// (and their locks) that the other has open in this process.
static SERIAL: Serial = Serial::new();

const READER: &str = r#"
import sys, time, h5py
f = h5py.File(sys.argv[1], "r", swmr=True)
d = f["samples/step"]
seen = [d.shape[0]]
for _ in range(40):
    time.sleep(0.1)
    d.refresh()
    seen.append(d.shape[0])
    if seen[-1] > seen[0]:
        break
assert seen[-1] > seen[0], f"no growth seen: {seen}"
e = f["samples/energy/total"]
e.refresh()
assert e.shape[0] >= 1 and e[0, 0] > 0
print("grew", seen[0], "->", seen[-1])
"#;

#[test]
fn h5py_reads_a_swmr_run_while_it_grows_and_the_result_is_unchanged() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::watched().swmr().write(dir.path(), "w.toml");
    let out = dir.path().join("w.h5");
    let mut child = spawn_run(&scene, &out, Duration::from_millis(200));
    let o = crate::common::command("python3")
        .args(["-c", READER, out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "reader failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(child.wait().unwrap().success());
    // The same scene without SWMR gives the same datasets.
    let plain = dir.path().join("plain.h5");
    Run::new(&scene)
        .output(&plain)
        .set("output.swmr", false)
        .ok();
    let (a, b) = (datasets(&out), datasets(&plain));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(
            x.0 == y.0 && x.1 == y.1,
            "{} differs between SWMR and plain files",
            x.0
        );
    }
}

#[test]
fn an_interrupted_swmr_run_is_marked_and_resumes() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::watched().swmr().write(dir.path(), "w.toml");
    let out = dir.path().join("i.h5");
    let child = spawn_run(&scene, &out, Duration::from_millis(150));
    signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    if o.status.code() == Some(0) {
        eprintln!("the run finished before the signal; nothing to resume");
        return;
    }
    eprintln!("interrupted: {}", stderr(&o).trim());
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_eq!(status_of(&out), "interrupted");
    run_ok(&["resume", out.to_str().unwrap(), "-q"]);
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).ok();
    let (a, b) = (datasets(&out), datasets(&whole));
    for (x, y) in a.iter().zip(&b) {
        assert!(
            x.0 == y.0 && x.1 == y.1,
            "{} differs after a SWMR resume",
            x.0
        );
    }
}
