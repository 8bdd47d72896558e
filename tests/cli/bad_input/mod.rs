//! Bad input, as a user meets it: every malformed scene of `tests/bad_input/`, bad
//! command-line values, and `vesica resume` / `vesica energy` on broken files.
//!
//! The contract (README, docs/scene.md): exit code 2 and ONE line on stderr naming the
//! file, the key path (for scene errors) and the reason / allowed range; no panic, no
//! backtrace; no output file created or overwritten. Here: running vesica on a bad input
//! and checking its report against that contract.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::vesica;

mod broken_files;
mod corpus;
mod run_paths;

/// A case that does not finish in this time (e.g. validation missing and a run started)
/// is killed and reported.
const TIMEOUT: Duration = Duration::from_secs(60);

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_input")
}

/// A valid scene that runs in well under a second.
fn valid() -> crate::common::Scene {
    crate::common::Scene::new()
        .seed(3)
        .mesh(3, 1)
        .material(2.0, 2000.0)
        .sweeps(200)
        .sample_every(20)
        .frame_every(50)
        .checkpoint_every(50)
}

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    timed_out: bool,
}

/// HDF5 opens files without close-on-exec: a vesica child started while this process
/// holds an HDF5 file open would inherit it, and its lock. Children run under the read
/// side; in-process HDF5 access takes the write side, so the two never overlap.
static H5: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn h5_here() -> std::sync::RwLockWriteGuard<'static, ()> {
    H5.write().unwrap_or_else(|e| e.into_inner())
}

/// Runs vesica with `args` in `cwd`, killing it after `TIMEOUT`.
fn run_in(cwd: &Path, args: &[String]) -> Outcome {
    let _children = H5.read().unwrap_or_else(|e| e.into_inner());
    let mut child = vesica()
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start vesica");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = Vec::new();
        std::io::Read::read_to_end(&mut out, &mut s).ok();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = Vec::new();
        std::io::Read::read_to_end(&mut err, &mut s).ok();
        s
    });
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for vesica") {
            break s;
        }
        if start.elapsed() > TIMEOUT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait for killed vesica");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome {
        code: status.code(),
        stdout: String::from_utf8_lossy(&t_out.join().unwrap()).into_owned(),
        stderr: String::from_utf8_lossy(&t_err.join().unwrap()).into_owned(),
        timed_out,
    }
}

fn s(p: &Path) -> String {
    p.to_str().expect("utf-8 path").to_string()
}

/// `run SCENE -o OUT -q`, as `run_in` takes it.
fn run_args(scene: &Path, out: &Path) -> Vec<String> {
    crate::common::Run::new(scene)
        .output(out)
        .argv()
        .into_iter()
        .map(|a| a.into_string().expect("utf-8 argument"))
        .collect()
}

/// Does `msg` name `key`: literally, or as `parent` and `leaf` in backticks?
fn names_key(msg: &str, key: &str) -> bool {
    if msg.contains(key) {
        return true;
    }
    match key.rsplit_once('.') {
        Some((parent, leaf)) => {
            msg.contains(&format!("`{parent}`")) && msg.contains(&format!("`{leaf}`"))
        }
        None => false,
    }
}

/// What is wrong with the way vesica reported a bad input (empty: nothing).
fn contract_violations(o: &Outcome, file: Option<&Path>, key: Option<&str>) -> Vec<String> {
    let mut bad = Vec::new();
    if o.timed_out {
        bad.push(format!("did not finish within {TIMEOUT:?} (killed)"));
    }
    if o.code != Some(2) {
        bad.push(format!("exit code {:?}, expected 2", o.code));
    }
    let err = o.stderr.trim_end();
    let n = err.lines().count();
    if n != 1 {
        bad.push(format!("{n} lines on stderr, expected exactly one"));
    }
    for marker in ["panicked", "stack backtrace", "RUST_BACKTRACE"] {
        if err.contains(marker) {
            bad.push(format!("stderr contains {marker:?}"));
        }
    }
    if let Some(f) = file {
        let name = f.file_name().unwrap().to_string_lossy();
        if !err.contains(name.as_ref()) {
            bad.push(format!("stderr does not name the file {name:?}"));
        }
    }
    if let Some(k) = key {
        // The key must be named by the message itself, not found inside the file's path.
        let msg = match file {
            Some(f) => err.replace(&s(f), "<file>"),
            None => err.to_string(),
        };
        if !names_key(&msg, k) {
            bad.push(format!("stderr does not name the key `{k}`"));
        }
    }
    bad
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Adds a problem to `bad` unless `dir` holds exactly the files `kept` (sorted).
fn only_files(dir: &Path, kept: &[&str], bad: &mut Vec<String>) {
    let left = entries(dir);
    if left != kept {
        bad.push(format!("files were created: {left:?}"));
    }
}

fn report(what: &str, o: &Outcome, bad: &[String]) -> String {
    format!(
        "{what}\n  problems:\n    - {}\n  exit code: {:?}\n  stderr:\n{}\n  stdout:\n{}",
        bad.join("\n    - "),
        o.code,
        indent(&o.stderr),
        indent(&o.stdout)
    )
}

fn indent(t: &str) -> String {
    if t.trim().is_empty() {
        return "    (empty)".into();
    }
    t.trim_end()
        .lines()
        .take(20)
        .map(|l| format!("    | {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}
