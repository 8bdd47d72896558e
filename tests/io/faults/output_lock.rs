//! One owner per output: a lock held by another process is named (pid, host, since)
//! and released by the OS when the holder dies, then taken over.

use std::io::BufRead;
use std::path::Path;
use std::time::Duration;

use super::SERIAL;
use vesica::os::lock::{self, OutputLock};

/// Not a test of its own: the child process of `a_lock_held_by_another_process_...`.
/// Takes the lock named by VESICA_FAULTS_LOCK, says so, and waits to be killed.
#[test]
#[ignore]
fn lock_holder_child() {
    let Ok(out) = std::env::var("VESICA_FAULTS_LOCK") else {
        return;
    };
    let _lock = OutputLock::acquire(Path::new(&out)).expect("child takes the lock");
    println!("LOCKED");
    use std::io::Write;
    std::io::stdout().flush().unwrap();
    std::thread::sleep(Duration::from_secs(60));
}

/// The harness's name of `lock_holder_child`, which it runs alone in a child process:
/// the module path without the crate (`faults::output_lock::lock_holder_child`).
fn lock_holder_child_name() -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::lock_holder_child"),
        None => "lock_holder_child".to_string(),
    }
}

/// This test binary, set to run `lock_holder_child` alone on `out`.
fn lock_holder_command(out: &Path) -> std::process::Command {
    let mut c = crate::common::command(std::env::current_exe().unwrap());
    c.args([
        "--ignored",
        "--exact",
        &lock_holder_child_name(),
        "--nocapture",
        "--test-threads=1",
    ])
    .env("VESICA_FAULTS_LOCK", out);
    c
}

fn spawn_holder(
    out: &Path,
) -> (
    std::process::Child,
    std::io::Lines<std::io::BufReader<std::process::ChildStdout>>,
) {
    let mut child = lock_holder_command(out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    loop {
        match lines.next() {
            Some(Ok(l)) if l.trim_end().ends_with("LOCKED") => break,
            Some(Ok(_)) => {}
            other => panic!("the lock holder child ended early: {other:?}"),
        }
    }
    (child, lines)
}

#[test]
fn a_lock_held_by_another_process_is_named_and_released_when_it_dies() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.h5");
    let (mut child, _lines) = spawn_holder(&out);
    let pid = child.id();

    let e = OutputLock::acquire(&out).unwrap_err().0;
    let want = format!(
        "{} is being written by process {pid} on host {} since ",
        out.display(),
        lock::hostname()
    );
    assert!(e.starts_with(&want), "{e}");
    assert!(e.ends_with('Z') && !e.contains('\n'), "{e}");
    let h = lock::holder(&out).expect("a holder");
    assert_eq!(h.pid, Some(pid));
    assert_eq!(h.host.as_deref(), Some(lock::hostname().as_str()));

    // SIGKILL: the OS releases the lock; the stale file is taken over.
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        lock::lock_path(&out).exists(),
        "a killed holder leaves its lock file"
    );
    assert_eq!(lock::holder(&out), None, "but no holder");
    let mine = OutputLock::acquire(&out).expect("taken over");
    assert_eq!(lock::holder(&out).unwrap().pid, Some(std::process::id()));
    // And now a child is refused in turn.
    let child = lock_holder_command(&out).output().unwrap();
    assert!(!child.status.success(), "the child must not get the lock");
    let said = String::from_utf8_lossy(&child.stdout) + String::from_utf8_lossy(&child.stderr);
    assert!(
        said.contains(&format!(
            "is being written by process {}",
            std::process::id()
        )),
        "{said}"
    );
    mine.release();
    assert!(!lock::lock_path(&out).exists());
}
