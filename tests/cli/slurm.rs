//! scripts/slurm_sweep.sh without a cluster: `sbatch` and `scontrol` are stand-ins that
//! record their arguments, and SLURM's signals are sent by hand. Checks how the array is
//! sized (`vesica sweep --count`), that a task runs its point, and the long-run pattern:
//! SLURM's USR1 warning, --max-hours (exit 3), requeueing, and a point finished over
//! three allocations that is bitwise the point of an uninterrupted sweep. Then the same
//! script against a real single-node SLURM (tests/cli/local_slurm.sh): an array, a
//! task killed and requeued, a task warned and requeuing itself, the summary job after
//! the array, and its summary.csv that of a local `vesica sweep`.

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
    // squeue answers the time left of the job (-o %L).
    for (name, answer) in [("sbatch", "4242"), ("scontrol", ""), ("squeue", "1:00:00")] {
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
    Scene::small().write(dir, "small.toml");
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
    // Cores and memory from `vesica sweep --estimate` (one replica; its memory).
    let est = stdout(&outcome(&["sweep", s(&sweep), "-o", "x", "--estimate"]));
    let mem: u64 = est
        .trim()
        .strip_prefix("points=6 threads=1 memory_mib=")
        .unwrap_or_else(|| panic!("{est}"))
        .parse()
        .unwrap();
    // 32 MiB for the program and HDF5, a few kB per vertex (N = 132).
    assert!((32..40).contains(&mem), "{est}");
    assert!(
        l.contains(&format!("--cpus-per-task=1 --mem={mem}M")),
        "{l}"
    );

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

    // Task 4 runs point 4 only, with --max-hours from the hour squeue says is left
    // (less the 300 s of SLURM's warning).
    let o = task(dir.path(), &sweep, &out, 4).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("1:00:00 left: --max-hours 0.916667"),
        "{}",
        text(&o)
    );
    assert!(log(dir.path()).contains("squeue -h -j 77_4 -o %L"));
    let f = hdf5::File::open(out.join("point_004.h5")).unwrap();
    assert_eq!(crate::common::attr_text(&f, "status"), "complete");
    assert!(!out.join("point_003.h5").exists());
    // Outside an array task: refused.
    let o = script_cmd(dir.path(), &sweep, &out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// The pid recorded in a point's lock file while vesica writes it.
fn writer_pid(point: &Path) -> u32 {
    let lock = vesica::os::lock::lock_path(point);
    let t = Instant::now();
    loop {
        if let Some(pid) = vesica::os::lock::holder(point).and_then(|h| h.pid) {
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
    assert_eq!(crate::common::attr_text(&f, "status"), "interrupted");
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

/// A real single-node SLURM on localhost (tests/cli/local_slurm.sh: munged, slurmctld,
/// slurmd in a directory of their own, on two free ports); stopped when dropped.
struct LocalSlurm {
    dir: PathBuf,
    conf: PathBuf,
}

fn local_slurm_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cli/local_slurm.sh")
}

impl LocalSlurm {
    /// None, with a SKIPPED line on stderr, where a real SLURM cannot run: its daemons
    /// are not installed (./scripts/setup.sh installs slurm-wlm and munge) or this is
    /// not root (slurmd starts jobs as their user). Any other failure to start panics.
    fn start(dir: &Path) -> Option<LocalSlurm> {
        let have = |b: &str| {
            crate::common::command("bash")
                .args(["-c", &format!("command -v {b}")])
                .env(
                    "PATH",
                    format!("{}:/usr/sbin:/sbin", std::env::var("PATH").unwrap()),
                )
                .output()
                .is_ok_and(|o| o.status.success())
        };
        let missing: Vec<&str> = ["munged", "mungekey", "slurmctld", "slurmd", "sbatch"]
            .into_iter()
            .filter(|b| !have(b))
            .collect();
        if !missing.is_empty() {
            eprintln!(
                "SKIPPED: the real-SLURM test needs {} (apt-get install slurm-wlm munge; \
                 ./scripts/setup.sh installs them); only the stand-in sbatch was tested",
                missing.join(", ")
            );
            return None;
        }
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!(
                "SKIPPED: the real-SLURM test needs root (slurmd starts jobs as their user); \
                 only the stand-in sbatch was tested"
            );
            return None;
        }
        let port = || {
            std::net::TcpListener::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port()
        };
        let (a, b) = (port(), port());
        let dir = dir.join("slurm");
        let s = LocalSlurm {
            conf: dir.join("slurm.conf"),
            dir,
        };
        let o = s
            .cmd("bash")
            .arg(local_slurm_script())
            .arg("start")
            .arg(&s.dir)
            .args([a.to_string(), b.to_string()])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "local SLURM did not start: {}",
            text(&o)
        );
        Some(s)
    }

    /// A command talking to this SLURM (SLURM_CONF, the sbin directories on the PATH).
    fn cmd(&self, program: &str) -> Command {
        let mut c = crate::common::command(program);
        c.env("SLURM_CONF", &self.conf).env(
            "PATH",
            format!("{}:/usr/sbin:/sbin", std::env::var("PATH").unwrap()),
        );
        c
    }

    fn out(&self, program: &str, args: &[&str]) -> String {
        let o = self.cmd(program).args(args).output().unwrap();
        assert!(o.status.success(), "{program} {args:?}: {}", text(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    }
}

impl Drop for LocalSlurm {
    fn drop(&mut self) {
        let _ = self
            .cmd("bash")
            .arg(local_slurm_script())
            .arg("stop")
            .arg(&self.dir)
            .output();
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// summary.csv without its wall_seconds column (the only one a schedule changes).
fn summary_without_times(p: &Path) -> Vec<Vec<String>> {
    let t = read(p);
    let rows: Vec<Vec<String>> = t
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let w = rows[0].iter().position(|c| c == "wall_seconds").unwrap();
    rows.into_iter()
        .map(|mut r| {
            r.remove(w);
            r
        })
        .collect()
}

#[test]
fn a_real_slurm_runs_the_array_requeues_killed_tasks_and_chains_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let Some(slurm) = LocalSlurm::start(dir.path()) else {
        return;
    };
    let d = dir.path();
    // 4 points of ~2.6e7 moves each (a few seconds): long enough to be stopped running.
    let sweep = sweep_file(d, 200_000, "500.0, 1000.0");
    let out = d.join("out");
    // vesica from the PATH (no VESICA).
    let bin = Path::new(env!("CARGO_BIN_EXE_vesica")).parent().unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let o = slurm
        .cmd("bash")
        .arg(script())
        .args(["submit", "--time=5"])
        .current_dir(d)
        .env("PATH", &path)
        .env_remove("VESICA")
        .env("SWEEP", &sweep)
        .env("OUT", &out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let said = text(&o);
    let job = said
        .split_whitespace()
        .skip_while(|w| *w != "job")
        .nth(1)
        .unwrap_or_else(|| panic!("no job id in {said}"))
        .to_string();
    // The tasks' cores and memory are the sweep's own estimate.
    let est = stdout(&outcome(&["sweep", s(&sweep), "-o", "x", "--estimate"]));
    let mem = est
        .split_whitespace()
        .find_map(|kv| kv.strip_prefix("memory_mib="))
        .unwrap()
        .to_string();
    assert!(est.starts_with("points=4 threads=1 memory_mib="), "{est}");
    let shown = slurm.out("scontrol", &["show", "job", &format!("{job}_0")]);
    assert!(shown.contains("NumCPUs=1"), "{shown}");
    assert!(shown.contains(&format!("MinMemoryNode={mem}M")), "{shown}");
    assert!(shown.contains("TimeLimit=00:05:00"), "{shown}");

    // Task 1 killed as SLURM kills (requeued by hand: SIGTERM to its processes), task 2
    // warned as at its time limit (USR1 to the batch script only, `--signal=B:USR1`):
    // both while their point runs.
    wait_for(&checkpoint_of(&out.join("point_001.h5")));
    slurm.out("scontrol", &["requeue", &format!("{job}_1")]);
    wait_for(&checkpoint_of(&out.join("point_002.h5")));
    slurm.out(
        "scancel",
        &["--batch", "--signal=USR1", &format!("{job}_2")],
    );

    // Until every job of the test is gone. SLURM holds a requeued task back until the
    // credential of its last start expires (BeginTime; cred_expire, 10 s in the test's
    // slurm.conf): released sooner, slurmd kills it ("Job credential revoked") and it
    // never runs again.
    let t = Instant::now();
    // Every distinct queue seen, for the message of a failure.
    let mut seen: Vec<String> = vec![];
    loop {
        let q = slurm.out("squeue", &["-h", "-o", "%i %t %r"]);
        if seen.last() != Some(&q) {
            seen.push(q.clone());
        }
        if q.trim().is_empty() {
            break;
        }
        assert!(
            t.elapsed().as_secs() < 300,
            "jobs still queued after 300 s:\n{q}\n{}",
            read(&slurm.dir.join("slurmctld.log"))
        );
        std::thread::sleep(Duration::from_millis(300));
    }

    let log = |name: &str| read(&d.join(format!("slurm-vesica-sweep-{job}_{name}.out")));
    let (t1, t2) = (log("1"), log("2"));
    // MAX_HOURS from the 5 minutes left (less than twice WARN_SECONDS: half of them),
    // vesica from the PATH, one thread per task.
    let exe = bin.join("vesica");
    for l in [&t1, &t2, &log("0"), &log("3")] {
        // A task may start a second or two into its allocation: 4:5x left then.
        let line = l
            .lines()
            .find(|x| x.contains(" left: --max-hours "))
            .unwrap_or_else(|| panic!("no MAX_HOURS line: {l}"));
        let (left, hours) = line
            .rsplit_once(": ")
            .map(|(a, b)| (a.trim_end_matches(" left").rsplit(' ').next().unwrap(), b))
            .unwrap();
        let (m, s) = left.split_once(':').unwrap();
        let secs: u64 = m.parse::<u64>().unwrap() * 60 + s.parse::<u64>().unwrap();
        assert!((270..=300).contains(&secs), "{line}");
        // Less than twice WARN_SECONDS left: half of it.
        assert_eq!(
            hours,
            format!("--max-hours {:.6}", (secs / 2) as f64 / 3600.0),
            "{line}"
        );
        assert!(l.contains(&format!("{} sweep", exe.display())), "{l}");
        assert!(l.contains("--threads 1"), "{l}");
    }
    assert!(t1.contains("interrupted with a checkpoint"), "{t1}");
    assert!(t1.contains("resume"), "{t1}");
    assert!(
        t1.contains("task 1: done"),
        "{t1}\nqueues seen:\n{}\nslurmctld.log:\n{}",
        seen.join("--\n"),
        read(&slurm.dir.join("slurmctld.log"))
    );
    assert!(t2.contains("SIGUSR1 to vesica"), "{t2}");
    assert!(t2.contains("requeued (restart 1)"), "{t2}");
    assert!(
        t2.contains("SIGUSR1: checkpoint written, going on: point 2 ("),
        "{t2}"
    );
    assert!(t2.contains("task 2: done"), "{t2}");
    for task in ["1", "2"] {
        let shown = slurm.out("scontrol", &["show", "job", &format!("{job}_{task}")]);
        assert!(shown.contains("Restarts=1"), "{shown}");
        assert!(shown.contains("JobState=COMPLETED"), "{shown}");
    }
    // The summary job ran after the array.
    let summary_log = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("slurm-vesica-sweep-summary-")
        })
        .map(|e| read(&e.path()))
        .expect("no summary job log");
    assert!(summary_log.contains("summary:"), "{summary_log}");

    // The same sweep run here, in one process: the same summary (bar the times).
    let local = d.join("local");
    let o = crate::common::command(env!("CARGO_BIN_EXE_vesica"))
        .args(["sweep", sweep.to_str().unwrap(), "-o"])
        .arg(&local)
        .arg("-q")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let (a, b) = (
        summary_without_times(&out.join("summary.csv")),
        summary_without_times(&local.join("summary.csv")),
    );
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
}
