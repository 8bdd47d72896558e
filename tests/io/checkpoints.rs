//! The binary checkpoint (format_version 3) and the bounded interrupt: an interrupt
//! inside a block stops at a sweep boundary and resumes to the bytes of an uninterrupted
//! run; a JSON checkpoint of vesica 0.2.0 still resumes bitwise; a truncated or damaged
//! binary checkpoint is refused (exit 2) with the file and the checkpoint untouched; the
//! checkpoint is within 1.2x of the raw state it holds.

use std::path::Path;

use crate::common::*;

/// One test at a time (children inherit the HDF5 files this process has open).
static SERIAL: Serial = Serial::new();

/// Tempering with exchanges every 7 sweeps and samples every 50: blocks of at most 7.
fn tempering() -> Scene {
    Scene::constant()
        .seed(11)
        .fractions(&[0.9, 0.1])
        .sweeps(400)
        .sample_every(50)
        .frame_every(100)
        .checkpoint_every(200)
}

/// An anneal with blocks of 300 sweeps (no exchanges).
fn anneal() -> Scene {
    Scene::new()
        .seed(12)
        .mesh(3, 3)
        .material(2.0, 800.0)
        .sweeps(900)
        .quench()
        .schedule("linear", 1e-3, 0.0)
        .sample_every(300)
        .frame_every(300)
        .checkpoint_every(900)
}

/// `vesica ARGS... -q` with VESICA_KILL_AT=`at`.
fn run_at(args: &[&str], at: &str) -> std::process::Output {
    vesica()
        .args(args)
        .arg("-q")
        .env(KILL_AT, at)
        .output()
        .unwrap()
}

fn done_of(out: &Path) -> u64 {
    checkpoint::read(&checkpoint_of(out)).unwrap().done
}

#[test]
fn an_interrupt_inside_a_block_resumes_to_the_bytes_of_an_uninterrupted_run() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    for (name, scene) in [("t", tempering()), ("a", anneal())] {
        let scene = scene.write(dir.path(), &format!("{name}.toml"));
        let whole = dir.path().join(format!("{name}_whole.h5"));
        run_ok(&["run", s(&scene), "-o", s(&whole), "-q"]);
        let out = dir.path().join(format!("{name}.h5"));
        // SIGINT at the end of the first chunk (one sweep), inside the first block.
        let o = run_at(&["run", s(&scene), "-o", s(&out)], "chunk#1@INT");
        assert_eq!(o.status.code(), Some(130), "{name}: {}", stderr(&o));
        assert_eq!(status_of(&out), "interrupted");
        assert_eq!(done_of(&out), 1, "{name}: stopped after one sweep");
        // Again in the resumed process: its first chunk is one sweep too.
        let o = run_at(&["resume", s(&out)], "chunk#1@INT");
        assert_eq!(o.status.code(), Some(130), "{name}: {}", stderr(&o));
        assert_eq!(done_of(&out), 2, "{name}: stopped after one more sweep");
        // And once where the chunks have their pace (the third of the process).
        let o = run_at(&["resume", s(&out)], "chunk#3@INT");
        assert_eq!(o.status.code(), Some(130), "{name}: {}", stderr(&o));
        assert!(done_of(&out) > 2);
        run_ok(&["resume", s(&out), "-q"]);
        assert_eq!(status_of(&out), "complete");
        assert_same_datasets(
            &out,
            &whole,
            &format!("{name}: after interrupts inside blocks"),
        );
    }
}

/// Kills a run of `scene` (SIGKILL) right after its second checkpoint; returns the
/// killed output and an uninterrupted run's output.
fn killed_and_whole(dir: &Path, scene: &Scene) -> (std::path::PathBuf, std::path::PathBuf) {
    let scene = scene.write(dir, "k.toml");
    let whole = dir.join("whole.h5");
    run_ok(&["run", s(&scene), "-o", s(&whole), "-q"]);
    let out = dir.join("k.h5");
    let o = run_at(&["run", s(&scene), "-o", s(&out)], "checkpoint:written#2");
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(o.status.signal(), Some(libc::SIGKILL), "{}", stderr(&o));
    (out, whole)
}

#[test]
fn a_json_checkpoint_of_vesica_0_2_resumes_bitwise() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let (out, whole) = killed_and_whole(dir.path(), &tempering());
    let cp_path = checkpoint_of(&out);
    let binary = std::fs::read(&cp_path).unwrap();
    assert!(binary.starts_with(b"{\"format\":\"vesica-checkpoint\",\"format_version\":3,"));
    let cp = checkpoint::decode(&binary).unwrap();
    assert!(cp.done > 0 && cp.done < 400);
    // As vesica 0.2.0 wrote it: two JSON lines sealed with SHA-256.
    let json = checkpoint::encode_json(&cp).unwrap();
    assert!(json.starts_with(b"{\"format\":\"vesica-checkpoint\",\"format_version\":2,"));
    assert!(
        json.len() > 2 * binary.len(),
        "{} vs {}",
        json.len(),
        binary.len()
    );
    std::fs::write(&cp_path, &json).unwrap();
    run_ok(&["resume", s(&out), "-q"]);
    assert_same_datasets(&out, &whole, "after resuming from a JSON checkpoint");
}

#[test]
fn a_truncated_or_corrupted_binary_checkpoint_is_refused_and_nothing_is_lost() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let (out, whole) = killed_and_whole(dir.path(), &tempering());
    let cp_path = checkpoint_of(&out);
    let good = std::fs::read(&cp_path).unwrap();
    let file_before = std::fs::read(&out).unwrap();
    let nl = good.iter().position(|&b| b == b'\n').unwrap();
    let flip = |at: usize| {
        let mut b = good.clone();
        b[at] ^= 0x10;
        b
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "header only",
            good[..nl + 1].to_vec(),
            "truncated or corrupted",
        ),
        (
            "half",
            good[..good.len() / 2].to_vec(),
            "truncated or corrupted",
        ),
        (
            "one byte short",
            good[..good.len() - 1].to_vec(),
            "truncated or corrupted",
        ),
        (
            "a byte more",
            [&good[..], b"x"].concat(),
            "corrupted checkpoint",
        ),
        (
            "a position's bit",
            flip(good.len() - 1000),
            "checksum mismatch",
        ),
        (
            "a byte of the JSON part",
            flip(nl + 40),
            "checksum mismatch",
        ),
        ("empty", Vec::new(), "truncated or corrupted"),
    ];
    for (name, bytes, says) in &cases {
        std::fs::write(&cp_path, bytes).unwrap();
        let o = outcome(&["resume", s(&out), "-q"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(says), "{name}: {e}");
        assert!(
            e.contains(&cp_path.display().to_string()),
            "{name}: names the file: {e}"
        );
        assert_eq!(e.trim().lines().count(), 1, "{name}: one line: {e}");
        assert!(
            std::fs::read(&out).unwrap() == file_before,
            "{name}: output changed"
        );
        assert_eq!(
            &std::fs::read(&cp_path).unwrap(),
            bytes,
            "{name}: checkpoint changed"
        );
    }
    std::fs::write(&cp_path, &good).unwrap();
    run_ok(&["resume", s(&out), "-q"]);
    assert_same_datasets(&out, &whole, "after the refusals, from the good checkpoint");
}

#[test]
fn the_binary_checkpoint_is_within_1_2x_of_the_raw_state() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    // N = 4002, 4 replicas, two types.
    let scene = tempering()
        .mesh(20, 0)
        .replicas(4)
        .sweeps(6)
        .sample_every(2)
        .frame_every(2)
        .checkpoint_every(2)
        .write(dir.path(), "big.toml");
    let out = dir.path().join("big.h5");
    let o = run_at(&["run", s(&scene), "-o", s(&out)], "checkpoint:written#2");
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(o.status.signal(), Some(libc::SIGKILL), "{}", stderr(&o));
    let bytes = std::fs::read(checkpoint_of(&out)).unwrap();
    let cp = checkpoint::decode(&bytes).unwrap();
    let n = 4002usize;
    assert_eq!((cp.chains.len(), cp.chains[0].x.len()), (4, n));
    // Raw state: positions (24 B) and types (1 B) of every chain and of the best.
    let best = cp.best.as_ref().map_or(0, |b| b.x.len());
    assert_eq!(best, n, "a tempering run keeps slot 0's best");
    let raw = (cp.chains.len() * n + best) * 25;
    let ratio = bytes.len() as f64 / raw as f64;
    eprintln!(
        "checkpoint {} B, raw state {raw} B: {ratio:.3}x",
        bytes.len()
    );
    assert!(ratio <= 1.2, "{ratio}");
    assert!(ratio >= 1.0, "{ratio}: holds less than the state?");
    let json = checkpoint::encode_json(&cp).unwrap();
    eprintln!("its JSON form (vesica 0.2.0): {} B", json.len());
    assert!(json.len() as f64 > 2.0 * bytes.len() as f64);
}
