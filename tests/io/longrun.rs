//! Long runs on clusters, end to end through the binary: SIGTERM during the final quench
//! (checkpoint, exit 130, resume finishes it bitwise), `--max-hours` (exit 3, a chain of
//! jobs ends bitwise), SIGUSR1 (a checkpoint and the run goes on, bitwise), `resume
//! --extend` (run(n) + extend(m) = run(n + m) bitwise at constant temperature, refused
//! where it makes no sense), the log lines' timestamps and the quench's progress, the
//! checkpoint path rules, and the bounds on --threads and memory.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::common::*;

/// Two-component tempering at constant temperatures, with a quench.
fn constant() -> Scene {
    Scene::constant().quench()
}

/// One test at a time: a child inherits the HDF5 files another test has open here.
static SERIAL: Serial = Serial::new();

/// A child whose stderr lines arrive on a channel (and are kept).
struct Watched {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Watched {
    fn spawn(args: &[&str]) -> Watched {
        let mut child = vesica()
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(l);
            }
        });
        Watched {
            child,
            lines,
            seen: vec![],
        }
    }

    /// Waits (at most 60 s) for a line containing `text`; false if the process ended first.
    fn wait_line(&mut self, text: &str) -> bool {
        loop {
            match self.lines.recv_timeout(Duration::from_secs(60)) {
                Ok(l) => {
                    let hit = l.contains(text);
                    self.seen.push(l);
                    if hit {
                        return true;
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return false,
                Err(mpsc::RecvTimeoutError::Timeout) => panic!("no line {text:?} in 60 s"),
            }
        }
    }

    fn finish(mut self) -> (Option<i32>, Vec<String>) {
        let code = self.child.wait().unwrap().code();
        self.seen.extend(self.lines.iter());
        (code, self.seen)
    }
}

fn assert_timestamped(lines: &[String]) {
    for l in lines.iter().filter(|l| !l.starts_with("vesica: ")) {
        let ts = l.split(' ').next().unwrap();
        let ok = ts.len() == 20
            && ts.ends_with('Z')
            && ts.as_bytes()[10] == b'T'
            && ts[..4].chars().all(|c| c.is_ascii_digit());
        assert!(ok, "a log line without a UTC timestamp: {l:?}");
    }
}

fn kept_checkpoint(out: &Path) -> checkpoint::Checkpoint {
    checkpoint::decode(&std::fs::read(checkpoint_of(out)).unwrap()).unwrap()
}

#[test]
fn sigterm_in_the_quench_checkpoints_exits_130_and_resume_finishes_it_bitwise() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let mut iterations = 4000;
    loop {
        // A tolerance below rounding: every FIRE quench runs to its step limit (L-BFGS
        // would stop at the precision floor, far sooner).
        let scene = constant()
            .set("sampler.quench_method", "fire")
            .set("sampler.quench_tolerance", 1e-18)
            .set("sampler.quench_max_iterations", iterations)
            .write(dir.path(), "q.toml");
        let whole = dir.path().join("whole.h5");
        let out = dir.path().join("int.h5");
        for p in [&whole, &out] {
            let _ = std::fs::remove_file(p);
            let _ = std::fs::remove_file(checkpoint_of(p));
        }
        Run::new(&scene).output(&whole).ok();
        let mut w = Watched::spawn(&["run", s(&scene), "-o", s(&out), "--threads", "2"]);
        assert!(w.wait_line("quench: 3 configurations and the best"));
        signal(&w.child, "TERM");
        let (code, lines) = w.finish();
        assert_timestamped(&lines);
        if code == Some(0) {
            // The quench ended before the signal arrived: a longer one.
            assert!(
                iterations < 200_000,
                "every SIGTERM landed after the quench"
            );
            iterations *= 4;
            continue;
        }
        assert_eq!(code, Some(130), "{lines:?}");
        assert_eq!(status_of(&out), "interrupted");
        assert!(
            !hdf5::File::open(&out).unwrap().link_exists("final"),
            "no final records from a stopped quench"
        );
        let cp = kept_checkpoint(&out);
        assert_eq!(cp.done, 600, "the checkpoint is the end of sampling");
        let last = lines.last().unwrap();
        assert!(last.contains("interrupted after 600 sweeps"), "{last}");
        // Resumed on one thread: the quench is done again, exactly.
        let r = vesica()
            .args(["resume", s(&out), "--threads", "1"])
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains("quench slot 0: stopped at the iteration cap"),
            "{err}"
        );
        assert_same_datasets(&whole, &out, "after SIGTERM in the quench and resume");
        break;
    }
}

/// A run chained through time-limited jobs: `--max-hours` far below one block stops
/// each process after its first block (exit 3); the resumes continue until the run is
/// complete, the one that starts at the quench finishing it.
#[test]
fn max_hours_stops_with_exit_3_and_a_chain_of_jobs_ends_bitwise() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = constant()
        .sweeps(300)
        .exchange_every(25)
        .write(dir.path(), "c.toml");
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).ok();
    let out = dir.path().join("chain.h5");
    let h = "1e-9";
    let (code, err) = Run::new(&scene)
        .output(&out)
        .args(["--max-hours", h])
        .code();
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("time limit of --max-hours 1e-9 reached after 25 sweeps"),
        "{err}"
    );
    assert_eq!(status_of(&out), "interrupted");
    assert_eq!(kept_checkpoint(&out).done, 25);
    let mut jobs = 1;
    let mut dones = vec![25];
    loop {
        let (code, err) = code_of(&["resume", s(&out), "-q", "--max-hours", h]);
        jobs += 1;
        assert!(jobs < 40, "the chain does not end");
        match code {
            Some(3) => dones.push(kept_checkpoint(&out).done),
            Some(0) => break,
            c => panic!("resume exited {c:?}: {err}"),
        }
    }
    // One block per job (every 25 sweeps), then one job stopped before the quench
    // (at 300) and one that quenched.
    let expect: Vec<u64> = (1..=12).map(|k| 25 * k).collect();
    assert_eq!(dones, expect);
    assert_eq!(jobs, 13);
    assert_same_datasets(&whole, &out, "after a chain of --max-hours jobs");
    // Bad limits are bad input: exit 2, nothing written.
    for bad in ["0", "-1", "nan", "inf", "-0"] {
        let o = dir.path().join("bad.h5");
        let arg = format!("--max-hours={bad}");
        let (code, err) = Run::new(&scene).loud().output(&o).arg(&arg).code();
        assert_eq!(code, Some(2), "--max-hours {bad}: {err}");
        assert!(
            err.contains("--max-hours") && err.contains("finite number of hours > 0"),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!o.exists() && !checkpoint_of(&o).exists());
        let (code, _) = code_of(&["resume", s(&out), &arg]);
        assert_eq!(code, Some(2));
    }
}

#[test]
fn sigusr1_writes_a_checkpoint_and_the_run_goes_on_bitwise() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let mut sweeps = 3000;
    loop {
        let scene = constant().sweeps(sweeps).write(dir.path(), "u.toml");
        let whole = dir.path().join("whole.h5");
        let out = dir.path().join("usr1.h5");
        for p in [&whole, &out] {
            let _ = std::fs::remove_file(p);
        }
        Run::new(&scene).output(&whole).ok();
        let mut w = Watched::spawn(&["run", s(&scene), "-o", s(&out)]);
        wait_for(&checkpoint_of(&out));
        signal(&w.child, "USR1");
        let got = w.wait_line("SIGUSR1: checkpoint of sweep");
        // Read at once: the run goes on and replaces it at its next checkpoint.
        let taken = std::fs::read(checkpoint_of(&out)).ok();
        let (code, lines) = w.finish();
        assert_eq!(code, Some(0), "{lines:?}");
        if !got {
            assert!(sweeps < 100_000, "every SIGUSR1 landed after the end");
            sweeps *= 4;
            continue;
        }
        assert_timestamped(&lines);
        let line = lines.iter().find(|l| l.contains("SIGUSR1")).unwrap();
        let at: u64 = line
            .split("sweep ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap();
        assert!(at > 0 && at < sweeps, "{line}");
        if let Some(bytes) = taken {
            // Unless a periodic checkpoint replaced it between the line and the read.
            let cp = checkpoint::decode(&bytes).unwrap();
            assert!(cp.done >= at, "{} < {at}", cp.done);
        }
        assert_same_datasets(&whole, &out, "after SIGUSR1");
        break;
    }
}

#[test]
fn extend_continues_a_constant_temperature_run_bitwise() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = constant().write(dir.path(), "c.toml");
    let whole = dir.path().join("whole.h5");
    Run::new(&scene).output(&whole).ok();
    // The complete run keeps the end of its sampling, before the quench.
    let cp = kept_checkpoint(&whole);
    assert_eq!(cp.done, 600);
    let out = dir.path().join("ext.h5");
    Run::new(&scene)
        .output(&out)
        .set("sampler.sweeps", 200)
        .ok();
    assert_eq!(status_of(&out), "complete");
    // The analysis of the old final shape goes with it.
    run_ok(&["analyze", s(&out)]);
    run_ok(&["resume", s(&out), "--extend", "150", "-q", "--threads", "1"]);
    let o = run_ok(&["resume", s(&out), "--extend", "250", "-q"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("600 sweeps"));
    assert_same_datasets(
        &whole,
        &out,
        "run(200) + extend(150) + extend(250) vs run(600)",
    );
    let f = hdf5::File::open(&out).unwrap();
    let stored = attr_text(&f, "scene");
    let g = hdf5::File::open(&whole).unwrap();
    assert_eq!(stored, attr_text(&g, "scene"));
    assert!(f.link_exists("h5md") && !f.link_exists("analysis"));
    drop((f, g));
    run_ok(&["energy", s(&out)]);

    // Restarts at a constant temperature too.
    let scene = constant()
        .set("sampler.kind", "anneal")
        .replicas(2)
        .set("sampler.schedule.kind", "constant")
        .set("sampler.schedule.t_start", 1e-4)
        .write(dir.path(), "a.toml");
    let whole = dir.path().join("awhole.h5");
    let out = dir.path().join("aext.h5");
    Run::new(&scene).output(&whole).ok();
    Run::new(&scene)
        .output(&out)
        .set("sampler.sweeps", 300)
        .ok();
    run_ok(&["resume", s(&out), "--extend", "300", "-q"]);
    assert_same_datasets(&whole, &out, "restarts: run(300) + extend(300) vs run(600)");
}

#[test]
fn extend_is_refused_where_it_makes_no_sense() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let refused = |out: &Path, args: &[&str], says: &str| {
        let before = std::fs::read(out).unwrap();
        let mut all = vec!["resume", s(out)];
        all.extend_from_slice(args);
        let (code, err) = code_of(&all);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(
            std::fs::read(out).unwrap(),
            before,
            "a refusal changed the file"
        );
    };
    // An anneal whose schedule has ended: its checkpoint is not kept, and --extend says why.
    let out = run_scene(dir.path(), "s.toml", &Scene::small(), "anneal.h5");
    assert!(!checkpoint_of(&out).exists());
    refused(&out, &["--extend", "100"], "linear schedule");
    refused(&out, &["--extend", "0"], "--extend: 0 is out of range");
    // Population annealing.
    let pop = Scene::small().set("sampler.kind", "population").replicas(4);
    let out = run_scene(dir.path(), "p.toml", &pop, "pop.h5");
    refused(
        &out,
        &["--extend", "100"],
        "population annealing cannot be extended",
    );
    // A constant-temperature run whose checkpoint was removed.
    let scene = constant().sweeps(100).write(dir.path(), "c.toml");
    let out = dir.path().join("c.h5");
    Run::new(&scene).output(&out).ok();
    std::fs::remove_file(checkpoint_of(&out)).unwrap();
    refused(&out, &["--extend", "100"], "no checkpoint to continue from");
    // Beyond the sweep limit of a scene.
    Run::new(&scene).output(&out).force().ok();
    refused(&out, &["--extend", "18446744073709551615"], "out of range");
}

/// A constant run of n sweeps that is not a multiple of sample_every took a sample at
/// n; extended, that row stays (docs/users.md) and everything resumes consistently.
#[test]
fn extend_off_the_sample_grid_keeps_the_extra_row() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = constant().write(dir.path(), "c.toml");
    let out = dir.path().join("off.h5");
    Run::new(&scene)
        .output(&out)
        .set("sampler.sweeps", 210)
        .ok();
    run_ok(&["resume", s(&out), "--extend", "390", "-q"]);
    let f = hdf5::File::open(&out).unwrap();
    let steps = f
        .dataset("samples/step")
        .unwrap()
        .read_raw::<i64>()
        .unwrap();
    let mut want: Vec<i64> = (0..=600).step_by(25).collect();
    want.insert(9, 210);
    assert_eq!(steps, want);
    drop(f);
    let cp = kept_checkpoint(&out);
    assert_eq!((cp.done, cp.extra_samples), (600, 1));
}

#[test]
fn the_checkpoint_path_is_the_runs_own_file() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = Scene::small().write(d, "s.toml");
    let out = d.join("o.h5");
    std::fs::create_dir(d.join("adir")).unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    Scene::new().seed(1).write(d, "base.toml");
    let based = Scene::small()
        .unset("seed")
        .set("base", "base.toml")
        .write(d, "b.toml");
    let cases: [(&Path, &str, &str); 8] = [
        (&scene, "o.h5", "is the output file itself"),
        (&scene, "./o.h5", "is the output file itself"),
        (&scene, "s.toml", "is the scene file"),
        (&based, "base.toml", "is the base scene"),
        (&scene, "adir", "is a directory"),
        (&scene, "notes.txt", "is not a vesica checkpoint"),
        (&scene, "o.h5.lock", "lock file"),
        (&scene, "missing/c.ckpt", "not a directory"),
    ];
    for (sc, cp, says) in cases {
        let keep: Vec<(PathBuf, Vec<u8>)> = ["s.toml", "b.toml", "base.toml", "notes.txt"]
            .iter()
            .map(|n| (d.join(n), std::fs::read(d.join(n)).unwrap()))
            .collect();
        let set = format!("\"{cp}\"");
        let (code, err) = Run::new(sc)
            .output(&out)
            .set("output.checkpoint", set)
            .code();
        assert_eq!(code, Some(2), "{cp}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("output.checkpoint") && err.contains(says),
            "{cp}: {err}"
        );
        assert!(
            !out.exists() && !d.join("o.h5.lock").exists(),
            "{cp}: something was written"
        );
        for (p, bytes) in keep {
            assert_eq!(
                std::fs::read(&p).unwrap(),
                bytes,
                "{cp}: {} changed",
                p.display()
            );
        }
    }
    // "." and "" say they name no file.
    for cp in [".", "", "sub/..", "x/"] {
        let set = format!("\"{cp}\"");
        let (code, err) = Run::new(&scene)
            .output(&out)
            .set("output.checkpoint", set)
            .code();
        assert_eq!(code, Some(2), "{cp:?}: {err}");
        assert!(err.contains("does not name a file"), "{cp:?}: {err}");
    }
    // A relative checkpoint lives beside the output, whatever the working directory:
    // run from one directory, extended from another.
    let sub = d.join("sub");
    std::fs::create_dir(&sub).unwrap();
    let constant = constant().sweeps(100).write(d, "c.toml");
    let out = sub.join("o.h5");
    let o = vesica()
        .args([
            "run",
            s(&constant),
            "-o",
            "sub/o.h5",
            "-q",
            "--set",
            "output.checkpoint=\"my.ckpt\"",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(sub.join("my.ckpt").exists() && !d.join("my.ckpt").exists());
    let o = vesica()
        .args(["resume", "o.h5", "--extend", "50", "-q"])
        .current_dir(&sub)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(status_of(&out), "complete");
}

#[test]
fn threads_and_memory_are_bounded_before_anything_is_written() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "s.toml");
    let out = dir.path().join("o.h5");
    let most = vesica::commands::max_threads();
    for t in ["100000".to_string(), (most + 1).to_string(), "0".into()] {
        let (code, err) = Run::new(&scene).loud().output(&out).threads(&t).code();
        assert_eq!(code, Some(2), "--threads {t}: {err}");
        assert!(
            err.contains(&format!(
                "--threads: {t} is out of range: must be 1 to {most}"
            )),
            "{err}"
        );
        assert!(!out.exists());
    }
    Run::new(&scene).output(&out).threads(most).ok();
    // 4096 replicas of the largest mesh: about 1 TB, more than any machine here.
    let (code, err) = Run::new(&scene)
        .loud()
        .output(&dir.path().join("big.h5"))
        .set("mesh.p", 100)
        .set("mesh.q", 100)
        .set("sampler.replicas", 4096)
        .code();
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("sampler.replicas") && err.contains("4096 replicas of N = 300002"),
        "{err}"
    );
    assert!(err.contains("of memory, more than the"), "{err}");
    assert!(!dir.path().join("big.h5").exists());
}
