//! Bad paths given to `vesica run`: a missing scene file, an output in a missing
//! directory, and an existing output that a bad scene leaves byte for byte.

use super::corpus::parse_case;
use super::*;

#[test]
fn a_missing_scene_file() {
    let work = tempfile::tempdir().unwrap();
    let scene = work.path().join("no_such_scene.toml");
    let out = work.path().join("out.h5");
    let o = run_in(work.path(), &run_args(&scene, &out));
    let mut bad = contract_violations(&o, Some(&scene), None);
    only_files(work.path(), &[], &mut bad);
    assert!(
        bad.is_empty(),
        "{}",
        report("vesica run on a missing scene file", &o, &bad)
    );
}

#[test]
fn an_output_in_a_missing_directory() {
    let work = tempfile::tempdir().unwrap();
    let scene = work.path().join("valid.toml");
    std::fs::write(&scene, valid().text()).unwrap();
    let out = work.path().join("no_such_dir").join("out.h5");
    let o = run_in(work.path(), &run_args(&scene, &out));
    let mut bad = contract_violations(&o, Some(&out), None);
    only_files(work.path(), &["valid.toml"], &mut bad);
    assert!(
        bad.is_empty(),
        "{}",
        report("vesica run -o DIR/out.h5 with DIR missing", &o, &bad)
    );
}

/// An existing output passed with `-o` survives a bad scene byte for byte, with and
/// without `--force`.
#[test]
fn an_existing_output_is_left_unchanged_by_a_bad_scene() {
    let case = parse_case(&corpus_dir().join("types_fraction_above_one.toml"));
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("precious.h5");
    // A real HDF5 file, so nothing could mistake it for garbage to be replaced.
    {
        let _h5 = h5_here();
        let f = hdf5::File::create(&out).unwrap();
        f.new_dataset_builder()
            .with_data(&[1.0f64, 2.0, 3.0][..])
            .create("data")
            .unwrap();
    }
    let before = std::fs::read(&out).unwrap();
    for force in [false, true] {
        let mut args = run_args(&case.path, &out);
        if force {
            args.push("--force".into());
        }
        let o = run_in(work.path(), &args);
        let mut bad = contract_violations(&o, Some(&case.path), Some(&case.key));
        if std::fs::read(&out).ok().as_deref() != Some(before.as_slice()) {
            bad.push("the existing output file was changed or removed".into());
        }
        only_files(work.path(), &["precious.h5"], &mut bad);
        assert!(
            bad.is_empty(),
            "{}",
            report(&format!("vesica {}", args.join(" ")), &o, &bad)
        );
    }
}
