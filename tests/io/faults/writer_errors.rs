//! Writer failures other than a full disk, each reported at once in one line: a
//! directory or an immutable file in the way of the checkpoint, an existing output, and
//! a failed HDF5 write that freezes the file at its last flush.

use super::synthetic_writer::*;
use super::{fixture, SERIAL};
use crate::common::checkpoint;
use crate::common::{datasets, status_of};
use vesica::format::writer::Writer;

#[test]
fn a_directory_in_the_way_of_the_checkpoint_is_reported_at_the_first_write() {
    let _f = fixture();
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.h5");
    let cp = dir.path().join("o.h5.checkpoint");
    std::fs::create_dir(&cp).unwrap();
    std::fs::write(cp.join("keep"), "mine").unwrap();
    let w = Writer::create(&out, &info(), false).unwrap();
    w.sample(sample(0));
    w.frame(frame(0));
    let e = w.checkpoint_sync(cp_at(0, 1, 1), cp.clone()).unwrap_err();
    assert_eq!(
        e,
        format!(
            "{}: cannot write the checkpoint: a directory is in the way (Is a directory); \
             no checkpoint was written",
            cp.display()
        )
    );
    assert_eq!(w.failure().as_deref(), Some(e.as_str()));
    drop(w);
    assert_no_reserve_left(&out);
    assert_eq!(std::fs::read_to_string(cp.join("keep")).unwrap(), "mine");
    assert!(!checkpoint::tmp_path(&cp).exists());
    // A clean stop on an error says so (issue 21, item 10): "failed", and why.
    crate::common::assert_failed(&out);
    let f = hdf5::File::open(&out).unwrap();
    assert_eq!(vesica::os::h5::stored_rows(&f).unwrap(), (1, 1));
    drop(f);
    // With nothing to resume from, the driver discards the file it created.
    std::fs::remove_file(&out).unwrap();
    let w = Writer::create(&out, &info(), false).unwrap();
    w.sample(sample(0));
    w.frame(frame(0));
    assert!(w.checkpoint_sync(cp_at(0, 1, 1), cp.clone()).is_err());
    w.discard().unwrap();
    assert!(!out.exists());
    assert!(cp.join("keep").exists());
}

#[test]
fn an_existing_file_is_never_replaced_by_create() {
    let _f = fixture();
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.h5");
    std::fs::write(&out, "precious").unwrap();
    assert!(Writer::create(&out, &info(), false).is_err());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}

#[test]
fn a_failed_hdf5_write_freezes_the_file_at_its_last_flush() {
    let _f = fixture();
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.h5");
    let cp = dir.path().join("o.h5.checkpoint");
    let w = Writer::create(&out, &info(), false).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, 7, &mut rows);
    w.sync().unwrap();
    // More unflushed rows, then a record HDF5 refuses (a row of the wrong shape).
    w.sample(sample(7));
    let mut bad = sample(8);
    bad.drift = vec![0.0; R - 1];
    w.sample(bad);
    let e = w.sync().unwrap_err();
    assert_one_line(&e);
    assert!(
        e.starts_with(&format!("{}: writing a sample failed: ", out.display())),
        "{e}"
    );
    assert!(e.ends_with("(sweep 5)"), "{e}");
    drop(w);
    // The file is as at its last flush: it opens, every dataset reads.
    assert_eq!(status_of(&out), "running");
    let f = hdf5::File::open(&out).unwrap();
    let stored = vesica::os::h5::stored_rows(&f).unwrap();
    drop(f);
    assert_no_reserve_left(&out);
    // Frozen at the failure: the rows sent after the last flush never reached the
    // disk (HDF5's close could not flush them half-way).
    assert_eq!(stored, rows, "the last flushed rows");
    let _ = datasets(&out);
}

#[test]
fn an_immutable_checkpoint_is_reported_at_once() {
    let _f = fixture();
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.h5");
    let cp = dir.path().join("o.h5.checkpoint");
    std::fs::write(&cp, "old").unwrap();
    let chattr = |flag: &str| {
        crate::common::command("chattr")
            .args([flag])
            .arg(&cp)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !chattr("+i") {
        eprintln!("SKIPPED: chattr +i is not available here; immutable-checkpoint case not run");
        return;
    }
    let w = Writer::create(&out, &info(), false).unwrap();
    w.sample(sample(0));
    w.frame(frame(0));
    let e = w.checkpoint_sync(cp_at(0, 1, 1), cp.clone());
    drop(w);
    chattr("-i");
    let e = e.unwrap_err();
    assert_eq!(
        e,
        format!(
            "{}: cannot write the checkpoint: permission denied (Operation not permitted); \
             no checkpoint was written",
            cp.display()
        )
    );
    assert_eq!(std::fs::read_to_string(&cp).unwrap(), "old");
    assert!(!checkpoint::tmp_path(&cp).exists());
    // A clean stop on an error says so (issue 21, item 10): "failed", and why.
    crate::common::assert_failed(&out);
}
