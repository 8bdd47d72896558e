//! Issue 21's numbered items, each reproduced as the issue found it: the command now
//! refuses in one line (exit 2) and touches nothing, or recovers.

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use crate::common::{outcome as run, refused, s, stderr as err, vesica, Run, Scene, Type};

/// The smallest run, with a checkpoint every 5 sweeps.
fn small() -> Scene {
    Scene::tiny().checkpoint_every(5)
}

/// `vesica ARGS`, killed if it has not ended after a minute (a hang is the bug).
fn run_guarded(args: &[&str]) -> Output {
    let mut child = vesica()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("vesica {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn item3_an_extension_beyond_the_largest_total_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let scene = small()
        .schedule("constant", 1e-4, 1e-4)
        .write(d.path(), "c.toml");
    let out = d.path().join("c.h5");
    let o = run(&["run", s(&scene), "-o", s(&out), "-q"]);
    assert!(o.status.success(), "{}", err(&o));
    for m in ["9223372036854775800", "18446744073709551000"] {
        let o = run(&["resume", s(&out), "--extend", m, "-q"]);
        refused(&o, &["--extend", "out of range", "9223372036854775807"]);
    }
    assert_eq!(crate::common::status_of(&out), "complete");
}

#[test]
fn item5_an_unreadable_output_says_to_run_the_scene_again() {
    let d = tempfile::tempdir().unwrap();
    let scene = small().write(d.path(), "a.toml");
    let out = d.path().join("a.h5");
    Run::new(&scene).output(&out).ok();
    // What a kill leaves of a file HDF5 was writing: its first 96 bytes.
    let bytes = std::fs::read(&out).unwrap();
    std::fs::write(&out, &bytes[..96]).unwrap();
    for cmd in ["info", "resume"] {
        let o = run(&[cmd, s(&out)]);
        let e = refused(&o, &["cannot be read", "vesica run SCENE -o", "--force"]);
        assert!(!e.contains("eof ="), "no raw HDF5 text: {e}");
    }
    let o = run(&["info", s(&d.path().join("nope.h5"))]);
    refused(&o, &["nope.h5", "no such file"]);
    // And the advice works.
    Run::new(&scene).output(&out).force().ok();
}

#[test]
fn item6_a_sweep_never_replaces_files_it_did_not_write() {
    let d = tempfile::tempdir().unwrap();
    small().write(d.path(), "base.toml");
    let sweep = crate::common::write_scene(
        d.path(),
        "s.toml",
        "base = \"base.toml\"\n[grid]\n\"material.fvk\" = [300.0]\n",
    );
    let dir = d.path().join("other");
    std::fs::create_dir(&dir).unwrap();
    // Another program's summary.csv, and a point file that is no vesica file.
    std::fs::write(dir.join("summary.csv"), "a,b\n1,2\n").unwrap();
    let o = run(&["sweep", s(&sweep), "-o", s(&dir), "-q"]);
    refused(&o, &["summary.csv", "not this sweep's summary", "--force"]);
    assert_eq!(
        std::fs::read(dir.join("summary.csv")).unwrap(),
        b"a,b\n1,2\n"
    );
    std::fs::remove_file(dir.join("summary.csv")).unwrap();
    std::fs::write(dir.join("point_000.h5"), b"someone's data").unwrap();
    let o = run(&["sweep", s(&sweep), "-o", s(&dir), "-q"]);
    refused(
        &o,
        &["point_000.h5", "not a readable vesica file", "--force"],
    );
    assert_eq!(
        std::fs::read(dir.join("point_000.h5")).unwrap(),
        b"someone's data"
    );
    assert!(!dir.join("summary.csv").exists());
    // With --force both are replaced.
    std::fs::write(dir.join("summary.csv"), "a,b\n").unwrap();
    let o = run(&["sweep", s(&sweep), "-o", s(&dir), "-q", "--force"]);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(
        crate::common::status_of(&dir.join("point_000.h5")),
        "complete"
    );
    // The sweep's own summary is its own: the same sweep again is fine.
    let o = run(&["sweep", s(&sweep), "-o", s(&dir), "-q"]);
    assert!(o.status.success(), "{}", err(&o));
}

#[test]
fn item7_the_output_is_never_the_scene_or_a_base() {
    let d = tempfile::tempdir().unwrap();
    let base = small().write(d.path(), "base.toml");
    let scene = Scene::new()
        .set("base", "base.toml")
        .seed(3)
        .write(d.path(), "top.toml");
    for (out, what) in [(&scene, "the scene file"), (&base, "the base scene")] {
        let before = std::fs::read(out).unwrap();
        for force in [false, true] {
            let mut args = vec!["run", s(&scene), "-o", s(out), "-q"];
            if force {
                args.push("--force");
            }
            refused(&run(&args), &[what, "name another output"]);
            assert_eq!(std::fs::read(out).unwrap(), before, "{what} intact");
        }
    }
    // Another name of the same file (`./`) too.
    let dotted = d.path().join(".").join("top.toml");
    refused(
        &run(&["run", s(&scene), "-o", s(&dotted), "-q", "--force"]),
        &["the scene file"],
    );
}

#[test]
fn item8_devices_and_fifos_are_refused_at_once() {
    let d = tempfile::tempdir().unwrap();
    let fifo = d.path().join("fifo.toml");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let out = d.path().join("o.h5");
    for base in ["/dev/zero", "/dev/urandom", s(&fifo)] {
        let scene = Scene::new().set("base", base).write(d.path(), "b.toml");
        let o = run_guarded(&["run", s(&scene), "-o", s(&out), "-q"]);
        refused(&o, &["base", "not a regular file"]);
    }
    for scene in ["/dev/zero", s(&fifo)] {
        let o = run_guarded(&["run", scene, "-o", s(&out), "-q"]);
        refused(&o, &[scene, "not a regular file"]);
    }
    assert!(!out.exists());
}

#[test]
fn item9_a_derived_kappa_out_of_range_is_refused_before_any_file() {
    let d = tempfile::tempdir().unwrap();
    let scene = small().write(d.path(), "a.toml");
    let out = d.path().join("a.h5");
    Run::new(&scene)
        .loud()
        .output(&out)
        .set("material.fvk", "5e-324")
        .refused(&["material.fvk", "5e-324", "out of range", "kappa~ = inf"]);
    assert!(!out.exists());
}

#[test]
fn item11_a_sweep_refused_for_memory_names_the_sweep_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    small().write(d.path(), "base.toml");
    let sweep = crate::common::write_scene(
        d.path(),
        "s.toml",
        "base = \"base.toml\"\n[grid]\n\"mesh.p\" = [2, 199]\n[set]\n\"mesh.q\" = 1\n\"sampler.kind\" = \"tempering\"\n\"sampler.replicas\" = 1024\n\"sampler.t_min\" = 1e-4\n\"sampler.t_max\" = 1e-2\n",
    );
    let dir = d.path().join("sw");
    let o = run(&["sweep", s(&sweep), "-o", s(&dir), "-q"]);
    refused(&o, &["s.toml", "sampler.replicas", "memory", "point 1"]);
    assert!(!dir.exists(), "nothing created");
}

/// A checkpoint body edited and sealed with a valid checksum.
fn seal(body: &str) -> Vec<u8> {
    use sha2::Digest;
    let hex: String = sha2::Sha256::digest(body.as_bytes())
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect();
    format!(
        "{{\"format\":\"vesica-checkpoint\",\"format_version\":2,\"bytes\":{},\"sha256\":\"{hex}\"}}\n{body}\n",
        body.len()
    )
    .into_bytes()
}

#[test]
fn item12_checkpoint_fields_are_range_checked_after_the_checksum() {
    let d = tempfile::tempdir().unwrap();
    let scene = small()
        .set("sampler.hmc.every", 2)
        .set("sampler.hmc.steps", 4)
        .set("sampler.hmc.dt", 0.02)
        .set("sampler.hmc.adapt", false)
        .write(d.path(), "h.toml");
    let out = d.path().join("h.h5");
    let o = Run::new(&scene)
        .output(&out)
        .env(crate::common::KILL_AT, "checkpoint:written#2")
        .outcome();
    assert_eq!(o.status.signal(), Some(libc::SIGKILL), "{}", err(&o));
    let cp = crate::common::checkpoint_of(&out);
    // Edited in its JSON form (format_version 2, still read; the run writes binary).
    let good = std::fs::read(&cp).unwrap();
    let json =
        crate::common::checkpoint::encode_json(&crate::common::checkpoint::decode(&good).unwrap())
            .unwrap();
    let body = String::from_utf8(json)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .to_string();
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "dt 0",
            Box::new(|v| v["chains"][0]["hmc"]["dt"] = 0.0.into()),
            "hmc.dt = 0",
        ),
        (
            "dt -1",
            Box::new(|v| v["chains"][0]["hmc"]["dt"] = (-1.0).into()),
            "hmc.dt = -1",
        ),
        (
            "steps 1e9",
            Box::new(|v| v["chains"][0]["hmc"]["params"]["steps"] = 1_000_000_000u32.into()),
            "hmc.params differ",
        ),
    ];
    for (name, edit, says) in &edits {
        let mut e = v.clone();
        edit(&mut e);
        std::fs::write(&cp, seal(&serde_json::to_string(&e).unwrap())).unwrap();
        let o = run(&["resume", s(&out), "-q"]);
        let msg = refused(&o, &["does not fit the run", says]);
        assert!(msg.contains("checkpoint"), "{name}: {msg}");
    }
    // A word position of 2^127 (JSON numbers of that size, as text).
    let wp = v["chains"][0]["rng"]["word_pos"].as_u64().unwrap();
    let edited = body.replacen(
        &format!("\"word_pos\":{wp}"),
        "\"word_pos\":170141183460469231731687303715884105728",
        1,
    );
    assert_ne!(edited, body);
    std::fs::write(&cp, seal(&edited)).unwrap();
    refused(
        &run(&["resume", s(&out), "-q"]),
        &["word position", "out of range"],
    );
    // The untouched checkpoint still resumes.
    std::fs::write(&cp, good).unwrap();
    let o = run(&["resume", s(&out), "-q"]);
    assert!(o.status.success(), "{}", err(&o));
}

#[test]
fn item15_a_chain_of_64_bases_is_read_and_65_refused() {
    let d = tempfile::tempdir().unwrap();
    let chain = |dir: &Path, bases: usize| {
        small().write(dir, &format!("b{bases}.toml"));
        for k in (0..bases).rev() {
            Scene::new()
                .set("base", format!("b{}.toml", k + 1))
                .write(dir, &format!("b{k}.toml"));
        }
        dir.join("b0.toml")
    };
    let d64 = d.path().join("64");
    std::fs::create_dir(&d64).unwrap();
    let top = chain(&d64, 64);
    let o = run(&["run", s(&top), "-o", s(&d64.join("o.h5")), "-q"]);
    assert!(o.status.success(), "64 bases: {}", err(&o));
    let d65 = d.path().join("65");
    std::fs::create_dir(&d65).unwrap();
    let top = chain(&d65, 65);
    refused(
        &run(&["run", s(&top), "-o", s(&d65.join("o.h5")), "-q"]),
        &["more than 64 bases"],
    );
}

#[test]
fn item10_a_clean_failure_says_failed_and_why() {
    let d = tempfile::tempdir().unwrap();
    // A pressure whose -P V overflows: a non-finite energy at the first sample.
    let scene = small().write(d.path(), "p.toml");
    let out = d.path().join("p.h5");
    let o = Run::new(&scene)
        .output(&out)
        .set("energy.pressure", "1e308")
        .outcome();
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    crate::common::assert_failed(&out);
    let o = run(&["info", s(&out)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().next().unwrap().contains("failed: "), "{text}");
    assert!(text.contains("non-finite energy"), "{text}");
    assert!(!text.contains("killed or crashed"), "{text}");
    // Short numbers, even for a pressure of 1e308.
    assert!(text.contains("pressure 1e308"), "{text}");
}

#[test]
fn item15_small_promises() {
    let d = tempfile::tempdir().unwrap();
    // --max-hours 1e-300: a short number in the message.
    let scene = small().sweeps(5000).write(d.path(), "long.toml");
    let out = d.path().join("long.h5");
    let o = Run::new(&scene)
        .output(&out)
        .args(["--max-hours", "1e-300"])
        .outcome();
    assert_eq!(o.status.code(), Some(3), "{}", err(&o));
    assert!(err(&o).contains("--max-hours 1e-300 "), "{}", err(&o));
    assert!(err(&o).len() < 300, "{}", err(&o));
    // export -o /dev/null: refused, and no /dev/null.ply.
    let small = small().write(d.path(), "s.toml");
    let done = d.path().join("s.h5");
    Run::new(&small).output(&done).ok();
    let had_ply = Path::new("/dev/null.ply").exists();
    let o = run(&["export", s(&done), "--format", "ply", "-o", "/dev/null"]);
    refused(&o, &["/dev/null", "device or FIFO"]);
    assert_eq!(Path::new("/dev/null.ply").exists(), had_ply);
    // Parameter ladders: the mistake named, not a consequence of it.
    let a = Type {
        name: "a",
        eps: 2.0,
        kappa: 0.2,
    };
    let b = Type { name: "b", ..a };
    let ladder = |values: Vec<f64>| {
        Scene::new()
            .mesh(2, 1)
            .line_tension(0.01)
            .types(&[a, b], &[0.5, 0.5])
            .set("sampler.kind", "tempering")
            .set("sampler.t_min", 1e-3)
            .set("sampler.t_max", 1e-3)
            .set("sampler.parameter_ladder.key", "material.line_tension")
            .set("sampler.parameter_ladder.values", values)
    };
    let l = ladder(vec![]).write(d.path(), "l.toml");
    refused(
        &run(&["run", s(&l), "-q"]),
        &["sampler.parameter_ladder.values", "has 0 value(s)"],
    );
    let l = ladder(vec![0.0, 0.1])
        .set("sampler.ladder", "adaptive")
        .write(d.path(), "l.toml");
    refused(
        &run(&["run", s(&l), "-q"]),
        &["sampler.ladder", "not with a parameter ladder"],
    );
    // SIGTERM while the final records are written: said so, and the run completes.
    let out = d.path().join("t.h5");
    let o = Run::new(&small)
        .output(&out)
        .env(crate::common::KILL_AT, "finish:copied@TERM")
        .outcome();
    assert!(o.status.success(), "{}", err(&o));
    assert!(
        err(&o).contains("while the final records are written"),
        "{}",
        err(&o)
    );
    assert!(
        !err(&o).contains("then writing a checkpoint"),
        "{}",
        err(&o)
    );
    assert_eq!(crate::common::status_of(&out), "complete");
}
