//! Sweeps beside other vesica processes (each test here holds CHILD exclusively): a
//! point killed mid-run is resumed bit for bit, the command's progress lines, and
//! --max-hours stopping each job with a chain of jobs ending bitwise.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use super::*;
use crate::common::status_of;
use vesica::sweep::{run_sweep, Action};

#[test]
fn an_incomplete_point_is_resumed_from_its_checkpoint_or_run_again() {
    let _g = CHILD.write().unwrap_or_else(|e| e.into_inner());
    // One long point, killed mid-run by SIGKILL as a separate `vesica run`.
    let one = r#"
base = "base.toml"
[grid]
"energy.theta_c_deg" = [6.0]
[set]
"sampler.sweeps" = 100000
"output.checkpoint_every" = 1000
"output.frame_every" = 10000
"output.sample_every" = 100
"#;
    let (d, file, out) = setup(one);
    let sw = sweep::load(&file).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    let p0 = out.join("point_000.h5");
    let cp = out.join("point_000.h5.checkpoint");
    let mut args = vec![
        "run".to_string(),
        d.path().join("base.toml").display().to_string(),
        "-o".into(),
        p0.display().to_string(),
        "-q".into(),
    ];
    for o in &sw.point(0).unwrap().overrides {
        args.push("--set".into());
        args.push(o.clone());
    }
    let mut child = crate::common::vesica()
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !cp.exists() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(50));
    child.kill().unwrap();
    child.wait().unwrap();
    let killed_mid_run = status_of(&p0) != "complete";

    let rep = run_sweep(&file, &out, None, 1, false).unwrap();
    if killed_mid_run {
        assert_eq!(rep.points[0].action, Action::Resumed);
    } else {
        eprintln!("the kill came after the end: nothing to resume");
        assert_eq!(rep.points[0].action, Action::Skipped);
    }
    assert_eq!(status_of(&p0), "complete");
    assert!(!cp.exists());
    // Bit for bit the uninterrupted run.
    let whole = d.path().join("whole");
    let t = Instant::now();
    run_sweep(&file, &whole, None, 1, false).unwrap();
    eprintln!(
        "one point of 100000 sweeps: {:.2} s",
        t.elapsed().as_secs_f64()
    );
    let (a, b) = (
        crate::common::datasets(&p0),
        crate::common::datasets(&whole.join("point_000.h5")),
    );
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x == y, "{} differs after the resume", x.0);
    }

    // An incomplete file without a checkpoint is removed and run again.
    let p = whole.join("point_000.h5");
    let wall = attr_f64(&p, "wall_seconds");
    vesica::os::h5::attr_str(&hdf5::File::open_rw(&p).unwrap(), "status", "running").unwrap();
    let rep = run_sweep(&file, &whole, None, 1, false).unwrap();
    assert_eq!(rep.points[0].action, Action::Ran);
    assert_eq!(status_of(&p), "complete");
    assert_ne!(attr_f64(&p, "wall_seconds"), wall);
    // A file that is not a vesica file (another program's, or a damaged one) is refused
    // untouched without --force (issue 21, item 6), and replaced with it.
    std::fs::write(&p, b"garbage").unwrap();
    let msg = match run_sweep(&file, &whole, None, 1, false) {
        Err(vesica::error::RunError::Input(e)) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    };
    assert!(
        msg.contains("point_000.h5") && msg.contains("--force"),
        "{msg}"
    );
    assert_eq!(std::fs::read(&p).unwrap(), b"garbage");
    let rep = run_sweep(&file, &whole, None, 1, true).unwrap();
    assert_eq!(rep.points[0].action, Action::Ran);
    assert_eq!(status_of(&p), "complete");
}

#[test]
fn the_command_reports_progress_with_timestamps_and_an_eta() {
    let _g = CHILD.write().unwrap_or_else(|e| e.into_inner());
    let (_d, file, out) = setup(GRID);
    let o = crate::common::vesica()
        .args([
            "sweep",
            file.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--jobs",
            "1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().collect();
    let stamped = |l: &str| {
        let b = l.as_bytes();
        l.len() > 21
            && b[..4].iter().all(u8::is_ascii_digit)
            && b[4] == b'-'
            && b[10] == b'T'
            && b[19] == b'Z'
            && l[20..].starts_with(" vesica sweep: ")
    };
    assert!(lines.iter().all(|l| stamped(l)), "{err}");
    assert!(lines[0].contains("4 of 4 points to run"), "{err}");
    let done: Vec<&&str> = lines
        .iter()
        .filter(|l| l.contains(" complete in "))
        .collect();
    assert_eq!(done.len(), 4, "{err}");
    for (k, l) in done.iter().enumerate() {
        assert!(
            l.contains(&format!("[{}/4 points, elapsed ", k + 1)) && l.contains(", ETA "),
            "{l}"
        );
    }
    assert!(done[3].contains("ETA 0.0 s]"), "{}", done[3]);
    // Timestamps in order.
    let stamps: Vec<&str> = lines.iter().map(|l| &l[..20]).collect();
    let sorted = {
        let mut s = stamps.clone();
        s.sort();
        s
    };
    assert_eq!(stamps, sorted);
    // `--count` prints the number alone.
    let o = crate::common::vesica()
        .args(["sweep", file.to_str().unwrap(), "-o", "unused", "--count"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), "4\n");
}

/// `sweep --max-hours`: a limit far below one block stops each job after the first
/// block of one point (exit 3, nothing else started); the same command, job after job,
/// ends the sweep with every point and the summary as an uninterrupted sweep's.
#[test]
fn max_hours_stops_a_sweep_with_exit_3_and_a_chain_of_jobs_ends_bitwise() {
    let _g = CHILD.write().unwrap_or_else(|e| e.into_inner());
    let (_d, file, out) = setup(GRID);
    let whole = out.with_file_name("whole");
    let (f, w, o) = (
        file.to_str().unwrap(),
        whole.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let run = |args: &[&str]| {
        let r = crate::common::vesica().args(args).output().unwrap();
        (
            r.status.code(),
            String::from_utf8_lossy(&r.stderr).into_owned(),
        )
    };
    assert_eq!(run(&["sweep", f, "-o", w, "--jobs", "1", "-q"]).0, Some(0));
    let mut jobs = 0;
    loop {
        let (code, err) = run(&[
            "sweep",
            f,
            "-o",
            o,
            "--jobs",
            "2",
            "-q",
            "--max-hours",
            "1e-9",
        ]);
        jobs += 1;
        assert!(jobs < 60, "the chain does not end: {err}");
        match code {
            Some(3) => {
                assert!(err.contains(": stopped by --max-hours 1e-9: "), "{err}");
                assert!(
                    err.contains("run the same `vesica sweep` again to continue"),
                    "{err}"
                );
                assert!(
                    !out.join("summary.csv").exists(),
                    "a summary before the end"
                );
            }
            Some(0) => break,
            c => panic!("sweep exited {c:?}: {err}"),
        }
    }
    // 4 points of 100 sweeps in blocks of 50: more than one job each, never all in one.
    assert!(jobs > 4, "{jobs} jobs");
    for i in 0..4 {
        let name = format!("point_00{i}.h5");
        crate::common::assert_same_datasets(&whole.join(&name), &out.join(&name), &name);
    }
    let strip = |p: &Path| {
        let (h, rows) = csv_rows(p);
        let wall = h.iter().position(|c| c == "wall_seconds").unwrap();
        rows.into_iter()
            .map(|mut r| {
                r.remove(wall);
                r
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        strip(&whole.join("summary.csv")),
        strip(&out.join("summary.csv"))
    );
    // A bad limit is bad input: exit 2.
    for bad in ["0", "-1", "nan", "inf"] {
        let (code, err) = run(&["sweep", f, "-o", o, "--max-hours", bad]);
        assert_eq!(code, Some(2), "--max-hours {bad}: {err}");
    }
}

/// SIGUSR1 to `vesica sweep` with two points running at once: each writes a checkpoint
/// (the driver takes one request per signal, so the sweep asks again until both have)
/// and goes on, and one timestamped line says at which sweep each point is.
#[test]
fn sigusr1_checkpoints_every_running_point_and_says_where_each_is() {
    use std::io::{BufRead, BufReader};
    let _g = CHILD.write().unwrap_or_else(|e| e.into_inner());
    // Long points whose scheduled checkpoints (every 10^6 sweeps, seconds away) come
    // after the signal: the checkpoints seen after it are the signal's.
    let (_d, file, out) = setup(
        "base = \"base.toml\"\n[grid]\n\"material.fvk\" = [50.0, 800.0]\n[set]\n\
         \"sampler.sweeps\" = 3000000\n\"output.checkpoint_every\" = 1000000\n",
    );
    let mut child = crate::common::vesica()
        .args(["sweep", file.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .args(["--jobs", "2", "--threads", "2"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let points = [out.join("point_000.h5"), out.join("point_001.h5")];
    let t = Instant::now();
    // Running, with the checkpoint a run writes as it starts.
    while !points.iter().all(|p| {
        vesica::os::lock::holder(p).and_then(|h| h.pid).is_some()
            && crate::common::checkpoint::read(&crate::common::checkpoint_of(p)).is_ok()
    }) {
        assert!(t.elapsed().as_secs() < 30, "the points never started");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let before: Vec<u64> = points
        .iter()
        .map(|p| {
            crate::common::checkpoint::read(&crate::common::checkpoint_of(p))
                .unwrap()
                .done
        })
        .collect();
    crate::common::signal(&child, "USR1");
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let line = loop {
        let l = lines
            .next()
            .expect("no SIGUSR1 line before the end")
            .unwrap();
        if l.contains("SIGUSR1") {
            break l;
        }
    };
    // Both checkpoints are on disk, at the sweeps the line names or later: a point
    // may take the request made again for the other and checkpoint twice.
    for (i, p) in points.iter().enumerate() {
        let cp = crate::common::checkpoint::read(&crate::common::checkpoint_of(p)).unwrap();
        let what = format!(
            "point {i} (material.fvk={}) at sweep ",
            ["50.0", "800.0"][i]
        );
        let at: u64 = line
            .split(&what)
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no {what:?} in {line}"));
        assert!(line.contains(&format!("{what}{at} of 3000000")), "{line}");
        // After the checkpoint before the signal, before the first scheduled one (without
        // the sweep asking again, the second point would only show that, at 10^6).
        assert!(
            before[i] < at && at <= cp.done && cp.done < 1_000_000,
            "point {i}: {} before, {at} in the line, {} on disk",
            before[i],
            cp.done
        );
    }
    assert!(line.contains(" vesica sweep: SIGUSR1: checkpoint written, going on: "));
    // It goes on; SIGTERM then stops it with exit 130.
    assert!(child.try_wait().unwrap().is_none());
    crate::common::signal(&child, "TERM");
    for l in lines.map_while(Result::ok) {
        eprintln!("{l}");
    }
    assert_eq!(child.wait().unwrap().code(), Some(130));
}
