//! Faults and misuse at the I/O layer: one owner per output (the lock, in-process and
//! across processes, a killed holder), damaged and edited checkpoints (a corpus, each
//! refused in one line), writer failures reported at once, and a full disk (a tiny
//! tmpfs; skipped with a message where it cannot be mounted) that never leaves an
//! unreadable file. Here: the real checkpoint the other files start from.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

use crate::common::*;

mod checkpoint_verification;
mod full_disk;
mod output_lock;
mod synthetic_writer;
mod writer_errors;

/// One test at a time where children are spawned or HDF5 files opened: a child inherits
/// the HDF5 files (and their locks) that another test has open in this process.
static SERIAL: Serial = Serial::new();

/// Two-type tempering on (3,2), four slots, checkpoints every 50 sweeps of a million.
fn scene() -> Scene {
    Scene::tempering()
        .seed(3)
        .fractions(&[0.8, 0.2])
        .sweeps(SWEEPS)
        .checkpoint_every(50)
}
const SWEEPS: u64 = 1_000_000;
const SLOTS: usize = 4;
const N: usize = 10 * (9 + 6 + 4) + 2;

struct Fixture {
    _dir: tempfile::TempDir,
    out: PathBuf,
    cp_path: PathBuf,
    bytes: Vec<u8>,
    scene: String,
    stored: (u64, u64),
}

/// A real checkpoint: a tempering run with two types, interrupted by SIGINT.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let _s = SERIAL.hold();
        let dir = tempfile::tempdir().unwrap();
        let scene = scene().write(dir.path(), "s.toml");
        let out = dir.path().join("o.h5");
        let mut child = spawn_run(&scene, &out, Duration::from_millis(300));
        signal(&child, "INT");
        let st = child.wait().unwrap();
        assert_eq!(st.code(), Some(130));
        let cp_path = crate::common::checkpoint_of(&out);
        // The run writes the binary checkpoint; the edits of the corpus are made to its
        // JSON form (format_version 2, still read), whose fields have names.
        let written = checkpoint::read(&cp_path).unwrap();
        assert_eq!(written.format_version, checkpoint::FORMAT_VERSION);
        let bytes = checkpoint::encode_json(&written).unwrap();
        std::fs::write(&cp_path, &bytes).unwrap();
        let f = hdf5::File::open(&out).unwrap();
        let scene = attr_text(&f, "scene");
        let stored = vesica::os::h5::stored_rows(&f).unwrap();
        drop(f);
        Fixture {
            _dir: dir,
            out,
            cp_path,
            bytes,
            scene,
            stored,
        }
    })
}
