//! Checkpoints: a run interrupted at an arbitrary moment (SIGKILL) or by SIGINT and then
//! resumed writes the same datasets, bit for bit, as an uninterrupted run.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::common::*;

/// Two-type tempering at constant temperatures, 3000 sweeps: long enough to be stopped.
fn long() -> Scene {
    Scene::constant().sweeps(3000).frame_every(200)
}

/// One test at a time: a child spawned by one test inherits the HDF5 files (and their
/// locks) that another has open in this process, and a resume of such a file would fail.
static SERIAL: Serial = Serial::new();

fn compare(a: &Path, b: &Path) {
    assert_same_datasets(a, b, "after resume");
}

#[test]
fn resume_after_sigkill_matches_an_uninterrupted_run() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = long().write(dir.path(), "long.toml");
    let whole = dir.path().join("whole.h5");
    let t0 = Instant::now();
    Run::new(&scene).output(&whole).ok();
    let full = t0.elapsed();
    // A complete run at constant temperatures keeps the end of its sampling (for
    // `vesica resume --extend`).
    let kept = checkpoint::decode(&std::fs::read(checkpoint_of(&whole)).unwrap()).unwrap();
    assert_eq!(kept.done, 3000);
    // Kill at several moments spread over the run.
    let mut resumed = 0;
    for (k, frac) in [0.05, 0.2, 0.35, 0.5, 0.65].iter().enumerate() {
        let out = dir.path().join(format!("killed{k}.h5"));
        let mut child = spawn_run(&scene, &out, full.mul_f64(*frac));
        child.kill().unwrap();
        child.wait().unwrap();
        // What was flushed before the kill is readable.
        let f = hdf5::File::open(&out).expect("a killed run's file opens");
        let steps = f
            .dataset("samples/step")
            .unwrap()
            .read_raw::<i64>()
            .unwrap();
        assert!(!steps.is_empty() && steps[0] == 0);
        drop(f);
        let status = crate::common::attr_text(&hdf5::File::open(&out).unwrap(), "status");
        if status != "complete" {
            run_ok(&["resume", out.to_str().unwrap(), "-q", "--threads", "1"]);
            resumed += 1;
        }
        compare(&whole, &out);
    }
    assert!(
        resumed >= 3,
        "the kills should land mid-run ({resumed} resumed)"
    );
}

#[test]
fn sigint_checkpoints_exits_130_and_resumes_identically() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = long().write(dir.path(), "long.toml");
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).threads(1).ok();
    let out = dir.path().join("int.h5");
    let child = spawn_run(&scene, &out, Duration::from_millis(100));
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_eq!(status_of(&out), "interrupted");
    assert!(checkpoint_of(&out).exists());
    // A second run to the same output is refused; resume continues it.
    let again = Run::new(&scene).output(&out).outcome();
    assert_eq!(again.status.code(), Some(2));
    run_ok(&["resume", out.to_str().unwrap(), "-q"]);
    compare(&whole, &out);
    // Resuming a complete run is a clear error.
    resume_refused(&out, "complete");
}

/// `vesica resume OUT` exits 2 saying `says`.
fn resume_refused(out: &Path, says: &str) {
    let (code, err) = code_of(&["resume", s(out)]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(says), "{err}");
}

/// `bytes` with the first occurrence of `from` replaced by `to` (the checkpoint is binary).
fn replace_once(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .expect("the text to replace");
    [&bytes[..at], to, &bytes[at + from.len()..]].concat()
}

#[test]
fn a_damaged_or_foreign_checkpoint_is_refused() {
    let _serial = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = long().write(dir.path(), "long.toml");
    let out = dir.path().join("a.h5");
    let mut child = spawn_run(&scene, &out, Duration::from_millis(50));
    child.kill().unwrap();
    child.wait().unwrap();
    let cp = checkpoint_of(&out);
    let good = std::fs::read(&cp).unwrap();
    // Truncated.
    std::fs::write(&cp, &good[..good.len() / 2]).unwrap();
    resume_refused(&out, "truncated or corrupted");
    // Edited, checksum left stale.
    std::fs::write(&cp, replace_once(&good, b"seed = 5", b"seed = 6")).unwrap();
    resume_refused(&out, "checksum mismatch");
    // From another scene: same structure, other seed, sealed with a valid checksum.
    let mut other = checkpoint::decode(&good).unwrap();
    other.scene = other.scene.replacen("seed = 5", "seed = 6", 1);
    std::fs::write(&cp, checkpoint::encode(&other).unwrap()).unwrap();
    resume_refused(&out, "another scene");
    // Another format version.
    let text = replace_once(
        &good,
        format!("\"format_version\":{}", checkpoint::FORMAT_VERSION).as_bytes(),
        b"\"format_version\":99",
    );
    std::fs::write(&cp, text).unwrap();
    resume_refused(&out, "format_version 99");
}

/// SIGUSR1 while a run is still reading its scene (before its handler is installed) is
/// ignored, not fatal (its default action would end the process), and the file is the
/// same as without it. The fault hook sends the signal at the start of the scene's
/// reading (a FIFO scene, the old way to hold the run there, is refused now: issue 21,
/// item 8).
#[test]
fn sigusr1_while_the_scene_is_read_is_not_fatal() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = long().sweeps(300).write(dir.path(), "u.toml");
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).ok();
    let out = dir.path().join("usr1.h5");
    Run::new(&scene)
        .output(&out)
        .env(KILL_AT, "scene:reading@USR1")
        .ok();
    assert_same_datasets(&whole, &out, "a run sent SIGUSR1 while reading its scene");
}
