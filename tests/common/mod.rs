//! Helpers shared by the tests of tests/cli, tests/io and tests/physics.
//!
//! A test makes its scene with [`Scene`] (scene.rs: a named scene, then the keys the test
//! is about), runs it with [`Run`] (run.rs: `vesica run`, its arguments named) or, for the
//! other commands, [`run_ok`] / [`outcome`], and reads what came out with the readers
//! below ([`status_of`], [`read_f64`], [`datasets`], [`stderr`]). A full-disk test mounts
//! a [`Tmpfs`] (disk.rs). Every child process starts from [`command`], so that none
//! inherits the HDF5 files another test of the same binary has open.
#![allow(dead_code, unused_imports)]

mod disk;
mod run;
mod scene;

pub use disk::Tmpfs;
pub use run::Run;
pub use scene::{Scene, Type, HARD, SOFT};

// The library's paths the tests use most, named once here (a module move in src/ is
// mended in this one place).
pub use vesica::format::checkpoint;
pub use vesica::os::fault::KILL_AT;

use std::ffi::OsStr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A command for a child process that inherits no file descriptor but its stdio.
///
/// HDF5 opens files without close-on-exec: a child started while any test of this
/// process holds an HDF5 file open would inherit it, with its lock, for as long as the
/// child lives, and a concurrent test writing or resuming that file would find it busy.
/// Each module's own lock once kept this apart within a module, and the modules ran in
/// processes of their own; in one binary the modules share a process, so every child of
/// every test starts here and marks the descriptors above stdio close-on-exec.
pub fn command(program: impl AsRef<OsStr>) -> Command {
    let mut c = Command::new(program);
    // SAFETY: between fork and exec the closure makes only async-signal-safe system
    // calls (close_range, fcntl, getrlimit) and allocates nothing.
    unsafe {
        c.pre_exec(|| {
            close_on_exec_above_stdio();
            Ok(())
        });
    }
    c
}

/// Marks every descriptor from 3 up close-on-exec (stdio, already in place, stays).
fn close_on_exec_above_stdio() {
    // SAFETY: plain system calls on this process's own descriptor table.
    unsafe {
        let all = libc::syscall(
            libc::SYS_close_range,
            3 as libc::c_uint,
            libc::c_uint::MAX,
            libc::CLOSE_RANGE_CLOEXEC,
        );
        if all == 0 {
            return;
        }
        // Kernels before 5.11: one descriptor at a time, up to the process's limit.
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        let top = if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) == 0 {
            lim.rlim_cur.min(1 << 20) as libc::c_int
        } else {
            1024
        };
        for fd in 3..top {
            let flags = libc::fcntl(fd, libc::F_GETFD);
            if flags >= 0 {
                libc::fcntl(fd, libc::F_SETFD, flags | libc::FD_CLOEXEC);
            }
        }
    }
}

/// One test at a time among the tests that hold the same `Serial` (a static of each
/// module, or folder, whose tests spawn runs or open HDF5 files; why, in its comment). A
/// test that failed while holding it does not fail the others: poisoning is ignored.
#[derive(Default)]
pub struct Serial(std::sync::Mutex<()>);

impl Serial {
    pub const fn new() -> Serial {
        Serial(std::sync::Mutex::new(()))
    }

    pub fn hold(&self) -> std::sync::MutexGuard<'_, ()> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

pub fn vesica() -> Command {
    command(env!("CARGO_BIN_EXE_vesica"))
}

pub fn run_ok(args: &[&str]) -> Output {
    let out = vesica().args(args).output().expect("run vesica");
    assert!(
        out.status.success(),
        "vesica {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `vesica ARGS`, whatever its exit.
pub fn outcome(args: &[&str]) -> Output {
    vesica().args(args).output().expect("run vesica")
}

/// `vesica ARGS`, whatever its exit: the exit code and stderr.
pub fn code_of(args: &[&str]) -> (Option<i32>, String) {
    let o = outcome(args);
    (o.status.code(), stderr(&o))
}

/// A child's stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A child's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A refusal: exit 2 and one line on stderr containing every phrase; that line.
pub fn refused(o: &Output, phrases: &[&str]) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit 2 expected: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    for p in phrases {
        assert!(e.contains(p), "says {p:?}: {e}");
    }
    e
}

/// Writes `text` (a scene file that is not TOML, or a base chain) as `dir/name`.
pub fn write_scene(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Writes `scene` as `dir/scene_name` and runs it (`vesica run ... -q`) into `dir/out_name`.
pub fn run_scene(dir: &Path, scene_name: &str, scene: &Scene, out_name: &str) -> PathBuf {
    let out = dir.join(out_name);
    Run::new(&scene.write(dir, scene_name)).output(&out).ok();
    out
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A text attribute of an open vesica file (`scene`, `status`, `format`, ...).
pub fn attr_text(f: &hdf5::Location, name: &str) -> String {
    vesica::os::h5::read_attr_str(f, name).unwrap_or_else(|e| panic!("attribute {name}: {e}"))
}

/// The `status` attribute of a vesica file: running, interrupted or complete.
pub fn status_of(file: &Path) -> String {
    let f = hdf5::File::open(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    attr_text(&f, "status")
}

/// A dataset of a vesica file as f64s, flat.
pub fn read_f64(file: &Path, name: &str) -> Vec<f64> {
    hdf5::File::open(file)
        .unwrap_or_else(|e| panic!("{}: {e}", file.display()))
        .dataset(name)
        .unwrap_or_else(|e| panic!("{}: {name}: {e}", file.display()))
        .read_raw::<f64>()
        .unwrap()
}

/// Status "failed" with a one-line `failure` naming the file: a run stopped cleanly on
/// an error (exit 1), resumable from its last checkpoint.
pub fn assert_failed(file: &Path) {
    assert_eq!(status_of(file), "failed");
    let f = hdf5::File::open(file).unwrap();
    let why = attr_text(&f, "failure");
    assert!(!why.is_empty() && !why.contains('\n'), "{why}");
}

/// Starts `vesica run SCENE -o OUT -q` in the background (stderr kept for the caller),
/// waits for its first checkpoint, then `pause` more.
pub fn spawn_run(scene: &Path, out: &Path, pause: std::time::Duration) -> std::process::Child {
    let child = Run::new(scene).output(out).spawn();
    wait_for(&checkpoint_of(out));
    std::thread::sleep(pause);
    child
}

/// Sends a signal by name (INT, TERM) to a child.
pub fn signal(child: &std::process::Child, name: &str) {
    let ok = command("kill")
        .args([format!("-{name}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success(), "kill -{name} failed");
}

/// The checkpoint vesica keeps beside `out`.
pub fn checkpoint_of(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".checkpoint");
    s.into()
}

/// Waits (at most 30 s) until `p` exists.
pub fn wait_for(p: &Path) {
    let t = std::time::Instant::now();
    while !p.exists() {
        assert!(t.elapsed().as_secs() < 30, "{} never appeared", p.display());
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Asserts that two vesica files hold the same datasets, bit for bit.
pub fn assert_same_datasets(a: &Path, b: &Path, what: &str) {
    let (da, db) = (datasets(a), datasets(b));
    let names = |d: &Vec<(String, Vec<u8>)>| d.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&da), names(&db), "{what}: different datasets");
    for (x, y) in da.iter().zip(&db) {
        assert!(x.1 == y.1, "{} differs {what}", x.0);
    }
}

/// Every dataset of a vesica file, as (name, bytes), for bitwise comparison.
pub fn datasets(file: &Path) -> Vec<(String, Vec<u8>)> {
    let f = hdf5::File::open(file).unwrap();
    let mut out = Vec::new();
    collect(&f, "", &mut out);
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn collect(g: &hdf5::Group, prefix: &str, out: &mut Vec<(String, Vec<u8>)>) {
    for name in g.member_names().unwrap() {
        let path = format!("{prefix}/{name}");
        if let Ok(sub) = g.group(&name) {
            collect(&sub, &path, out);
        } else {
            let ds = g.dataset(&name).unwrap();
            let dt = ds.dtype().unwrap();
            let bytes: Vec<u8> = match dt.size() {
                1 => ds.read_raw::<u8>().unwrap(),
                4 => ds
                    .read_raw::<i32>()
                    .unwrap()
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
                8 if dt.is::<f64>() => ds
                    .read_raw::<f64>()
                    .unwrap()
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
                8 => ds
                    .read_raw::<i64>()
                    .unwrap()
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
                s => panic!("{path}: unexpected element size {s}"),
            };
            out.push((path, bytes));
        }
    }
}
