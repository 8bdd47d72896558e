//! A full disk (a tiny tmpfs; skipped with a message where it cannot be mounted) at
//! creation, mid-run, at a checkpoint, at the final write and on reopening: the writer
//! says so at once in one line, the file stays readable, and a resume after space is
//! freed finishes bitwise as without the fault.

use std::path::{Path, PathBuf};

use super::synthetic_writer::*;
use super::{fixture, SERIAL};
use crate::common::checkpoint;
use crate::common::{assert_same_datasets, datasets, status_of, Tmpfs};
use vesica::format::writer::Writer;

/// A full-disk case: the fixture made, this folder's tests kept apart, and a tmpfs of
/// `bytes` mounted (None where it cannot be: the case is skipped, and says so).
fn full_disk(bytes: u64) -> Option<Disk> {
    let _ = fixture();
    let serial = SERIAL.hold();
    Some(Disk {
        fs: Tmpfs::mount(bytes)?,
        _serial: serial,
    })
}

/// The tmpfs of a full-disk case (unmounted before the next case may start).
struct Disk {
    fs: Tmpfs,
    _serial: std::sync::MutexGuard<'static, ()>,
}

impl std::ops::Deref for Disk {
    type Target = Tmpfs;
    fn deref(&self) -> &Tmpfs {
        &self.fs
    }
}

/// `o.h5` and its checkpoint on the tmpfs, and a writer created there and fed `steps`
/// steps: (output, checkpoint, writer, rows sent).
fn started(fs: &Tmpfs, steps: u64) -> (PathBuf, PathBuf, Writer, (u64, u64)) {
    let out = fs.path().join("o.h5");
    let cp = fs.path().join("o.h5.checkpoint");
    let w = Writer::create(&out, &info(), false).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, steps, &mut rows);
    (out, cp, w, rows)
}

/// Reopens `out` where its checkpoint `cp` left it and writes the rest of the `steps`,
/// as `vesica resume` would: the file ends complete.
fn finish_from_checkpoint(out: &Path, cp: &Path, swmr: bool, steps: u64) {
    let c = checkpoint::read(cp).unwrap();
    let w = Writer::append(
        out,
        &info(),
        c.samples_written as usize,
        c.frames_written as usize,
        swmr,
    )
    .unwrap();
    let mut rows = (c.samples_written, c.frames_written);
    feed(&w, cp, c.done + 1, steps, &mut rows);
    w.finish(final_record(steps)).unwrap();
    assert_eq!(status_of(out), "complete");
}

/// The error of a refused `Writer` call: one line, starting with `start`.
fn refusal<E: std::fmt::Display>(r: Result<Writer, E>, start: &str) -> String {
    let e = r.err().expect("refused").to_string();
    assert_one_line(&e);
    assert!(e.starts_with(start), "{e}");
    e
}

/// The run written without faults: what a resume must reproduce bitwise.
fn reference(dir: &Path, steps: u64) -> PathBuf {
    let out = dir.join("reference.h5");
    let cp = dir.join("reference.h5.checkpoint");
    let w = Writer::create(&out, &info(), false).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, steps, &mut rows);
    w.finish(final_record(steps)).unwrap();
    assert_no_reserve_left(&out);
    out
}

#[test]
fn full_disk_at_creation_leaves_no_file() {
    let Some(fs) = full_disk(4 << 20) else {
        return;
    };
    fs.fill(32 * 1024);
    let out = fs.path().join("o.h5");
    refusal(
        Writer::create(&out, &info(), false),
        &format!("{}: disk full: creating the output needs ", out.display()),
    );
    assert!(!out.exists(), "no partial file");
    // A little more room, but not for the reserve: refused the same way, nothing left.
    fs.unfill();
    fs.fill(600 * 1024);
    let e = Writer::create(&out, &info(), false)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("disk full"), "{e}");
    assert!(!out.exists(), "no partial file");
    fs.unfill();
    let w = Writer::create(&out, &info(), false).unwrap();
    drop(w);
    assert_eq!(status_of(&out), "running");
}

#[test]
fn full_disk_mid_run_stops_at_once_and_resumes_bitwise() {
    let Some(fs) = full_disk(8 << 20) else {
        return;
    };
    let reference = reference(fs.path(), 40);
    let out = fs.path().join("o.h5");
    let cp = fs.path().join("o.h5.checkpoint");
    let w = Writer::create_reserving(&out, &info(), false, 0).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, 1, &mut rows);
    w.sync().unwrap();
    feed(&w, &cp, 1, 11, &mut rows);
    w.sync().unwrap();
    assert!(w.failure().is_none());
    fs.fill(0);
    // The disk is full: the writer says so within a few records, not at the end.
    let mut k = 11;
    while w.failure().is_none() {
        assert!(k < 400, "no failure reported on a full disk");
        w.sample(sample(k));
        if k % 3 == 0 {
            w.frame(frame(k));
        }
        let _ = w.sync();
        k += 1;
    }
    let e = w.failure().unwrap();
    assert_one_line(&e);
    assert!(
        e.starts_with(&format!("{}: disk full: writing the next ", out.display())),
        "{e}"
    );
    assert!(
        e.ends_with(&format!(
            "; the last good checkpoint is {} (sweep 10)",
            cp.display()
        )),
        "{e}"
    );
    // Later records are dropped; close and finish say the same.
    feed(&w, &cp, k, k + 3, &mut rows);
    assert_eq!(w.sync().unwrap_err(), e);
    let e2 = w.finish(final_record(40)).unwrap_err().to_string();
    assert_eq!(e2, e);
    assert_no_reserve_left(&out);
    // The file opens (even before space is freed), as its last flushed state.
    // A clean stop on an error says so (issue 21, item 10): "failed", and why.
    crate::common::assert_failed(&out);
    let f = hdf5::File::open(&out).unwrap();
    let stored = vesica::os::h5::stored_rows(&f).unwrap();
    assert!(!f.link_exists("final"));
    drop(f);
    let c = checkpoint::read(&cp).unwrap();
    assert_eq!(c.done, 10);
    assert!(
        stored.0 >= c.samples_written && stored.1 >= c.frames_written,
        "{stored:?}"
    );
    assert!(!checkpoint::tmp_path(&cp).exists());
    let _ = datasets(&out); // every dataset reads

    // Space freed: a resume from the checkpoint finishes the run bitwise identical.
    fs.unfill();
    finish_from_checkpoint(&out, &cp, false, 40);
    assert_same_datasets(&reference, &out, "resumed after a full disk");
}

#[test]
fn full_disk_at_a_checkpoint_keeps_the_previous_one() {
    let Some(fs) = full_disk(8 << 20) else {
        return;
    };
    let (out, cp, w, rows) = started(&fs, 9);
    w.sync().unwrap();
    let before = std::fs::read(&cp).unwrap();
    fs.fill(0);
    // The HDF5 rows go into reserved space; the checkpoint file cannot be written.
    let e = w
        .checkpoint_sync(cp_at(9, rows.0, rows.1), cp.clone())
        .unwrap_err();
    assert_one_line(&e);
    assert_eq!(
        e,
        format!(
            "{}: cannot write the checkpoint: disk full (No space left on device); \
             the last good checkpoint is {} (sweep 5)",
            cp.display(),
            cp.display()
        )
    );
    assert_eq!(
        std::fs::read(&cp).unwrap(),
        before,
        "the previous checkpoint intact"
    );
    assert!(!checkpoint::tmp_path(&cp).exists(), "no temporary left");
    assert_eq!(checkpoint::read(&cp).unwrap().done, 5);
    drop(w);
    // A clean stop on an error says so (issue 21, item 10): "failed", and why.
    crate::common::assert_failed(&out);
    let f = hdf5::File::open(&out).unwrap();
    // Everything sent before the failed checkpoint was flushed.
    assert_eq!(vesica::os::h5::stored_rows(&f).unwrap(), rows);
}

#[test]
fn full_disk_at_the_final_write_leaves_a_readable_file_and_the_checkpoint() {
    let Some(fs) = full_disk(8 << 20) else {
        return;
    };
    // Long enough to use up what creating the file reserved.
    const STEPS: u64 = 60;
    let reference = reference(fs.path(), STEPS);
    for swmr in [false, true] {
        let out = fs.path().join(format!("o{swmr}.h5"));
        let cp = fs.path().join(format!("o{swmr}.h5.checkpoint"));
        let w = Writer::create_reserving(&out, &info(), swmr, 0).unwrap();
        let mut rows = (0, 0);
        feed(&w, &cp, 0, STEPS, &mut rows);
        w.sync().unwrap();
        fs.fill(0);
        let e = w.finish(final_record(STEPS)).unwrap_err().to_string();
        assert_one_line(&e);
        assert_no_reserve_left(&out);
        assert!(
            e.starts_with(&format!(
                "{}: disk full: writing the final records needs ",
                out.display()
            )),
            "{e}"
        );
        assert!(e.ends_with("(sweep 55)"), "{e}");
        // Opens before and after space is freed (no h5clear needed, even for SWMR).
        assert_eq!(status_of(&out), "running", "swmr {swmr}");
        fs.unfill();
        assert_eq!(status_of(&out), "running");
        let f = hdf5::File::open(&out).unwrap();
        assert!(!f.link_exists("final"));
        assert_eq!(vesica::os::h5::stored_rows(&f).unwrap(), rows);
        drop(f);
        assert_eq!(checkpoint::read(&cp).unwrap().done, 55);
        // And the run finishes from its checkpoint, bitwise as without the fault.
        finish_from_checkpoint(&out, &cp, swmr, STEPS);
        assert_same_datasets(&reference, &out, "finished after a full disk");
    }
}

#[test]
fn full_disk_on_reopening_refuses_before_touching_the_file() {
    let Some(fs) = full_disk(4 << 20) else {
        return;
    };
    let (out, _, w, _) = started(&fs, 7);
    drop(w);
    let before = std::fs::read(&out).unwrap();
    fs.fill(0);
    refusal(
        Writer::append(&out, &info(), 6, 2, false),
        &format!("{}: disk full: reopening the output needs", out.display()),
    );
    assert_eq!(std::fs::read(&out).unwrap(), before, "untouched");
}
