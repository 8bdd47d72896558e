//! Faults and misuse at the I/O layer: one owner per output (the lock, in-process and
//! across processes, a killed holder), damaged and edited checkpoints (a corpus, each
//! refused in one line), writer failures reported at once, and a full disk (a tiny
//! tmpfs; skipped with a message where it cannot be mounted) that never leaves an
//! unreadable file.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use crate::common::*;
use serde_json::{json, Value};
use vesica::io::checkpoint::{self, Checkpoint, Expected};
use vesica::io::lock::{self, OutputLock};

/// One test at a time where children are spawned or HDF5 files opened: a child inherits
/// the HDF5 files (and their locks) that another test has open in this process.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

// ---------------------------------------------------------------------------------
// 1. One owner per output.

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
/// the module path without the crate (`faults::lock_holder_child`).
fn lock_holder_child_name() -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::lock_holder_child"),
        None => "lock_holder_child".to_string(),
    }
}

fn spawn_holder(
    out: &Path,
) -> (
    std::process::Child,
    std::io::Lines<std::io::BufReader<std::process::ChildStdout>>,
) {
    let mut child = crate::common::command(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            &lock_holder_child_name(),
            "--nocapture",
            "--test-threads=1",
        ])
        .env("VESICA_FAULTS_LOCK", out)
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
    let _s = serial();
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
    let child = crate::common::command(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            &lock_holder_child_name(),
            "--nocapture",
            "--test-threads=1",
        ])
        .env("VESICA_FAULTS_LOCK", &out)
        .output()
        .unwrap();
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

// ---------------------------------------------------------------------------------
// 4. Checksummed, verified checkpoints.

const SCENE: &str = r#"
seed = 3
[mesh]
p = 3
q = 2
[material]
line_tension = 0.01
[[material.types]]
name = "hard"
eps = 2.0
kappa = 0.2
fraction = 0.8
[[material.types]]
name = "soft"
eps = 2.0
kappa = 0.02
fraction = 0.2
[sampler]
kind = "tempering"
sweeps = 1000000
replicas = 4
t_min = 1e-4
t_max = 1e-2
exchange_every = 5
[output]
sample_every = 20
frame_every = 100
checkpoint_every = 50
"#;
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
        let _s = serial();
        let dir = tempfile::tempdir().unwrap();
        let scene = write_scene(dir.path(), "s.toml", SCENE);
        let out = dir.path().join("o.h5");
        let mut child = spawn_run(&scene, &out, Duration::from_millis(300));
        signal(&child, "INT");
        let st = child.wait().unwrap();
        assert_eq!(st.code(), Some(130));
        let cp_path = crate::common::checkpoint_of(&out);
        let bytes = std::fs::read(&cp_path).unwrap();
        let f = hdf5::File::open(&out).unwrap();
        let scene = vesica::io::h5::read_attr_str(&f, "scene").unwrap();
        let stored = vesica::io::h5::stored_rows(&f).unwrap();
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

fn type_counts() -> Vec<usize> {
    let soft = (0.2 * N as f64).round() as usize;
    vec![N - soft, soft]
}

fn expected<'a>(f: &'a Fixture, counts: &'a [usize], ladder: &'a [f64]) -> Expected<'a> {
    Expected {
        checkpoint: &f.cp_path,
        scene: &f.scene,
        slots: SLOTS,
        n_vertices: N,
        type_counts: counts,
        sweeps: SWEEPS,
        stored_samples: f.stored.0,
        stored_frames: f.stored.1,
        every: Some((20, 100)),
        ladder: Some(ladder),
    }
}

fn body_value(bytes: &[u8]) -> Value {
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    serde_json::from_slice(&bytes[nl + 1..]).unwrap()
}

/// A body (edited JSON) sealed with a valid header, as an editor who knew the format would.
fn seal(body: &Value) -> Vec<u8> {
    use sha2::Digest;
    let b = serde_json::to_vec(body).unwrap();
    let hex: String = sha2::Sha256::digest(&b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect();
    let mut out = format!(
        "{{\"format\":\"vesica-checkpoint\",\"format_version\":2,\"bytes\":{},\"sha256\":\"{hex}\"}}\n",
        b.len()
    )
    .into_bytes();
    out.extend_from_slice(&b);
    out.push(b'\n');
    out
}

/// Writes `bytes` as the checkpoint, reads and verifies it: the one-line error.
fn refuse(f: &Fixture, name: &str, bytes: &[u8], dir: &Path) -> String {
    let p = dir.join("o.h5.checkpoint");
    std::fs::write(&p, bytes).unwrap();
    let counts = type_counts();
    let base: Checkpoint = checkpoint::decode(&f.bytes).unwrap();
    let ladder = base.engine.ladder.clone();
    let mut x = expected(f, &counts, &ladder);
    x.checkpoint = &p;
    let r = std::panic::catch_unwind(|| checkpoint::read(&p).and_then(|cp| cp.verify(&x)));
    let e = match r {
        Ok(Ok(())) => panic!("{name}: accepted"),
        Ok(Err(e)) => e.0,
        Err(_) => panic!("{name}: panicked"),
    };
    assert!(!e.contains('\n'), "{name}: one line: {e}");
    assert!(
        e.starts_with(&p.display().to_string()),
        "names the file: {e}"
    );
    assert!(e.len() < 400, "short: {} chars", e.len());
    e
}

#[test]
fn the_fixture_checkpoint_verifies() {
    let f = fixture();
    let cp = checkpoint::read(&f.cp_path).unwrap();
    assert_eq!(cp.format_version, checkpoint::FORMAT_VERSION);
    let counts = type_counts();
    let ladder = cp.engine.ladder.clone();
    cp.verify(&expected(f, &counts, &ladder)).unwrap();
    // Interrupted: the file holds exactly the checkpoint's rows.
    assert_eq!(f.stored, (cp.samples_written, cp.frames_written));
    assert!(cp.done > 0 && cp.done < SWEEPS);
    // Re-encoding gives the same bytes (the checksum is of a canonical body).
    assert_eq!(checkpoint::encode(&cp).unwrap(), f.bytes);
    // format_version 1 (no checksum) is still read.
    let mut v = body_value(&f.bytes);
    v["format_version"] = json!(1);
    let old: Checkpoint = checkpoint::decode(&serde_json::to_vec(&v).unwrap()).unwrap();
    assert_eq!(old.done, cp.done);
    assert!(f.out.exists());
}

type Edit = fn(&mut Value);

#[test]
fn a_corpus_of_checkpoint_edits_is_refused_in_one_line() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let good = &f.bytes;
    let body = body_value(good);
    let cp0: Checkpoint = checkpoint::decode(good).unwrap();

    // (name, edit of the JSON body, expected phrase); each sealed with a valid checksum
    // (the invariants must catch it) and also left with the stale one (the checksum must).
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "samples + 500",
            |v| v["samples_written"] = json!(v["samples_written"].as_u64().unwrap() + 500),
            "samples_written",
        ),
        (
            "samples 1e12",
            |v| v["samples_written"] = json!(1_000_000_000_000u64),
            "samples_written = 1000000000000 but the output holds",
        ),
        (
            "frames 1e12 as float",
            |v| v["frames_written"] = json!(1e12),
            "corrupted",
        ),
        (
            "frames 0",
            |v| v["frames_written"] = json!(0),
            "frames_written = 0",
        ),
        (
            "frames - 1",
            |v| v["frames_written"] = json!(v["frames_written"].as_u64().unwrap() - 1),
            "frames_written",
        ),
        (
            "done beyond sweeps",
            |v| v["done"] = json!(SWEEPS + 1),
            "beyond the run's 1000000 sweeps",
        ),
        (
            "done + 1000",
            |v| v["done"] = json!(v["done"].as_u64().unwrap() + 1000),
            "but a run writes",
        ),
        (
            "done as string",
            |v| v["done"] = json!("12"),
            "invalid type",
        ),
        (
            "done removed",
            |v| {
                v.as_object_mut().unwrap().remove("done");
            },
            "missing field `done`",
        ),
        ("done negative", |v| v["done"] = json!(-1), "corrupted"),
        (
            "replica_in_slot [5]",
            |v| v["engine"]["replica_in_slot"] = json!([5]),
            "engine.replica_in_slot has 1 entries, expected 4",
        ),
        (
            "replica_in_slot out of range",
            |v| v["engine"]["replica_in_slot"] = json!([5, 1, 2, 3]),
            "not a permutation",
        ),
        (
            "replica_in_slot repeated",
            |v| v["engine"]["replica_in_slot"] = json!([0, 0, 2, 3]),
            "not a permutation",
        ),
        (
            "slot_of_replica huge",
            |v| v["engine"]["slot_of_replica"] = json!(vec![0; 1_000_000]),
            "engine.slot_of_replica has 1000000 entries",
        ),
        (
            "type index 7",
            |v| v["chains"][0]["types"][0] = json!(7),
            "vertex 0 has type 7; the run has 2 types",
        ),
        (
            "type counts changed",
            |v| {
                let t = v["chains"][1]["types"].as_array_mut().unwrap();
                let k = t.iter().position(|x| x == 0).unwrap();
                t[k] = json!(1);
            },
            "chains[1]: type counts",
        ),
        (
            "types swapped behind the swapper",
            |v| {
                let t = v["chains"][2]["types"].as_array_mut().unwrap();
                let a = t.iter().position(|x| x == 0).unwrap();
                let b = t.iter().position(|x| x == 1).unwrap();
                t.swap(a, b);
            },
            "swapper: member list",
        ),
        (
            "swapper weights",
            |v| v["chains"][0]["swapper"]["pairs"][0][2] = json!(1),
            "pair weights",
        ),
        (
            "one vertex fewer",
            |v| {
                v["chains"][3]["x"].as_array_mut().unwrap().pop();
            },
            "chains[3]: x has 191 entries, expected 192",
        ),
        (
            "one chain fewer",
            |v| {
                v["chains"].as_array_mut().unwrap().pop();
            },
            "chains has 3 entries, expected 4",
        ),
        (
            "position huge",
            |v| v["chains"][0]["x"][5][1] = json!(1e300),
            "chains[0]: position of vertex 5 is beyond 1e9",
        ),
        (
            "position not a number",
            |v| v["chains"][0]["x"][5][1] = json!(null),
            "invalid type: null",
        ),
        (
            "step negative",
            |v| v["chains"][0]["step"] = json!(-0.05),
            "step = -0.05",
        ),
        (
            "ladder edited",
            |v| v["engine"]["ladder"][1] = json!(v["engine"]["ladder"][1].as_f64().unwrap() * 1.5),
            "engine.ladder",
        ),
        (
            "ladder with zero gap reversed",
            |v| v["engine"]["ladder"] = json!([1e-2, 1e-3, 1e-4, 1e-5]),
            "not ascending",
        ),
        (
            "parity 2",
            |v| v["engine"]["parity"] = json!(2),
            "parity = 2",
        ),
        (
            "pair accepts > attempts",
            |v| v["engine"]["stats"]["accepts"][0] = json!(u64::MAX),
            "accepts more than it attempts",
        ),
        (
            "attempts shortened",
            |v| {
                v["engine"]["stats"]["attempts"]
                    .as_array_mut()
                    .unwrap()
                    .pop();
            },
            "engine.stats.attempts has 2 entries",
        ),
        (
            "trip after the last round",
            |v| v["engine"]["stats"]["trip_start"][0] = json!(u64::MAX),
            "trip_start[0]",
        ),
        (
            "last_stats ahead",
            |v| v["last_stats"][0]["displacement"]["tried"] = json!(u64::MAX),
            "last_stats[0]",
        ),
        (
            "last_stats shortened",
            |v| {
                v["last_stats"].as_array_mut().unwrap().pop();
            },
            "last_stats has 3 entries",
        ),
        (
            "accepted > tried",
            |v| v["chains"][1]["stats"]["swap"]["accepted"] = json!(u64::MAX),
            "more moves accepted than tried",
        ),
        (
            "max_drift negative",
            |v| v["max_drift"] = json!(-1.0),
            "max_drift",
        ),
        (
            "scene edited",
            |v| v["scene"] = json!(v["scene"].as_str().unwrap().replace("seed = 3", "seed = 4")),
            "another scene",
        ),
        (
            "unknown rng",
            |v| v["chains"][0]["rng"] = json!({"seed": "x"}),
            "corrupted",
        ),
        (
            "format other",
            |v| v["format"] = json!("something-else"),
            "corrupted checkpoint (header says",
        ),
        (
            "format 10 MB",
            |v| v["format"] = json!("x".repeat(10_000_000)),
            "corrupted",
        ),
    ];
    assert!(edits.len() >= 20);
    let stale_header = &good[..good.iter().position(|&b| b == b'\n').unwrap() + 1];
    for (name, edit, phrase) in &edits {
        let mut v = body.clone();
        edit(&mut v);
        let e = refuse(f, name, &seal(&v), dir.path());
        assert!(e.contains(phrase), "{name}: {e}");
        // The same edit with the checksum left as it was.
        let mut stale = stale_header.to_vec();
        stale.extend_from_slice(&serde_json::to_vec(&v).unwrap());
        stale.push(b'\n');
        let e = refuse(f, name, &stale, dir.path());
        assert!(
            e.contains("checksum mismatch")
                || e.contains("bytes where the header says")
                || e.contains("truncated"),
            "{name} (stale checksum): {e}"
        );
    }

    // Damage to the file itself.
    let header_end = good.iter().position(|&b| b == b'\n').unwrap();
    let mut flipped = good.clone();
    let k = good.len() * 2 / 3;
    flipped[k] = if flipped[k] == b'1' { b'2' } else { b'1' };
    let mut bad_sha = good.clone();
    bad_sha[header_end - 3] = if bad_sha[header_end - 3] == b'a' {
        b'b'
    } else {
        b'a'
    };
    let mut header = body_value(good);
    header["format_version"] = json!(1); // v1 body behind a v2 header
    let raw: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", vec![], "truncated or corrupted"),
        (
            "half",
            good[..good.len() / 2].to_vec(),
            "truncated or corrupted",
        ),
        (
            "header only",
            good[..header_end + 1].to_vec(),
            "truncated or corrupted",
        ),
        (
            "header cut",
            good[..header_end / 2].to_vec(),
            "truncated or corrupted",
        ),
        (
            "last byte gone",
            good[..good.len() - 2].to_vec(),
            "truncated",
        ),
        ("byte flipped", flipped, "checksum mismatch"),
        ("checksum edited", bad_sha, "checksum mismatch"),
        (
            "binary junk",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2654435761u32) >> 24) as u8)
                .collect(),
            "corrupted",
        ),
        (
            "another JSON file",
            b"{\"name\": \"notes\"}\n{}\n".to_vec(),
            "not a vesica checkpoint",
        ),
        (
            "future version",
            String::from_utf8(good.clone())
                .unwrap()
                .replacen("\"format_version\":2", "\"format_version\":99", 1)
                .into_bytes(),
            "format_version 99; this vesica reads 1 to 2",
        ),
        (
            "version 0 header",
            String::from_utf8(good.clone())
                .unwrap()
                .replacen("\"format_version\":2", "\"format_version\":0", 1)
                .into_bytes(),
            "format_version 0",
        ),
        (
            "v1 body behind a v2 header",
            seal(&header),
            "corrupted checkpoint (header says",
        ),
        (
            "deep nesting",
            format!("{}\n", "[".repeat(100_000)).into_bytes(),
            "corrupted",
        ),
        (
            "trailing garbage",
            [good.as_slice(), b"extra\n"].concat(),
            "bytes where the header says",
        ),
    ];
    for (name, bytes, phrase) in &raw {
        let e = refuse(f, name, bytes, dir.path());
        assert!(e.contains(phrase), "{name}: {e}");
    }

    // An old, unchecksummed checkpoint (format_version 1) is read, and verified like
    // any other: an edit of it is still caught by the invariants.
    let mut v1 = body.clone();
    v1["format_version"] = json!(1);
    v1["samples_written"] = json!(v1["samples_written"].as_u64().unwrap() + 500);
    let e = refuse(
        f,
        "v1 edited",
        &serde_json::to_vec(&v1).unwrap(),
        dir.path(),
    );
    assert!(e.contains("samples_written"), "{e}");

    // What JSON cannot carry, the API can: non-finite positions and energies.
    let counts = type_counts();
    let ladder = cp0.engine.ladder.clone();
    let x = expected(f, &counts, &ladder);
    let mut cp = cp0.clone();
    cp.chains[2].x[7][2] = f64::NAN;
    let e = cp.verify(&x).unwrap_err().0;
    assert!(
        e.contains("chains[2]: position of vertex 7 is not finite"),
        "{e}"
    );
    let mut cp = cp0.clone();
    cp.chains[1].energy.bend = f64::INFINITY;
    let e = cp.verify(&x).unwrap_err().0;
    assert!(e.contains("energy.bend is not finite"), "{e}");
    let mut cp = cp0.clone();
    cp.wall_seconds = f64::NAN;
    assert!(cp.verify(&x).unwrap_err().0.contains("wall_seconds"));
    // Without the cadence, a consistent but smaller row count is accepted (the rows
    // after it are cut on resume); a larger one never.
    let mut loose = x.clone();
    loose.every = None;
    let mut cp = cp0.clone();
    cp.samples_written -= 1;
    cp.verify(&loose).unwrap();
    cp.samples_written += 2;
    assert!(cp.verify(&loose).is_err());
    cp0.verify(&x).unwrap();
}

// ---------------------------------------------------------------------------------
// 2 and 3. Writer failures stop the run at once; a full disk never makes the file
// unreadable. At the Writer API level, with synthetic records (deterministic).

use std::sync::Arc;
use vesica::io::writer::{Final, Frame, RunInfo, Sample, Writer};
use vesica::model::Energies;

/// A tiny tmpfs, unmounted on drop; None (and a message) where mounting is impossible.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(bytes: u64) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().unwrap();
        let ok = crate::common::command("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("SKIPPED: cannot mount a tmpfs here (needs root); full-disk case not run");
            return None;
        }
        Some(Tmpfs { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Fills the file system until at most `leave` bytes are free.
    fn fill(&self, leave: u64) {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.path().join("filler"))
            .unwrap();
        let block = vec![0xa5u8; 4096];
        loop {
            let free = vesica::io::fault::free_bytes(self.path()).unwrap();
            if free <= leave {
                break;
            }
            let n = (free - leave).min(block.len() as u64) as usize;
            if f.write_all(&block[..n]).is_err() {
                break;
            }
        }
        let _ = f.flush();
    }

    fn unfill(&self) {
        std::fs::remove_file(self.path().join("filler")).unwrap();
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = crate::common::command("umount")
            .arg(self.dir.path())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = crate::common::command("umount")
                .arg("-l")
                .arg(self.dir.path())
                .status();
        }
    }
}

const R: usize = 2;

fn info() -> RunInfo {
    let mesh = Arc::new(vesica::mesh::Mesh::icosadeltahedron(4, 0));
    RunInfo {
        seed: 1,
        scene_toml: "seed = 1\n".into(),
        mesh,
        slots: R,
        terms: vec!["stretch", "bend"],
        gamma: 1.0,
        young_modulus: 1.0,
        bending_rigidity: 1.0,
        type_names: vec!["a".into()],
        type_eps: vec![2.0],
        type_kappa: vec![1.0],
        type_count: vec![162],
        line_tension: 0.0,
        bend: "seung-nelson".into(),
        theta_c_deg: f64::NAN,
        pressure: 0.0,
        sampler: "anneal".into(),
        tempering: false,
        hmc: false,
    }
}

fn n() -> usize {
    info().mesh.n_vertices()
}

/// Deterministic, poorly compressible values for record k.
fn value(k: u64, i: usize) -> f64 {
    let x = (k as f64 + 1.0) * 0.618_033_988_75 + i as f64 * 0.414_213_562;
    (x * 1e4).sin()
}

fn sample(k: u64) -> Sample {
    Sample {
        step: k,
        temperature: vec![1e-3; R],
        energies: (0..R)
            .map(|s| Energies::from_values([value(k, s), value(k, s + 7), 0.0, 0.0]))
            .collect(),
        acceptance_displacement: vec![0.5; R],
        acceptance_swap: vec![0.0; R],
        acceptance_hmc: vec![],
        drift: vec![0.0; R],
        replica: (0..R as i32).collect(),
    }
}

fn frame(k: u64) -> Frame {
    Frame {
        step: k,
        positions: (0..R * n() * 3).map(|i| value(k, i)).collect(),
        types: vec![0; R * n()],
    }
}

fn final_record(k: u64) -> Final {
    Final {
        step: k,
        positions: (0..R * n() * 3).map(|i| value(k + 1000, i)).collect(),
        types: vec![0; R * n()],
        temperature: vec![1e-3; R],
        energies: vec![Energies::from_values([1.0, 2.0, 0.0, 0.0]); R],
        replica: (0..R as i32).collect(),
        exchange: None,
        exchange_every: 10,
        ladder: vec![1.0; R],
        quench: None,
        wall_seconds: 1.0,
        threads: 1,
        best: None,
        population: None,
    }
}

/// A checkpoint for the synthetic run: the fixture's, with the counters of record k.
fn cp_at(k: u64, samples: u64, frames: u64) -> Checkpoint {
    let mut cp = checkpoint::decode(&fixture().bytes).unwrap();
    cp.done = k;
    cp.samples_written = samples;
    cp.frames_written = frames;
    cp
}

/// The synthetic run: a sample per step, a frame every 3rd, a checkpoint every 5th
/// (rows counted as the driver does). Sends steps `from..to`; returns (samples, frames)
/// of the last checkpoint sent.
fn feed(w: &Writer, cp: &Path, from: u64, to: u64, rows: &mut (u64, u64)) {
    for k in from..to {
        w.sample(sample(k));
        rows.0 += 1;
        if k % 3 == 0 {
            w.frame(frame(k));
            rows.1 += 1;
        }
        if k % 5 == 0 {
            w.checkpoint(cp_at(k, rows.0, rows.1), cp.to_path_buf());
        }
    }
}

fn status(path: &Path) -> String {
    let f = hdf5::File::open(path).expect("the output opens");
    vesica::io::h5::read_attr_str(&f, "status").unwrap()
}

/// The disk reserved ahead of the file was given back when it closed.
fn assert_no_reserve_left(path: &Path) {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(path).unwrap();
    assert!(
        m.blocks() * 512 <= m.len() + 64 * 1024,
        "{}: {} bytes allocated for {} bytes",
        path.display(),
        m.blocks() * 512,
        m.len()
    );
}

fn assert_one_line(e: &str) {
    assert!(!e.contains('\n') && e.len() < 400, "one short line: {e}");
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
    let _f = fixture();
    let _s = serial();
    let Some(fs) = Tmpfs::mount(4 << 20) else {
        return;
    };
    fs.fill(32 * 1024);
    let out = fs.path().join("o.h5");
    let e = Writer::create(&out, &info(), false)
        .err()
        .expect("refused")
        .to_string();
    assert_one_line(&e);
    assert!(
        e.starts_with(&format!(
            "{}: disk full: creating the output needs ",
            out.display()
        )),
        "{e}"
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
    assert_eq!(status(&out), "running");
}

#[test]
fn full_disk_mid_run_stops_at_once_and_resumes_bitwise() {
    let _f = fixture();
    let _s = serial();
    let Some(fs) = Tmpfs::mount(8 << 20) else {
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
    assert_eq!(status(&out), "running");
    let f = hdf5::File::open(&out).unwrap();
    let stored = vesica::io::h5::stored_rows(&f).unwrap();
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
    let w = Writer::append(
        &out,
        &info(),
        c.samples_written as usize,
        c.frames_written as usize,
        false,
    )
    .unwrap();
    let mut rows = (c.samples_written, c.frames_written);
    feed(&w, &cp, c.done + 1, 40, &mut rows);
    w.finish(final_record(40)).unwrap();
    assert_eq!(status(&out), "complete");
    assert_same_datasets(&reference, &out, "resumed after a full disk");
}

#[test]
fn full_disk_at_a_checkpoint_keeps_the_previous_one() {
    let _f = fixture();
    let _s = serial();
    let Some(fs) = Tmpfs::mount(8 << 20) else {
        return;
    };
    let out = fs.path().join("o.h5");
    let cp = fs.path().join("o.h5.checkpoint");
    let w = Writer::create(&out, &info(), false).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, 9, &mut rows);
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
    assert_eq!(status(&out), "running");
    let f = hdf5::File::open(&out).unwrap();
    // Everything sent before the failed checkpoint was flushed.
    assert_eq!(vesica::io::h5::stored_rows(&f).unwrap(), rows);
}

#[test]
fn full_disk_at_the_final_write_leaves_a_readable_file_and_the_checkpoint() {
    let _f = fixture();
    let _s = serial();
    let Some(fs) = Tmpfs::mount(8 << 20) else {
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
        assert_eq!(status(&out), "running", "swmr {swmr}");
        fs.unfill();
        assert_eq!(status(&out), "running");
        let f = hdf5::File::open(&out).unwrap();
        assert!(!f.link_exists("final"));
        assert_eq!(vesica::io::h5::stored_rows(&f).unwrap(), rows);
        drop(f);
        let c = checkpoint::read(&cp).unwrap();
        assert_eq!(c.done, 55);
        // And the run finishes from its checkpoint, bitwise as without the fault.
        let w = Writer::append(
            &out,
            &info(),
            c.samples_written as usize,
            c.frames_written as usize,
            swmr,
        )
        .unwrap();
        let mut rows = (c.samples_written, c.frames_written);
        feed(&w, &cp, c.done + 1, STEPS, &mut rows);
        w.finish(final_record(STEPS)).unwrap();
        assert_eq!(status(&out), "complete");
        assert_same_datasets(&reference, &out, "finished after a full disk");
    }
}

#[test]
fn full_disk_on_reopening_refuses_before_touching_the_file() {
    let _f = fixture();
    let _s = serial();
    let Some(fs) = Tmpfs::mount(4 << 20) else {
        return;
    };
    let out = fs.path().join("o.h5");
    let cp = fs.path().join("o.h5.checkpoint");
    let w = Writer::create(&out, &info(), false).unwrap();
    let mut rows = (0, 0);
    feed(&w, &cp, 0, 7, &mut rows);
    drop(w);
    let before = std::fs::read(&out).unwrap();
    fs.fill(0);
    let e = Writer::append(&out, &info(), 6, 2, false)
        .err()
        .expect("refused")
        .to_string();
    assert_one_line(&e);
    assert!(
        e.starts_with(&format!(
            "{}: disk full: reopening the output needs",
            out.display()
        )),
        "{e}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), before, "untouched");
}

#[test]
fn a_directory_in_the_way_of_the_checkpoint_is_reported_at_the_first_write() {
    let _f = fixture();
    let _s = serial();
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
    assert_eq!(status(&out), "running");
    let f = hdf5::File::open(&out).unwrap();
    assert_eq!(vesica::io::h5::stored_rows(&f).unwrap(), (1, 1));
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
    let _s = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.h5");
    std::fs::write(&out, "precious").unwrap();
    assert!(Writer::create(&out, &info(), false).is_err());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}

#[test]
fn a_failed_hdf5_write_freezes_the_file_at_its_last_flush() {
    let _f = fixture();
    let _s = serial();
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
    assert_eq!(status(&out), "running");
    let f = hdf5::File::open(&out).unwrap();
    let stored = vesica::io::h5::stored_rows(&f).unwrap();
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
    let _s = serial();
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
    assert_eq!(status(&out), "running");
}
