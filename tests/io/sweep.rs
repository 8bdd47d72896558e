//! Parameter sweeps (`vesica::sweep`): a tiny 2 x 2 grid on a (2,1) shell run through
//! `run_sweep` in a temporary directory: outputs, seeds, the summary, skipping complete
//! points, SLURM-style task indices, input errors before anything is created, a changed
//! sweep, and incomplete points (resumed from a checkpoint, or re-run).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use vesica::error::RunError;
use vesica::io::h5::read_attr_str;
use vesica::sweep::{self, run_sweep, Action};

const BASE: &str = r#"
seed = 3
[mesh]
p = 2
q = 1
[material]
eps = 2.0
fvk = 100.0
[energy]
bend = "critical"
theta_c_deg = 10.0
[sampler]
sweeps = 5000
[output]
sample_every = 20
frame_every = 50
checkpoint_every = 50
"#;

/// Keys deliberately not in alphabetical order: the file's order must be kept.
const GRID: &str = r#"
# a 2 x 2 grid
base = "base.toml"
[grid]
"material.fvk" = [50.0, 800.0]
"energy.theta_c_deg" = [3.0, 20.0]
[set]
"sampler.sweeps" = 100
"#;

/// The test that spawns a `vesica run` child takes this exclusively: a child inherits
/// the test process's open HDF5 files, with their locks, for as long as it lives, which
/// would make a concurrent test's output "busy".
static CHILD: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    CHILD.read().unwrap_or_else(|e| e.into_inner())
}

fn setup(sweep_text: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.toml"), BASE).unwrap();
    let file = dir.path().join("sweep.toml");
    std::fs::write(&file, sweep_text).unwrap();
    let out = dir.path().join("out");
    (dir, file, out)
}

fn status(p: &Path) -> String {
    read_attr_str(&hdf5::File::open(p).unwrap(), "status").unwrap()
}

fn attr_f64(p: &Path, name: &str) -> f64 {
    hdf5::File::open(p)
        .unwrap()
        .attr(name)
        .unwrap()
        .read_scalar()
        .unwrap()
}

fn stored_scene(p: &Path) -> toml::Table {
    toml::from_str(&read_attr_str(&hdf5::File::open(p).unwrap(), "scene").unwrap()).unwrap()
}

fn csv_rows(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn input_error(r: Result<sweep::SweepReport, RunError>) -> String {
    match r {
        Err(RunError::Input(e)) => e.to_string(),
        Err(e) => panic!("expected an input error, got {e}"),
        Ok(_) => panic!("expected an input error, the sweep ran"),
    }
}

#[test]
fn a_grid_runs_every_point_writes_the_summary_and_then_skips() {
    let _g = shared();
    let (_d, file, out) = setup(GRID);
    assert_eq!(sweep::point_count(&file).unwrap(), 4);
    let t = Instant::now();
    let rep = run_sweep(&file, &out, None, 2, false).unwrap();
    eprintln!(
        "4 points, 2 jobs: {:.2} s\n{rep}",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(rep.keys, ["material.fvk", "energy.theta_c_deg"]);
    assert_eq!(rep.count(Action::Ran), 4);

    // Row-major, the last key fastest; seeds = base seed + index.
    let expect = [(50.0, 3.0), (50.0, 20.0), (800.0, 3.0), (800.0, 20.0)];
    for (i, &(fvk, th)) in expect.iter().enumerate() {
        let p = out.join(format!("point_00{i}.h5"));
        assert_eq!(rep.points[i].output, p);
        assert_eq!(status(&p), "complete", "{}", p.display());
        assert!(!p.with_extension("h5.checkpoint").exists());
        // The stored scene holds the point's overrides, [set] and its seed.
        let s = stored_scene(&p);
        assert_eq!(s["material"]["fvk"].as_float(), Some(fvk));
        assert_eq!(s["energy"]["theta_c_deg"].as_float(), Some(th));
        assert_eq!(s["sampler"]["sweeps"].as_integer(), Some(100));
        assert_eq!(s["seed"].as_integer(), Some(3 + i as i64));
        let seed: u64 = hdf5::File::open(&p)
            .unwrap()
            .attr("seed")
            .unwrap()
            .read_scalar()
            .unwrap();
        assert_eq!(seed, 3 + i as u64);
        assert!(rep.points[i].energy_per_vertex.is_finite());
    }

    // summary.csv: one row per point with the grid values.
    let (csv, h5) = rep.summary.clone().expect("summary written");
    let (header, rows) = csv_rows(&csv);
    assert_eq!(
        header,
        [
            "index",
            "seed",
            "material.fvk",
            "energy.theta_c_deg",
            "output",
            "status",
            "energy_per_vertex",
            "stretch_per_vertex",
            "bend_per_vertex",
            "line_tension_per_vertex",
            "pressure_per_vertex",
            "wall_seconds",
            "asphericity",
            "reduced_volume",
            "facet_count",
            "large_facet_count",
            "shape_class",
            "error"
        ]
    );
    assert_eq!(rows.len(), 4);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert_eq!(row[0], i.to_string());
        assert_eq!(row[1], (3 + i).to_string());
        assert_eq!(row[2].parse::<f64>().unwrap(), expect[i].0);
        assert_eq!(row[3].parse::<f64>().unwrap(), expect[i].1);
        assert_eq!(row[4], format!("point_00{i}.h5"));
        assert_eq!(row[5], "complete");
        let e: f64 = row[6].parse().unwrap();
        let terms: f64 = (7..11).map(|k| row[k].parse::<f64>().unwrap()).sum();
        assert!(
            (e - terms).abs() <= 1e-12 * e.abs().max(1.0),
            "{e} vs {terms}"
        );
        assert_eq!(row[9], "0", "no line tension on a one-type shell");
        assert!(row[11].parse::<f64>().unwrap() > 0.0);
        // The analysis `vesica analyze` gives the point's file, which now holds
        // /analysis: asphericity, reduced volume, facet counts and class, exactly.
        let stored = vesica::io::analysis::read_report(&out.join(&row[4]), 0).unwrap();
        assert_eq!(row[12].parse::<f64>().unwrap(), stored.asphericity);
        assert_eq!(row[13].parse::<f64>().unwrap(), stored.reduced_volume);
        assert_eq!(row[14], stored.facet_count.to_string());
        assert_eq!(row[15], stored.large_facet_count.to_string());
        assert_eq!(row[16], stored.shape_class);
        assert!(!row[16].is_empty());
        // A (2,1) shell at these gammas is near round: volume close to the sphere's.
        let rv: f64 = row[13].parse().unwrap();
        assert!(rv > 0.9 && rv <= 1.0, "reduced volume {rv}");
        assert!(stored.asphericity >= 0.0 && stored.asphericity < 0.05);
        assert_eq!(rep.points[i].shape_class, stored.shape_class);
        assert_eq!(rep.points[i].facet_count, Some(stored.facet_count));
        // The energy is the file's own.
        let f = hdf5::File::open(out.join(&row[4])).unwrap();
        let total = f
            .dataset("final/energy/total")
            .unwrap()
            .read_raw::<f64>()
            .unwrap()[0];
        assert_eq!(e, total / 72.0);
    }
    // summary.h5: the same columns as datasets.
    let f = hdf5::File::open(&h5).unwrap();
    assert_eq!(read_attr_str(&f, "format").unwrap(), sweep::SUMMARY_FORMAT);
    let fvk = f
        .dataset("material.fvk")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    assert_eq!(fvk, [50.0, 50.0, 800.0, 800.0]);
    let idx = f.dataset("index").unwrap().read_raw::<i64>().unwrap();
    assert_eq!(idx, [0, 1, 2, 3]);
    let st = f
        .dataset("status")
        .unwrap()
        .read_raw::<hdf5::types::VarLenUnicode>()
        .unwrap();
    assert!(st.iter().all(|s| s.as_str() == "complete"));
    let e = f
        .dataset("energy_per_vertex")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    assert_eq!(e[3], rep.points[3].energy_per_vertex);
    assert_eq!(f.dataset("shape_class").unwrap().shape(), [4]);
    let asph = f.dataset("asphericity").unwrap().read_raw::<f64>().unwrap();
    let rv = f
        .dataset("reduced_volume")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    let facets = f.dataset("facet_count").unwrap().read_raw::<i64>().unwrap();
    let large = f
        .dataset("large_facet_count")
        .unwrap()
        .read_raw::<i64>()
        .unwrap();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(asph[i], r[12].parse::<f64>().unwrap());
        assert_eq!(rv[i], r[13].parse::<f64>().unwrap());
        assert_eq!(facets[i].to_string(), r[14]);
        assert_eq!(large[i].to_string(), r[15]);
    }
    let cols = f
        .attr("columns")
        .unwrap()
        .read_raw::<hdf5::types::VarLenUnicode>()
        .unwrap();
    assert_eq!(
        cols.iter().map(|c| c.as_str()).collect::<Vec<_>>(),
        header.iter().map(|c| c.as_str()).collect::<Vec<_>>()
    );
    drop(f);

    // A second call skips every point: the files are not touched.
    let before: Vec<(f64, std::time::SystemTime)> = rep
        .points
        .iter()
        .map(|p| {
            (
                attr_f64(&p.output, "wall_seconds"),
                std::fs::metadata(&p.output).unwrap().modified().unwrap(),
            )
        })
        .collect();
    let t = Instant::now();
    let again = run_sweep(&file, &out, None, 2, false).unwrap();
    eprintln!(
        "second call, all skipped: {:.3} s",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(again.count(Action::Skipped), 4);
    for (p, b) in again.points.iter().zip(&before) {
        assert_eq!(attr_f64(&p.output, "wall_seconds"), b.0);
        assert_eq!(
            std::fs::metadata(&p.output).unwrap().modified().unwrap(),
            b.1
        );
    }
    assert_eq!(csv_rows(&csv).1, rows, "the same summary again");
}

#[test]
fn a_task_index_runs_one_point_and_the_last_task_writes_the_summary() {
    let _g = shared();
    let (_d, file, out) = setup(GRID);
    let rep = run_sweep(&file, &out, Some(2), 1, false).unwrap();
    let names = |out: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(&out), ["point_002.h5"]);
    assert_eq!(rep.points[2].action, Action::Ran);
    assert_eq!(rep.count(Action::NotMine), 3);
    assert_eq!(rep.points[0].status, "missing");
    assert!(rep.summary.is_none());
    // An index past the end is an input error.
    let msg = input_error(run_sweep(&file, &out, Some(4), 1, false));
    assert!(
        msg.contains("--task-index 4") && msg.contains("4 points"),
        "{msg}"
    );
    // The remaining tasks, in any order; the one that completes the sweep writes the summary.
    for i in [0, 3] {
        assert!(run_sweep(&file, &out, Some(i), 1, false)
            .unwrap()
            .summary
            .is_none());
    }
    let last = run_sweep(&file, &out, Some(1), 1, false).unwrap();
    assert_eq!(last.count(Action::Ran), 1);
    assert!(
        last.summary.is_some(),
        "{last}\n{:?}",
        last.points
            .iter()
            .map(|p| (&p.status, &p.error))
            .collect::<Vec<_>>()
    );
    assert_eq!(csv_rows(&out.join("summary.csv")).1.len(), 4);
    // A task whose point is complete skips it (and rewrites the same summary).
    let again = run_sweep(&file, &out, Some(1), 1, false).unwrap();
    assert_eq!(again.points[1].action, Action::Skipped);
}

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
fn explicit_points_keep_their_order_and_their_own_seeds() {
    let _g = shared();
    let (_d, file, out) = setup(
        r#"
base = "base.toml"
[set]
sampler.sweeps = 50          # a bare dotted key is the same as a quoted one
[[points]]
"energy.theta_c_deg" = 7.0
seed = 40
[grid.x]                      # not allowed next to [[points]]
"#,
    );
    let msg = input_error(run_sweep(&file, &out, None, 1, false));
    assert!(msg.contains("not both"), "{msg}");
    std::fs::write(
        &file,
        r#"
base = "base.toml"
[set]
sampler.sweeps = 50
[[points]]
"energy.theta_c_deg" = 7.0
seed = 40
[[points]]
seed = 9
"energy.theta_c_deg" = 12.5
"#,
    )
    .unwrap();
    let sw = sweep::load(&file).unwrap();
    assert_eq!(sw.keys, ["energy.theta_c_deg", "seed"]);
    assert_eq!(
        sw.point(1).unwrap().overrides,
        ["sampler.sweeps=50", "energy.theta_c_deg=12.5", "seed=9"]
    );
    let rep = run_sweep(&file, &out, None, 1, false).unwrap();
    assert_eq!(rep.points[0].seed, 40);
    assert_eq!(rep.points[1].seed, 9);
    let s = stored_scene(&out.join("point_001.h5"));
    assert_eq!(s["energy"]["theta_c_deg"].as_float(), Some(12.5));
    assert_eq!(s["sampler"]["sweeps"].as_integer(), Some(50));
    // `seed` is a grid key here: no separate seed column.
    let (header, rows) = csv_rows(&out.join("summary.csv"));
    assert_eq!(&header[..3], ["index", "energy.theta_c_deg", "seed"]);
    assert_eq!(rows[1][2], "9");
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
    let killed_mid_run = status(&p0) != "complete";

    let rep = run_sweep(&file, &out, None, 1, false).unwrap();
    if killed_mid_run {
        assert_eq!(rep.points[0].action, Action::Resumed);
    } else {
        eprintln!("the kill came after the end: nothing to resume");
        assert_eq!(rep.points[0].action, Action::Skipped);
    }
    assert_eq!(status(&p0), "complete");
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
    vesica::io::h5::attr_str(&hdf5::File::open_rw(&p).unwrap(), "status", "running").unwrap();
    let rep = run_sweep(&file, &whole, None, 1, false).unwrap();
    assert_eq!(rep.points[0].action, Action::Ran);
    assert_eq!(status(&p), "complete");
    assert_ne!(attr_f64(&p, "wall_seconds"), wall);
    // A file that is not HDF5 at all: the same.
    std::fs::write(&p, b"garbage").unwrap();
    let rep = run_sweep(&file, &whole, None, 1, false).unwrap();
    assert_eq!(rep.points[0].action, Action::Ran);
    assert_eq!(status(&p), "complete");
}

#[test]
fn string_values_and_sub_tables_in_the_grid() {
    let _g = shared();
    let (_d, file, out) = setup(
        r#"
base = "base.toml"
[grid]
"energy.bend" = ["critical", "seung-nelson"]
[grid.output]                 # the same as "output.sample_every" = [10, 25]
sample_every = [10, 25]
[set]
sampler = { sweeps = 60 }     # a table value merges: sampler.sweeps = 60
"#,
    );
    let sw = sweep::load(&file).unwrap();
    assert_eq!(sw.keys, ["energy.bend", "output.sample_every"]);
    // Bare dotted keys with one first segment share a table (TOML): they group.
    let other = file.with_file_name("dotted.toml");
    std::fs::write(
        &other,
        "base = \"base.toml\"\n[grid]\nmaterial.fvk = [1.0]\nenergy.theta_c_deg = [2.0]\n\
         material.eps = [3.0]\n\"sampler.step\" = [0.01]\n",
    )
    .unwrap();
    assert_eq!(
        sweep::load(&other).unwrap().keys,
        [
            "material.fvk",
            "material.eps",
            "energy.theta_c_deg",
            "sampler.step"
        ]
    );
    assert_eq!(
        sw.point(3).unwrap().overrides,
        [
            "sampler.sweeps=60",
            "energy.bend=\"seung-nelson\"",
            "output.sample_every=25",
            "seed=6"
        ]
    );
    run_sweep(&file, &out, None, 2, false).unwrap();
    let s = stored_scene(&out.join("point_002.h5"));
    assert_eq!(s["energy"]["bend"].as_str(), Some("seung-nelson"));
    assert_eq!(s["output"]["sample_every"].as_integer(), Some(10));
    let (_, rows) = csv_rows(&out.join("summary.csv"));
    assert_eq!(rows[2][2], "seung-nelson");
    assert_eq!(rows[2][3], "10");
    let f = hdf5::File::open(out.join("summary.h5")).unwrap();
    let bend = f
        .dataset("energy.bend")
        .unwrap()
        .read_raw::<hdf5::types::VarLenUnicode>()
        .unwrap();
    assert_eq!(bend[1].as_str(), "critical");
    assert_eq!(bend[2].as_str(), "seung-nelson");
    let every = f
        .dataset("output.sample_every")
        .unwrap()
        .read_raw::<i64>()
        .unwrap();
    assert_eq!(every, [10, 25, 10, 25]);
}

fn bundled_example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("runs/fig6_sweep.toml")
}

#[test]
fn the_bundled_example_sweep_is_valid() {
    let _g = shared();
    let sw = sweep::load(&bundled_example()).unwrap();
    assert_eq!(sw.len(), 9);
    assert_eq!(sweep::point_count(&bundled_example()).unwrap(), 9);
    assert_eq!(sw.keys, ["material.fvk", "energy.theta_c_deg"]);
    assert_eq!(sw.point(8).unwrap().file_name, "point_008.h5");
    assert_eq!(sw.point(5).unwrap().seed, 1 + 5);
}

/// The whole example (about 2 minutes here):
/// `cargo test --release --test io sweep::the_bundled_example_sweep_runs -- --ignored --nocapture`.
#[test]
#[ignore]
fn the_bundled_example_sweep_runs() {
    let _g = shared();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fig6");
    let t = Instant::now();
    let rep = run_sweep(&bundled_example(), &out, None, 2, false).unwrap();
    eprintln!(
        "{rep}\nthe example sweep: {:.1} s",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(rep.count(Action::Ran), 9);
    eprintln!(
        "{}",
        std::fs::read_to_string(out.join("summary.csv")).unwrap()
    );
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
                assert!(
                    err.contains(": stopped by --max-hours 0.000000001: "),
                    "{err}"
                );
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
