//! The command line's surface: closed pipes, argument errors, help examples, shell
//! completions, manual pages, `vesica info` and the provenance attributes.

use std::path::Path;
use std::process::{Output, Stdio};

use crate::common::*;

/// A pipe whose reading end is already closed: the first write to it fails (EPIPE), as
/// for `vesica ... | (exit 0)`.
fn closed_pipe() -> Stdio {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    Stdio::from(writer)
}

/// Runs vesica with stdout (and, with `both`, stderr) on a closed pipe.
fn with_closed_stdout(args: &[&str], both: bool) -> Output {
    let mut c = vesica();
    c.args(args).stdin(Stdio::null()).stdout(closed_pipe());
    if both {
        c.stderr(closed_pipe());
    } else {
        c.stderr(Stdio::piped());
    }
    c.output().expect("run vesica")
}

fn assert_no_panic(o: &Output, code: i32, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
}

fn info_json(file: &Path) -> serde_json::Value {
    let o = run_ok(&["info", s(file), "--json"]);
    serde_json::from_slice(&o.stdout).expect("info --json is JSON")
}

#[test]
fn a_closed_stdout_never_panics_and_a_run_still_writes_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "small.toml");
    let reference = dir.path().join("reference.h5");
    Run::new(&scene).output(&reference).ok();

    // `vesica run S | (exit 0)`: the summary cannot be printed; the file is complete.
    let out = dir.path().join("piped.h5");
    let o = with_closed_stdout(&["run", s(&scene), "-o", s(&out), "-q"], false);
    assert_no_panic(&o, 0, "run with a closed stdout");
    assert_eq!(status_of(&out), "complete");
    assert_same_datasets(&reference, &out, "with a closed stdout");
    let e = run_ok(&["energy", s(&out)]);
    assert!(String::from_utf8_lossy(&e.stdout).contains("ok:"));

    // Progress lines to a closed stderr (not a terminal: a log line every 5%) too.
    let out2 = dir.path().join("both.h5");
    let o = with_closed_stdout(&["run", s(&scene), "-o", s(&out2)], true);
    assert_eq!(
        o.status.code(),
        Some(0),
        "run with closed stdout and stderr"
    );
    assert_same_datasets(&reference, &out2, "with closed stdout and stderr");

    let sweep = dir.path().join("sweep.toml");
    std::fs::write(
        &sweep,
        "base = \"small.toml\"\n[grid]\n\"material.fvk\" = [500.0, 2000.0]\n[set]\n\"sampler.sweeps\" = 100\n",
    )
    .unwrap();
    let sweep_dir = dir.path().join("sw");
    let ref_dir = dir.path().join("sw_ref");
    for (args, what) in [
        (vec!["mesh", "12", "3"], "mesh"),
        (vec!["analyze", s(&reference)], "analyze"),
        (
            vec!["analyze", s(&reference), "--json", "--no-write"],
            "analyze --json",
        ),
        (vec!["energy", s(&reference)], "energy"),
        (vec!["info", s(&reference)], "info"),
        (vec!["info", s(&reference), "--json"], "info --json"),
        (
            vec!["sweep", s(&sweep), "-o", s(&sweep_dir), "--count"],
            "sweep --count",
        ),
        (vec!["sweep", s(&sweep), "-o", s(&sweep_dir), "-q"], "sweep"),
        (vec!["completions", "bash"], "completions"),
        (vec!["man"], "man"),
        (vec!["--help"], "--help"),
        (vec!["export", "--help"], "export --help"),
    ] {
        let o = with_closed_stdout(&args, false);
        assert_no_panic(&o, 0, what);
    }
    // The sweep ran and summarised although its report could not be printed.
    run_ok(&["sweep", s(&sweep), "-o", s(&ref_dir), "-q"]);
    assert_eq!(
        std::fs::read_to_string(sweep_dir.join("summary.csv"))
            .unwrap()
            .lines()
            .count(),
        3
    );
    assert_same_datasets(
        &ref_dir.join("point_001.h5"),
        &sweep_dir.join("point_001.h5"),
        "sweep point with a closed stdout",
    );
    // A failing command keeps its exit code when it cannot even print its error.
    let o = with_closed_stdout(&["energy", s(&dir.path().join("missing.h5"))], true);
    assert_eq!(o.status.code(), Some(2));
    let o = with_closed_stdout(&["mesh", "0", "0"], true);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_pipe_closed_after_the_first_line_is_not_a_failure() {
    // `vesica mesh 12 3 | head -1`, with the reader going away after one line.
    use std::io::BufRead;
    for args in [
        &["mesh", "12", "3"][..],
        &["completions", "zsh"][..],
        &["man", "run"][..],
    ] {
        let mut child = vesica()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        assert!(!first.is_empty());
        let o = child.wait_with_output().unwrap();
        assert_no_panic(&o, 0, &format!("{args:?} | head -1"));
    }
}

#[test]
fn argument_errors_name_what_is_missing_or_wrong_in_one_line() {
    for (args, needles) in [
        (
            vec!["export", "s.h5", "-o", "s.vtp"],
            vec!["--format <FORMAT>", "vesica export --help"],
        ),
        (
            vec!["export"],
            vec!["--format <FORMAT>", "--output <OUTPUT>", "<FILE>"],
        ),
        (vec!["run"], vec!["<SCENE>", "vesica run --help"]),
        (vec!["mesh", "3"], vec!["<Q>"]),
        (
            vec!["mesh", "x", "3"],
            vec!["'x'", "<P>", "vesica mesh --help"],
        ),
        (
            vec!["export", "s.h5", "--format", "vtx", "-o", "a"],
            vec!["'vtx'", "possible values: vtk, ply, xyz, xdmf"],
        ),
        (
            vec!["analyze", "f.h5", "--no-wrte"],
            vec!["'--no-wrte'", "--no-write"],
        ),
        (vec!["info"], vec!["<FILE>"]),
        (vec!["completions", "tcsh"], vec!["'tcsh'", "bash"]),
        (vec!["bogus"], vec!["'bogus'"]),
    ] {
        let o = vesica().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            err.trim_end().lines().count(),
            1,
            "{args:?}: one line: {err}"
        );
        assert!(err.starts_with("vesica: error: "), "{err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} missing in {err}");
        }
    }
}

#[test]
fn every_command_help_ends_with_examples_of_itself() {
    let top = run_ok(&["--help"]);
    let text = String::from_utf8_lossy(&top.stdout);
    for cmd in [
        "run",
        "resume",
        "energy",
        "export",
        "analyze",
        "sweep",
        "mesh",
        "info",
        "completions",
        "man",
    ] {
        assert!(text.contains(cmd), "{cmd} missing from vesica --help");
        let o = run_ok(&[cmd, "--help"]);
        let help = String::from_utf8_lossy(&o.stdout);
        let examples = help
            .split("Examples:")
            .nth(1)
            .unwrap_or_else(|| panic!("vesica {cmd} --help has no examples"));
        assert!(
            examples.contains(&format!("vesica {cmd} ")),
            "vesica {cmd} --help: examples of another command: {examples}"
        );
    }
}

#[test]
fn completions_and_man_pages_cover_every_command() {
    let bash = run_ok(&["completions", "bash"]);
    let script = String::from_utf8(bash.stdout).unwrap();
    for word in ["info", "sweep", "--max-hours", "--task-index", "--format"] {
        assert!(script.contains(word), "bash completion lacks {word}");
    }
    // The script is valid bash, and completes `vesica in` to `info`.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("vesica.bash");
    std::fs::write(&path, &script).unwrap();
    let probe = format!(
        "source {}; COMP_WORDS=(vesica in); COMP_CWORD=1; COMP_LINE='vesica in'; COMP_POINT=9; \
         _vesica vesica in vesica; printf '%s\\n' \"${{COMPREPLY[@]}}\"",
        path.display()
    );
    let o = crate::common::command("bash")
        .args(["-c", &probe])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let words: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(String::from)
        .collect();
    assert!(words.contains(&"info".to_string()), "{words:?}");
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let o = run_ok(&["completions", shell]);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("sweep"),
            "{shell}"
        );
    }

    let man = run_ok(&["man"]);
    let page = String::from_utf8_lossy(&man.stdout);
    assert!(page.contains(".TH vesica 1"), "{page}");
    let run_page = String::from_utf8_lossy(&run_ok(&["man", "run"]).stdout).to_string();
    assert!(run_page.contains(".TH vesica-run 1") && run_page.contains("Examples"));
    let pages = dir.path().join("man1");
    std::fs::create_dir(&pages).unwrap();
    let o = run_ok(&["man", "--dir", s(&pages)]);
    let listed = String::from_utf8_lossy(&o.stdout).lines().count();
    let mut names: Vec<String> = std::fs::read_dir(&pages)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(listed, names.len());
    for want in [
        "vesica.1",
        "vesica-run.1",
        "vesica-info.1",
        "vesica-sweep.1",
        "vesica-man.1",
    ] {
        assert!(names.contains(&want.to_string()), "{names:?}");
    }
    let bad = vesica()
        .args(["man", "--dir", s(&dir.path().join("none"))])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let bad = vesica().args(["man", "nosuch"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("run, resume"));
}

#[test]
fn info_summarises_a_complete_tempering_run_from_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    let out = dir.path().join("t.h5");
    Run::new(&scene)
        .output(&out)
        .threads(1)
        .set("sampler.quench", true)
        .ok();
    run_ok(&["analyze", s(&out)]);
    let j = info_json(&out);
    assert_eq!(j["status"], "complete");
    assert!(j["writer"].is_null());
    assert_eq!(j["scene"]["mesh"], serde_json::json!([3, 2]));
    assert_eq!(j["scene"]["sampler"], "tempering");
    assert_eq!(j["scene"]["slots"], 4);
    assert_eq!(
        j["scene"]["types"],
        serde_json::json!({"hard": 173, "soft": 19})
    );
    assert_eq!(j["progress"]["sweeps_done"], 200);
    assert_eq!(j["progress"]["sweeps_total"], 200);
    assert_eq!(j["progress"]["samples"], 11);
    // Energies per vertex are the file's, exactly.
    let f = hdf5::File::open(&out).unwrap();
    let n = 192.0;
    let total: Vec<f64> = f.dataset("final/energy/total").unwrap().read_raw().unwrap();
    let bend: Vec<f64> = f.dataset("final/energy/bend").unwrap().read_raw().unwrap();
    let before: Vec<f64> = f
        .dataset("quench/energy_before/total")
        .unwrap()
        .read_raw()
        .unwrap();
    let slots = j["slots"].as_array().unwrap();
    assert_eq!(slots.len(), 4);
    for (k, slot) in slots.iter().enumerate() {
        assert_eq!(slot["from"], "final");
        assert_eq!(slot["energy_per_vertex"].as_f64().unwrap(), total[k] / n);
        assert_eq!(
            slot["terms_per_vertex"]["bend"].as_f64().unwrap(),
            bend[k] / n
        );
        assert_eq!(
            slot["before_quench_per_vertex"].as_f64().unwrap(),
            before[k] / n
        );
    }
    let class = crate::common::attr_text(&f.group("analysis/slot0").unwrap(), "shape_class");
    assert_eq!(slots[0]["shape_class"], class.as_str());
    assert!(slots[1]["shape_class"].is_null(), "slot 1 was not analysed");
    let lowest: f64 = f
        .group("best")
        .unwrap()
        .attr("lowest_total")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(j["best"]["lowest_per_vertex"].as_f64().unwrap(), lowest / n);
    assert_eq!(j["exchange_acceptance"].as_array().unwrap().len(), 3);
    assert!(j["next"].as_str().unwrap().contains("vesica analyze"));

    let text = String::from_utf8(run_ok(&["info", s(&out)]).stdout).unwrap();
    assert!(
        text.starts_with(&format!("{}: complete\n", out.display())),
        "{text}"
    );
    for needle in [
        "(3,2) icosadeltahedron, N = 192",
        "tempering, 4 slots, 200 sweeps",
        &class,
    ] {
        assert!(text.contains(needle), "{needle:?} missing in\n{text}");
    }
    assert!(text.lines().all(|l| l.len() < 300), "{text}");

    // Not a vesica file: exit 2, one line.
    let bogus = dir.path().join("bogus.h5");
    std::fs::write(&bogus, b"not hdf5").unwrap();
    let o = vesica().args(["info", s(&bogus)]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1);
}

/// Waits (at most 30 s) until a process holds `out`'s lock.
fn wait_for_writer(out: &Path) {
    let t = std::time::Instant::now();
    while vesica::os::lock::holder(out).is_none() {
        assert!(
            t.elapsed().as_secs() < 30,
            "no process took {}",
            out.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// A scene that runs for minutes: stopped by the tests long before its end.
fn long_scene(dir: &Path) -> std::path::PathBuf {
    Scene::small().sweeps(3_000_000).write(dir, "long.toml")
}

#[test]
fn info_follows_a_run_through_writing_interrupt_kill_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = long_scene(dir.path());
    let out = dir.path().join("long.h5");

    // Being written: the lock's holder, the checkpoint's progress.
    let child = spawn_run(&scene, &out, std::time::Duration::from_millis(300));
    let j = info_json(&out);
    assert_eq!(j["status"], "running");
    assert_eq!(j["writer"]["pid"], child.id());
    assert_eq!(j["progress"]["sweeps_total"], 3_000_000);
    assert!(j["progress"]["checkpoint"]["sweeps_done"].is_u64());
    assert!(j["next"]
        .as_str()
        .unwrap()
        .contains(&format!("kill -INT {}", child.id())));

    // Interrupted: the checkpoint it left, and the way on.
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130));
    let j = info_json(&out);
    assert_eq!(j["status"], "interrupted");
    assert!(j["writer"].is_null());
    let cp = crate::common::checkpoint::read(&checkpoint_of(&out)).unwrap();
    assert_eq!(j["progress"]["checkpoint"]["sweeps_done"], cp.done);
    assert_eq!(j["progress"]["sweeps_done"], cp.done);
    assert_eq!(j["slots"][0]["from"], "last sample");
    assert!(j["next"]
        .as_str()
        .unwrap()
        .contains(&format!("vesica resume {}", out.display())));
    let p = &j["provenance"];
    assert_eq!(p["resumes"], 0);
    assert_eq!(p["sessions"][0]["outcome"], "interrupted");
    assert!(p["end_time"].is_string());

    // Resumed, then killed: no end time, the second session not ended.
    let child = vesica()
        .args(["resume", s(&out), "-q", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_writer(&out);
    std::thread::sleep(std::time::Duration::from_millis(300));
    signal(&child, "KILL");
    let _ = child.wait_with_output();
    let j = info_json(&out);
    assert_eq!(j["status"], "running");
    assert!(j["writer"].is_null());
    let p = &j["provenance"];
    assert_eq!(p["resumes"], 1);
    assert!(p["end_time"].is_null(), "{p}");
    assert_eq!(p["sessions"].as_array().unwrap().len(), 2);
    assert!(p["sessions"][1]["outcome"].is_null());
    assert_eq!(p["sessions"][1]["threads"], 1);
    assert!(j["next"].as_str().unwrap().contains("vesica resume"));
    let text = String::from_utf8(run_ok(&["info", s(&out)]).stdout).unwrap();
    assert!(text.contains("no process writes it"), "{text}");
}

#[test]
fn provenance_records_the_run_and_each_resume() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "small.toml");
    let out = dir.path().join("p q.h5");
    // The argument vector as the test below reads it back from the file.
    Run::new(&scene).output(&out).threads(1).ok();
    let f = hdf5::File::open(&out).unwrap();
    let attr = |n: &str| crate::common::attr_text(&f, n);
    let cmd = attr("command_line");
    assert!(
        cmd.ends_with(&format!(
            "run {} -o '{}' -q --threads 1",
            s(&scene),
            s(&out)
        )),
        "{cmd}"
    );
    assert_eq!(attr("host"), vesica::os::lock::hostname());
    assert_eq!(
        attr("source_revision"),
        vesica::os::provenance::SOURCE_REVISION
    );
    assert_ne!(attr("source_revision"), "", "build.rs sets it");
    let (start, end) = (attr("start_time"), attr("end_time"));
    for t in [&start, &end] {
        assert_eq!(t.len(), 20, "{t}");
        assert!(t.ends_with('Z') && t.as_bytes()[10] == b'T', "{t}");
    }
    assert!(start <= end);
    let sessions: Vec<vesica::os::provenance::Session> =
        serde_json::from_str(&attr("sessions")).unwrap();
    assert_eq!(sessions.len(), 1);
    assert_eq!(sessions[0].threads, 1);
    assert_eq!(sessions[0].outcome.as_deref(), Some("complete"));
    assert_eq!(sessions[0].command_line, cmd);
    drop(f);

    // Provenance is attributes only: no dataset beyond those of the documented groups.
    for (name, _) in datasets(&out) {
        let top = name.split('/').nth(1).unwrap();
        assert!(
            [
                "mesh",
                "samples",
                "frames",
                "final",
                "best",
                "h5md",
                "particles",
                "observables",
                "connectivity"
            ]
            .contains(&top),
            "{name}"
        );
    }

    // A run interrupted, resumed on two threads and interrupted again: two sessions.
    let long = long_scene(dir.path());
    let a = dir.path().join("a.h5");
    let child = spawn_run(&long, &a, std::time::Duration::from_millis(200));
    signal(&child, "INT");
    assert_eq!(child.wait_with_output().unwrap().status.code(), Some(130));
    let o = vesica()
        .args(["resume", s(&a), "-q", "--threads", "2"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_writer(&a);
    std::thread::sleep(std::time::Duration::from_millis(200));
    signal(&o, "INT");
    assert_eq!(o.wait_with_output().unwrap().status.code(), Some(130));
    let p = &info_json(&a)["provenance"];
    assert_eq!(p["resumes"], 1);
    let s2 = p["sessions"].as_array().unwrap();
    assert_eq!(s2.len(), 2);
    assert_eq!(s2[1]["threads"], 2);
    assert_eq!(s2[1]["outcome"], "interrupted");
    assert!(s2[1]["command_line"].as_str().unwrap().contains("resume"));
    assert!(s2[0]["start_time"].as_str() <= s2[1]["start_time"].as_str());
}

/// Every option of every command says what it does in `--help` (an empty description,
/// as `resume -q` once had, is a user left guessing).
#[test]
fn every_option_of_every_command_is_described_in_its_help() {
    let top = String::from_utf8(run_ok(&["--help"]).stdout).unwrap();
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 9, "{commands:?}");
    for c in &commands {
        let help = String::from_utf8(run_ok(&[c, "--help"]).stdout).unwrap();
        let options: Vec<&str> = help
            .lines()
            .skip_while(|l| !l.starts_with("Options:"))
            .skip(1)
            .take_while(|l| !l.trim().is_empty())
            .collect();
        for (k, l) in options.iter().enumerate() {
            let t = l.trim_start();
            if !t.starts_with('-') {
                continue; // a description line
            }
            // The flag column ends at the first run of two spaces and a description
            // follows, or (long help) the next line is an indented description.
            let same_line = t
                .split_once("  ")
                .is_some_and(|(_, d)| !d.trim().is_empty());
            let next_line = options
                .get(k + 1)
                .is_some_and(|n| !n.trim().is_empty() && !n.trim_start().starts_with('-'));
            assert!(
                same_line || next_line,
                "`vesica {c} --help`: {l:?} has no description"
            );
        }
    }
}
