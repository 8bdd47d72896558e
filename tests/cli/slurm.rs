//! scripts/slurm_sweep.sh without a cluster: `sbatch` and `scontrol` are stand-ins that
//! record their arguments, and SLURM's signals are sent by hand. Checks how the array is
//! sized (`vesica sweep --count`), that a task runs its point, and the long-run pattern:
//! SLURM's USR1 warning, --max-hours (exit 3), requeueing, and a point finished over
//! three allocations that is bitwise the point of an uninterrupted sweep.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm_sweep.sh")
}

/// A directory of stand-ins for SLURM's commands, each appending its arguments to
/// `slurm.log` beside them; `sbatch --parsable` answers with a job id.
fn fake_slurm(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let log = dir.join("slurm.log");
    for (name, answer) in [("sbatch", "4242"), ("scontrol", "")] {
        let p = bin.join(name);
        std::fs::write(
            &p,
            format!(
                "#!/bin/bash\necho \"{name} $*\" >> '{}'\n[ -n '{answer}' ] && echo '{answer}'\nexit 0\n",
                log.display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin
}

fn log(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("slurm.log")).unwrap_or_default()
}

fn script_cmd(dir: &Path, sweep: &Path, out: &Path) -> Command {
    let bin = fake_slurm(dir);
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let mut c = crate::common::command("bash");
    c.arg(script())
        .current_dir(dir)
        .env("PATH", path)
        .env("SWEEP", sweep)
        .env("OUT", out)
        .env("VESICA", env!("CARGO_BIN_EXE_vesica"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_RESTART_COUNT");
    c
}

fn task(dir: &Path, sweep: &Path, out: &Path, index: usize) -> Command {
    let mut c = script_cmd(dir, sweep, out);
    c.env("SLURM_ARRAY_TASK_ID", index.to_string())
        .env("SLURM_ARRAY_JOB_ID", "77")
        .env("SLURM_JOB_ID", "78");
    c
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn sweep_file(dir: &Path, sweeps: u64, fvk: &str) -> PathBuf {
    write_scene(dir, "small.toml", SMALL);
    let p = dir.join("sweep.toml");
    std::fs::write(
        &p,
        format!(
            "base = \"small.toml\"\n[grid]\n\"material.fvk\" = [{fvk}]\n\
             \"sampler.step\" = [0.04, 0.05]\n[set]\n\"sampler.sweeps\" = {sweeps}\n"
        ),
    )
    .unwrap();
    p
}

#[test]
fn submit_sizes_the_array_with_vesica_and_a_task_runs_its_point() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = sweep_file(dir.path(), 200, "500.0, 1000.0, 2000.0");
    let out = dir.path().join("out");
    let o = script_cmd(dir.path(), &sweep, &out)
        .arg("submit")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let l = log(dir.path());
    // 3 x 2 points: tasks 0-5, and the summary job after the array job 4242.
    assert!(l.contains("--array=0-5"), "{l}");
    assert!(l.contains("--dependency=afterany:4242"), "{l}");
    assert!(text(&o).contains("tasks 0-5"));

    // A bad sweep file: vesica's one-line reason, exit 2, nothing submitted.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "base = \"small.toml\"\n[grid]\n\"material.nope\" = [1.0]\n",
    )
    .unwrap();
    std::fs::remove_file(dir.path().join("slurm.log")).unwrap();
    let o = script_cmd(dir.path(), &bad, &out)
        .arg("submit")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("material.nope"), "{}", text(&o));
    assert_eq!(log(dir.path()), "");

    // Task 4 runs point 4 only.
    let o = task(dir.path(), &sweep, &out, 4).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let f = hdf5::File::open(out.join("point_004.h5")).unwrap();
    assert_eq!(
        vesica::io::h5::read_attr_str(&f, "status").unwrap(),
        "complete"
    );
    assert!(!out.join("point_003.h5").exists());
    // Outside an array task: refused.
    let o = script_cmd(dir.path(), &sweep, &out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// The pid recorded in a point's lock file while vesica writes it.
fn writer_pid(point: &Path) -> u32 {
    let lock = vesica::io::lock::lock_path(point);
    let t = Instant::now();
    loop {
        if let Some(pid) = vesica::io::lock::holder(point).and_then(|h| h.pid) {
            return pid;
        }
        assert!(t.elapsed().as_secs() < 30, "{} never held", lock.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn kill(pid: u32, sig: &str) {
    assert!(crate::common::command("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .unwrap()
        .success());
}

fn finish(child: Child) -> Output {
    child.wait_with_output().unwrap()
}

#[test]
fn a_long_point_goes_on_over_requeued_allocations_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    // Long enough (1.3e7 moves, over a second at 1e7 moves/s) for the signals below to
    // arrive while it runs; the first ones are sent as soon as it holds its lock.
    let sweep = sweep_file(dir.path(), 100_000, "2000.0");
    let out = dir.path().join("out");
    let point = out.join("point_001.h5");

    // First allocation: SLURM's warning (USR1 to the batch script), then its SIGTERM.
    let child = task(dir.path(), &sweep, &out, 1)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&checkpoint_of(&point));
    let pid = writer_pid(&point);
    kill(child.id(), "USR1");
    let t = Instant::now();
    while !log(dir.path()).contains("scontrol requeue 77_1") {
        assert!(t.elapsed().as_secs() < 30, "no requeue after the warning");
        std::thread::sleep(Duration::from_millis(10));
    }
    kill(pid, "TERM");
    let o = finish(child);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("SIGUSR1 to vesica"), "{}", text(&o));
    let f = hdf5::File::open(&point).unwrap();
    assert_eq!(
        vesica::io::h5::read_attr_str(&f, "status").unwrap(),
        "interrupted"
    );
    drop(f);

    // Second: the point has a checkpoint, so the task resumes it with --max-hours
    // (1e-6 h, 3.6 ms: far less than the rest of the run), which stops it with exit 3:
    // requeued again.
    let o = task(dir.path(), &sweep, &out, 1)
        .env("MAX_HOURS", "1e-6")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("resume"), "{}", text(&o));
    assert!(text(&o).contains("stopped by --max-hours"), "{}", text(&o));
    assert_eq!(log(dir.path()).matches("scontrol requeue 77_1").count(), 2);
    // At the restart limit, no more requeues.
    let o = task(dir.path(), &sweep, &out, 1)
        .env("MAX_HOURS", "1e-6")
        .env("SLURM_RESTART_COUNT", "20")
        .output()
        .unwrap();
    assert!(text(&o).contains("restarts already"), "{}", text(&o));
    assert_eq!(log(dir.path()).matches("scontrol requeue").count(), 2);

    // Third: to the end.
    let o = task(dir.path(), &sweep, &out, 1).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("done"));

    // The same point, run by one uninterrupted sweep task.
    let straight = dir.path().join("straight");
    let o = task(dir.path(), &sweep, &straight, 1).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // A resume adds the H5MD view (links onto the same datasets), a sweep point has
    // none; the sweep analyses the points it completes (the summary job does the
    // others): compare the run's own datasets.
    let own = |p: &Path| -> Vec<(String, Vec<u8>)> {
        datasets(p)
            .into_iter()
            .filter(|(name, _)| {
                ![
                    "/h5md",
                    "/particles",
                    "/observables",
                    "/connectivity",
                    "/analysis",
                ]
                .iter()
                .any(|v| name.starts_with(v))
            })
            .collect()
    };
    let (a, b) = (own(&straight.join("point_001.h5")), own(&point));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 15, "{}", a.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.0, y.0);
        assert!(x.1 == y.1, "{} differs over three allocations", x.0);
    }
}
