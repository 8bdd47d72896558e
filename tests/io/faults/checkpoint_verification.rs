//! Checksummed, verified checkpoints: the fixture's checkpoint verifies and re-encodes
//! to the same bytes, and a corpus of edits (sealed with a valid checksum or left with a
//! stale one) and of damaged files is each refused in one line naming the file.

use std::path::Path;

use super::{fixture, Fixture, N, SLOTS, SWEEPS};
use crate::common::checkpoint::{self, Checkpoint, Expected};
use serde_json::{json, Value};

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
        hmc: None,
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
    assert_eq!(cp.format_version, checkpoint::JSON_VERSION);
    let counts = type_counts();
    let ladder = cp.engine.ladder.clone();
    cp.verify(&expected(f, &counts, &ladder)).unwrap();
    // Interrupted: the file holds exactly the checkpoint's rows.
    assert_eq!(f.stored, (cp.samples_written, cp.frames_written));
    assert!(cp.done > 0 && cp.done < SWEEPS);
    // Re-encoding gives the same bytes (the checksum is of a canonical body).
    assert_eq!(checkpoint::encode_json(&cp).unwrap(), f.bytes);
    // The binary form holds the same checkpoint, and re-encodes to the same bytes.
    let binary = checkpoint::encode(&cp).unwrap();
    let back = checkpoint::decode(&binary).unwrap();
    assert_eq!(back.format_version, checkpoint::FORMAT_VERSION);
    let mut same = cp.clone();
    same.format_version = checkpoint::FORMAT_VERSION;
    assert_eq!(back, same);
    assert_eq!(checkpoint::encode(&back).unwrap(), binary);
    back.verify(&expected(f, &counts, &ladder)).unwrap();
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
            "format_version 99; this vesica reads 1 to 3",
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
