//! The command line as a user meets it: runs, files, exit codes, determinism.

use crate::common::*;

#[test]
fn a_run_writes_the_documented_layout_and_energy_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "small.toml");
    let out = dir.path().join("small.h5");
    Run::new(&scene).output(&out).ok();
    let f = hdf5::File::open(&out).unwrap();
    let s = |n: &str| crate::common::attr_text(&f, n);
    assert_eq!(s("format"), "vesica");
    assert_eq!(s("status"), "complete");
    assert_eq!(s("terms"), "stretch,bend");
    let n: i64 = f.attr("n_vertices").unwrap().read_scalar().unwrap();
    assert_eq!(n, 10 * 13 + 2);
    // The resolved scene is stored with every default filled in.
    let scene_text = s("scene");
    assert!(scene_text.contains("checkpoint_every"), "{scene_text}");
    let gamma: f64 = f.attr("gamma").unwrap().read_scalar().unwrap();
    assert!((gamma - 2000.0).abs() < 1e-6);
    for (name, shape) in [
        ("mesh/triangles", vec![260, 3]),
        ("mesh/edges", vec![390, 2]),
        ("final/positions", vec![1, 132, 3]),
        ("final/types", vec![1, 132]),
        ("final/temperature", vec![1]),
        ("final/energy/stretch", vec![1]),
        ("final/energy/total", vec![1]),
        ("samples/step", vec![7]),
        ("samples/temperature", vec![7, 1]),
        ("samples/energy/bend", vec![7, 1]),
        ("samples/acceptance/displacement", vec![7, 1]),
        ("samples/drift", vec![7, 1]),
        ("frames/step", vec![4]),
        ("frames/positions", vec![4, 1, 132, 3]),
    ] {
        assert_eq!(f.dataset(name).unwrap().shape(), shape, "{name}");
    }
    assert!(
        f.dataset("final/energy/line_tension").is_err(),
        "absent terms are not written"
    );
    let steps = f
        .dataset("samples/step")
        .unwrap()
        .read_raw::<i64>()
        .unwrap();
    assert_eq!(steps, vec![0, 50, 100, 150, 200, 250, 300]);
    // The linear schedule ends at exactly t_end = 0.
    assert_eq!(read_f64(&out, "final/temperature"), vec![0.0]);
    let drift = read_f64(&out, "samples/drift");
    let e = read_f64(&out, "samples/energy/total");
    for (d, e) in drift.iter().zip(&e) {
        assert!(d.abs() <= 1e-10 * e.abs());
    }
    let o = run_ok(&["energy", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok:"));
}

#[test]
fn an_existing_output_is_kept_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "small.toml");
    let out = dir.path().join("keep.h5");
    std::fs::write(&out, b"precious").unwrap();
    let o = Run::new(&scene).output(&out).outcome();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"));
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    Run::new(&scene).output(&out).force().ok();
    assert_ne!(std::fs::read(&out).unwrap(), b"precious");
}

#[test]
fn bad_scene_values_exit_2_naming_the_key_and_create_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // One type with kappa given (eps 1, kappa 0.1 on the (3,1) mesh), then one mistake.
    let valid = || {
        Scene::new()
            .mesh(3, 1)
            .set("material.eps", 1.0)
            .set("material.kappa", 0.1)
    };
    let a = Type {
        name: "a",
        eps: 1.0,
        kappa: 0.1,
    };
    let b = Type { name: "b", ..a };
    let cases: Vec<(Scene, &str)> = vec![
        (valid().set("unknown", 1), "unknown"),
        (valid().mesh(0, 0), "mesh.p"),
        (valid().set("material.eps", -1.0), "material.eps"),
        (valid().set("material.fvk", 3.0), "material.fvk"),
        (valid().set("material.eps", "soft"), "material.eps"),
        (
            valid()
                .set("energy.bend", "critical")
                .set("energy.theta_c_deg", 200.0),
            "energy.theta_c_deg",
        ),
        (
            valid()
                .set("sampler.kind", "tempering")
                .set("sampler.t_min", 1.0)
                .set("sampler.t_max", 0.1),
            "sampler.t_min",
        ),
        (valid().step(0.0), "sampler.step"),
        (
            Scene::new().mesh(3, 1).types(&[a, b], &[0.5, 0.2]),
            "material.types",
        ),
        (
            valid().schedule("exponential", 1e-3, 0.0),
            "sampler.schedule.t_end",
        ),
    ];
    for (i, (bad, key)) in cases.iter().enumerate() {
        let scene = bad.write(dir.path(), &format!("bad{i}.toml"));
        let out = dir.path().join(format!("bad{i}.h5"));
        let o = Run::new(&scene).output(&out).loud().outcome();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "case {i}: {err}");
        assert!(
            err.contains(key),
            "case {i}: message should name `{key}`: {err}"
        );
        assert!(
            err.contains(&format!("bad{i}.toml")),
            "case {i}: message should name the file: {err}"
        );
        assert!(!err.contains("panicked"), "case {i}: {err}");
        assert_eq!(
            err.trim().lines().count(),
            1,
            "case {i}: one clear line: {err}"
        );
        assert!(!out.exists(), "case {i}: no output for bad input");
    }
}

#[test]
fn set_overrides_reach_the_run_and_the_stored_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "small.toml");
    let out = dir.path().join("set.h5");
    Run::new(&scene)
        .output(&out)
        .set("material.fvk", 500)
        .set("mesh.p", 2)
        .set("sampler.sweeps", 20)
        .seed(99)
        .ok();
    let f = hdf5::File::open(&out).unwrap();
    let gamma: f64 = f.attr("gamma").unwrap().read_scalar().unwrap();
    assert!((gamma - 500.0).abs() < 1e-9);
    let seed: u64 = f.attr("seed").unwrap().read_scalar().unwrap();
    assert_eq!(seed, 99);
    let n: i64 = f.attr("n_vertices").unwrap().read_scalar().unwrap();
    assert_eq!(n, 10 * 7 + 2);
    let text = crate::common::attr_text(&f, "scene");
    let stored: vesica::scene::Scene = toml::from_str(&text).unwrap();
    assert_eq!(stored.material.fvk, Some(500.0));
    assert_eq!(stored.sampler.sweeps, 20);
    let o = Run::new(&scene)
        .loud()
        .output(&dir.path().join("x.h5"))
        .set("material.typo", 1)
        .outcome();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("typo"));
}

#[test]
fn same_seed_gives_bitwise_identical_datasets_for_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    let mut files = Vec::new();
    for threads in [1, 2, 3] {
        let out = dir.path().join(format!("t{threads}.h5"));
        Run::new(&scene).output(&out).threads(threads).ok();
        files.push(datasets(&out));
    }
    assert!(files[0].iter().any(|(n, _)| n == "/exchange/acceptance"));
    assert!(files[0]
        .iter()
        .any(|(n, _)| n == "/samples/acceptance/swap"));
    for other in &files[1..] {
        assert_eq!(files[0].len(), other.len());
        for (a, b) in files[0].iter().zip(other) {
            assert_eq!(a.0, b.0);
            assert!(a.1 == b.1, "{} differs between thread counts", a.0);
        }
    }
    // A different seed gives a different run.
    let out = dir.path().join("other.h5");
    Run::new(&scene).output(&out).seed(12).ok();
    let other = datasets(&out);
    let pos = |v: &Vec<(String, Vec<u8>)>| {
        v.iter()
            .find(|(n, _)| n == "/final/positions")
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(pos(&files[0]), pos(&other));
}

#[test]
fn mesh_command_prints_counts_and_defects() {
    let o = run_ok(&["mesh", "12", "3"]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("N = 1892  F = 3780  E = 5670"), "{s}");
    assert!(
        s.contains("five-fold defects: 0 1 2 3 4 5 6 7 8 9 10 11"),
        "{s}"
    );
    let o = vesica().args(["mesh", "0", "0"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn the_quench_lowers_every_slot_to_its_force_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    let out = dir.path().join("q.h5");
    Run::new(&scene)
        .output(&out)
        .set("sampler.quench", true)
        .set("sampler.quench_tolerance", 1e-7)
        .ok();
    let before = read_f64(&out, "quench/energy_before/total");
    let after = read_f64(&out, "final/energy/total");
    let force = read_f64(&out, "quench/max_force");
    assert_eq!(before.len(), 4);
    for k in 0..4 {
        assert!(
            after[k] < before[k],
            "slot {k}: {} -> {}",
            before[k],
            after[k]
        );
        assert!(force[k] <= 1e-7, "slot {k}: max force {}", force[k]);
    }
    let o = run_ok(&["energy", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok:"));
}

/// A critical-angle quench by each method: what stopped it is written under /quench
/// (criterion index, its names, the measure the rule read), never the cap here, and
/// `vesica info` says it.
#[test]
fn the_quench_records_what_stopped_it_and_info_shows_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    for method in ["lbfgs", "fire"] {
        let out = dir.path().join(format!("{method}.h5"));
        Run::new(&scene)
            .output(&out)
            .set("sampler.quench", true)
            .set("energy.bend", "\"critical\"")
            .set("energy.theta_c_deg", "6.0")
            .set("sampler.quench_method", format!("\"{method}\""))
            .ok();
        let f = hdf5::File::open(&out).unwrap();
        let q = f.group("quench").unwrap();
        let names: hdf5::types::VarLenUnicode =
            q.attr("criterion_names").unwrap().read_scalar().unwrap();
        let names: Vec<&str> = names.as_str().split(' ').collect();
        assert_eq!(
            names,
            ["force", "subgradient", "energy", "precision", "cap"]
        );
        let crit = q.dataset("criterion").unwrap().read_raw::<u8>().unwrap();
        let conv = q.dataset("converged").unwrap().read_raw::<u8>().unwrap();
        let sub = read_f64(&out, "quench/max_subgradient");
        let force = read_f64(&out, "quench/max_force");
        let stages = q.dataset("stages").unwrap().read_raw::<i64>().unwrap();
        assert_eq!(crit.len(), 4);
        for k in 0..4 {
            let c = names[crit[k] as usize];
            assert_ne!(c, "cap", "{method} slot {k}");
            assert_eq!(conv[k], 1);
            if c == "force" || c == "subgradient" {
                assert!(sub[k] <= 1e-6, "{method} slot {k}: {c} at {}", sub[k]);
            }
            if method == "fire" {
                assert_eq!((c, stages[k], sub[k]), ("force", 1, force[k]));
            } else {
                assert!(
                    stages[k] >= 9 && c != "force",
                    "{method} slot {k}: {c}, {} stages",
                    stages[k]
                );
            }
        }
        let info = String::from_utf8(run_ok(&["info", s(&out)]).stdout).unwrap();
        assert!(info.contains("(stopped by "), "{info}");
        let json: serde_json::Value =
            serde_json::from_slice(&run_ok(&["info", s(&out), "--json"]).stdout).unwrap();
        let slot0 = &json["slots"][0];
        assert_eq!(slot0["quench_criterion"], names[crit[0] as usize], "{json}");
    }
}

/// An anneal that ends at its lowest energy: the best configuration is slot 0's own, is
/// quenched once, and /best carries exactly slot 0's quenched state and report.
#[test]
fn a_best_that_is_the_final_state_shares_its_quench() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::small().write(dir.path(), "a.toml");
    let out = dir.path().join("a.h5");
    Run::new(&scene)
        .output(&out)
        .set("sampler.quench", true)
        .set("energy.bend", "\"critical\"")
        .set("energy.theta_c_deg", "5.0")
        .ok();
    let f = hdf5::File::open(&out).unwrap();
    let best = f.group("best").unwrap();
    let step = |g: &hdf5::Group| g.attr("step").unwrap().read_scalar::<i64>().unwrap();
    assert_eq!(
        step(&best),
        step(&f.group("final").unwrap()),
        "the best is the final state"
    );
    let final_x = f
        .dataset("final/positions")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    let best_x = best
        .dataset("quenched_positions")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    assert_eq!(best_x, final_x);
    let it = best
        .attr("quench_iterations")
        .unwrap()
        .read_scalar::<i64>()
        .unwrap();
    assert_eq!(
        it,
        f.dataset("quench/iterations")
            .unwrap()
            .read_raw::<i64>()
            .unwrap()[0]
    );
    assert_eq!(
        read_f64(&out, "best/quenched_energy/total"),
        read_f64(&out, "final/energy/total")
    );
}

#[test]
fn a_run_can_start_from_the_final_state_of_another() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::tempering().write(dir.path(), "t.toml");
    let first = dir.path().join("first.h5");
    Run::new(&scene).output(&first).ok();
    let second = dir.path().join("second.h5");
    let from = format!("\"{}\"", first.display());
    Run::new(&scene)
        .output(&second)
        .set("initial.from", &from)
        .set("initial.slot", 2)
        .set("sampler.kind", "\"anneal\"")
        .ok();
    // The second run's first sample is the first run's final slot 2, exactly.
    let e_final = read_f64(&first, "final/energy/total")[2];
    let e0 = read_f64(&second, "samples/energy/total")[0];
    assert_eq!(e_final, e0);
    let x1 = read_f64(&first, "final/positions");
    let x0 = read_f64(&second, "frames/positions");
    assert_eq!(
        &x1[2 * (x1.len() / 4)..3 * (x1.len() / 4)],
        &x0[..x1.len() / 4]
    );
    // A file of another mesh is refused, naming the key.
    let o = Run::new(&scene)
        .loud()
        .output(&dir.path().join("x.h5"))
        .set("initial.from", &from)
        .set("mesh.p", 4)
        .outcome();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("initial.from"), "{}", stderr(&o));
}
