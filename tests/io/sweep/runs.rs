//! What a sweep runs and writes: every point of a grid or of an explicit list with its
//! overrides and seed, the summary (CSV and HDF5), complete points skipped, SLURM-style
//! task indices, string values and sub-tables, and the bundled example.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::*;
use crate::common::status_of;
use vesica::sweep::{run_sweep, Action};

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
        assert_eq!(status_of(&p), "complete", "{}", p.display());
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
        let stored = vesica::format::analysis::read_report(&out.join(&row[4]), 0).unwrap();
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
    // A point's file, its XDMF description and the MDAnalysis topology and view, like
    // `vesica run`'s (one finish stage, one writer).
    assert_eq!(
        names(&out),
        [
            "point_002.h5",
            "point_002.psf",
            "point_002.slot0.h5md",
            "point_002.xdmf"
        ]
    );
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
/// `cargo test --release --test io sweep::runs::the_bundled_example_sweep_runs -- --ignored --nocapture`.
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
