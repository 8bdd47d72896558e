//! What a sweep refuses before it touches anything, and what --force changes: a bad
//! value naming the point and key, mistakes in the sweep file, a changed sweep, more than
//! a million points, and a directory another sweep holds.

use super::*;
use vesica::sweep::{run_sweep, Action};

#[test]
fn a_bad_value_fails_before_anything_is_created_naming_the_point_and_key() {
    let _g = shared();
    let (_d, file, out) = setup(&GRID.replace("[50.0, 800.0]", "[50.0, -1.0]"));
    let msg = input_error(run_sweep(&file, &out, None, 2, false));
    eprintln!("{msg}");
    assert!(msg.contains(&file.display().to_string()), "{msg}");
    assert!(msg.contains("point 2"), "the first bad point: {msg}");
    assert!(msg.contains("`material.fvk`"), "{msg}");
    assert!(msg.contains("-1"), "{msg}");
    assert!(!out.exists(), "nothing is created");
    // The same for one task of an array: every point is checked.
    input_error(run_sweep(&file, &out, Some(0), 1, false));
    assert!(!out.exists());
    assert!(sweep::point_count(&file).is_err());

    // Mistakes in the sweep file itself.
    for (text, needle) in [
        ("base = \"base.toml\"\ngird = 1\n", "gird"),
        ("base = \"nope.toml\"\n[grid]\nseed = [1]\n", "base"),
        ("base = \"base.toml\"\n[grid]\n\"material.fvk\" = 50.0\n", "grid.material.fvk"),
        ("base = \"base.toml\"\n[grid]\n\"material.fvk\" = []\n", "grid.material.fvk"),
        ("base = \"base.toml\"\n", "[grid]"),
        (
            "base = \"base.toml\"\n[grid]\n\"material.fvkk\" = [1.0]\n",
            "fvkk",
        ),
        (
            "base = \"base.toml\"\n[grid]\n\"material.fvk\" = [1.0]\n[set]\n\"material.fvk\" = 2.0\n",
            "set.material.fvk",
        ),
        (
            "base = \"base.toml\"\n[[points]]\n\"material.fvk\" = 1.0\n[[points]]\nseed = 2\n",
            "points[1].material.fvk",
        ),
        (
            "base = \"base.toml\"\n[grid]\n\"output.checkpoint\" = [\"x.ckpt\"]\n",
            "output.checkpoint",
        ),
    ] {
        std::fs::write(&file, text).unwrap();
        let msg = input_error(run_sweep(&file, &out, None, 1, false));
        assert!(msg.contains(needle), "{text:?}: {msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
        assert!(!out.exists());
    }
}

#[test]
fn a_changed_sweep_is_refused_until_forced() {
    let _g = shared();
    let (_d, file, out) = setup(GRID);
    run_sweep(&file, &out, None, 2, false).unwrap();
    std::fs::write(&file, GRID.replace("= 100", "= 120")).unwrap();
    let msg = input_error(run_sweep(&file, &out, None, 2, false));
    assert!(
        msg.contains("point_000.h5") && msg.contains("another scene"),
        "{msg}"
    );
    let rep = run_sweep(&file, &out, None, 2, true).unwrap();
    assert_eq!(rep.count(Action::Ran), 4);
    let s = stored_scene(&out.join("point_003.h5"));
    assert_eq!(s["sampler"]["sweeps"].as_integer(), Some(120));
}

#[test]
fn force_reruns_only_the_points_made_by_another_scene() {
    let _g = shared();
    let two = |theta1: &str| {
        format!(
            "base = \"base.toml\"\n[set]\n\"sampler.sweeps\" = 60\n\
             [[points]]\n\"energy.theta_c_deg\" = 7.0\n\
             [[points]]\n\"energy.theta_c_deg\" = {theta1}\n"
        )
    };
    let (_d, file, out) = setup(&two("12.0"));
    run_sweep(&file, &out, None, 1, false).unwrap();
    let stamp = |i: usize| {
        let p = out.join(format!("point_00{i}.h5"));
        (
            attr_f64(&p, "wall_seconds"),
            std::fs::metadata(&p).unwrap().modified().unwrap(),
        )
    };
    let before = [stamp(0), stamp(1)];
    // An unchanged sweep with --force: nothing to re-run, nothing touched.
    let rep = run_sweep(&file, &out, None, 1, true).unwrap();
    assert_eq!(rep.count(Action::Skipped), 2);
    assert_eq!([stamp(0), stamp(1)], before);
    // Point 1 changed: refused without --force (naming it), re-run alone with it.
    std::fs::write(&file, two("13.0")).unwrap();
    let msg = input_error(run_sweep(&file, &out, None, 1, false));
    assert!(
        msg.contains("point 1") && msg.contains("point_001.h5") && msg.contains("--force"),
        "{msg}"
    );
    assert!(!msg.contains("point 0"), "{msg}");
    let rep = run_sweep(&file, &out, None, 1, true).unwrap();
    assert_eq!(rep.points[0].action, Action::Skipped);
    assert_eq!(rep.points[1].action, Action::Ran);
    assert_eq!(stamp(0), before[0], "point 0 untouched");
    let s = stored_scene(&out.join("point_001.h5"));
    assert_eq!(s["energy"]["theta_c_deg"].as_float(), Some(13.0));
    let (_, rows) = csv_rows(&out.join("summary.csv"));
    assert!(rows.iter().all(|r| r[4] == "complete"), "{rows:?}");
}

/// A grid of `a` x `b` points over two keys that every scene accepts.
fn big_grid(a: usize, b: usize) -> String {
    let list = |n: usize, scale: f64| {
        (1..=n)
            .map(|k| format!("{:?}", k as f64 * scale))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "base = \"base.toml\"\n[grid]\n\"material.fvk\" = [{}]\n\"energy.theta_c_deg\" = [{}]\n",
        list(a, 1.0),
        list(b, 0.01)
    )
}

#[test]
fn a_million_point_grid_is_counted_without_expanding_and_a_larger_one_is_refused() {
    let _g = shared();
    let (_d, file, out) = setup(&big_grid(1000, 1000));
    assert_eq!(sweep::point_count(&file).unwrap(), 1_000_000);
    let sw = sweep::open(&file).unwrap();
    assert_eq!(sw.len(), 1_000_000);
    // Point i's values from i alone: row-major, the last key fastest.
    let v = sw.values(123_456);
    assert_eq!(v[0].as_float(), Some(124.0));
    assert_eq!(v[1].as_float(), Some(457.0 * 0.01));
    let p = sw.point(999_999).unwrap();
    assert_eq!(p.file_name, "point_999999.h5");
    assert_eq!(p.seed, 3 + 999_999);
    assert_eq!(sw.seed(999_999), p.seed);

    // One value too many: refused, naming the file, the grid and the bound.
    std::fs::write(&file, big_grid(1001, 1000)).unwrap();
    let msg = sweep::point_count(&file).unwrap_err().to_string();
    assert_eq!(
        msg,
        format!(
            "{}: `grid`: 1001 x 1000 = 1001000 points, more than the 1000000 a sweep may have: \
             split it into several sweep files",
            file.display()
        )
    );
    input_error(run_sweep(&file, &out, Some(0), 1, false));
    assert!(!out.exists());

    // A bad value anywhere on an axis is found by the count, at its first point.
    std::fs::write(&file, big_grid(1000, 1000).replace("1000.0]", "-1000.0]")).unwrap();
    let msg = sweep::point_count(&file).unwrap_err().to_string();
    assert!(
        msg.contains("point 999000 (") && msg.contains("material.fvk"),
        "{msg}"
    );
}

#[test]
fn a_second_sweep_on_the_same_directory_is_refused() {
    let _g = shared();
    let (_d, file, out) = setup(GRID);
    std::fs::create_dir_all(&out).unwrap();
    // Another sweep running the whole grid holds the directory exclusively: neither a
    // whole sweep nor a task may plan in it (it would remove the other's files).
    let other = std::fs::File::open(&out).unwrap();
    other.try_lock().unwrap();
    for task in [None, Some(1)] {
        let msg = input_error(run_sweep(&file, &out, task, 1, false));
        assert!(
            msg.contains(&out.display().to_string()) && msg.contains("another `vesica sweep`"),
            "{msg}"
        );
        assert!(!msg.contains('\n'));
    }
    assert_eq!(
        std::fs::read_dir(&out).unwrap().count(),
        0,
        "nothing touched"
    );
    // Tasks of a job array share it: a running task admits other tasks, not a whole sweep.
    other.unlock().unwrap();
    other.try_lock_shared().unwrap();
    let rep = run_sweep(&file, &out, Some(1), 1, false).unwrap();
    assert_eq!(rep.points[1].action, Action::Ran);
    let msg = input_error(run_sweep(&file, &out, None, 1, false));
    assert!(msg.contains("a whole sweep needs it alone"), "{msg}");
    // Released: the whole sweep runs (and skips the task's point).
    drop(other);
    let rep = run_sweep(&file, &out, None, 2, false).unwrap();
    assert_eq!(rep.points[1].action, Action::Skipped);
    assert_eq!(rep.count(Action::Ran), 3);
}
