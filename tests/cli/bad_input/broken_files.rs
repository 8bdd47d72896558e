//! `vesica resume` and `vesica energy` on broken files: missing, not HDF5, a directory,
//! HDF5 but not vesica's, truncated, and unfinished without its checkpoint. Neither
//! changes the file or creates anything beside it.

use std::path::{Path, PathBuf};

use super::*;

/// Runs `resume` and `energy` on `file` and checks the contract for both, and that
/// neither changes the file nor creates anything beside it (no checkpoint).
fn check_broken_file(what: &str, file: &Path) {
    let dir = file.parent().unwrap();
    let before_files = entries(dir);
    let before = std::fs::read(file).ok();
    let mut failures = Vec::new();
    for cmd in ["resume", "energy"] {
        let mut args = vec![cmd.to_string(), s(file)];
        if cmd == "resume" {
            args.push("-q".into());
        }
        let o = run_in(dir, &args);
        eprintln!("{cmd} on {what}: {}", o.stderr.trim_end());
        let mut bad = contract_violations(&o, Some(file), None);
        if file.is_file() && std::fs::read(file).ok() != before {
            bad.push("the file was changed".into());
        }
        let after_files = entries(dir);
        if after_files != before_files {
            bad.push(format!(
                "files created or removed: {before_files:?} -> {after_files:?}"
            ));
        }
        if !bad.is_empty() {
            failures.push(report(&format!("vesica {cmd} on {what}"), &o, &bad));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// A complete run of the valid scene into `dir/name`.
fn real_run(dir: &Path, name: &str) -> PathBuf {
    let scene = dir.join("valid.toml");
    std::fs::write(&scene, valid().text()).unwrap();
    let out = dir.join(name);
    let o = run_in(dir, &run_args(&scene, &out));
    assert_eq!(o.code, Some(0), "the valid scene must run: {}", o.stderr);
    std::fs::remove_file(&scene).unwrap();
    out
}

#[test]
fn resume_and_energy_on_a_missing_file() {
    let work = tempfile::tempdir().unwrap();
    check_broken_file("a missing file", &work.path().join("missing.h5"));
}

#[test]
fn resume_and_energy_on_a_file_that_is_not_hdf5() {
    let work = tempfile::tempdir().unwrap();
    let f = work.path().join("notes.h5");
    std::fs::write(&f, "these are my notes, not an HDF5 file\n").unwrap();
    check_broken_file("a text file", &f);
    let empty = work.path().join("empty.h5");
    std::fs::write(&empty, b"").unwrap();
    check_broken_file("an empty file", &empty);
}

#[test]
fn resume_and_energy_on_a_directory() {
    let work = tempfile::tempdir().unwrap();
    let d = work.path().join("run.h5");
    std::fs::create_dir(&d).unwrap();
    check_broken_file("a directory", &d);
}

#[test]
fn resume_and_energy_on_an_hdf5_file_that_is_not_a_vesica_file() {
    let work = tempfile::tempdir().unwrap();
    let plain = work.path().join("plain.h5");
    {
        let _h5 = h5_here();
        let f = hdf5::File::create(&plain).unwrap();
        f.create_group("results").unwrap();
        f.new_dataset_builder()
            .with_data(&[1i64, 2, 3][..])
            .create("results/x")
            .unwrap();
    }
    check_broken_file("an HDF5 file without vesica attributes", &plain);
    let other = work.path().join("other.h5");
    {
        let _h5 = h5_here();
        let f = hdf5::File::create(&other).unwrap();
        vesica::os::h5::attr_str(&f, "format", "netcdf4").unwrap();
        vesica::os::h5::attr_str(&f, "status", "interrupted").unwrap();
    }
    check_broken_file("an HDF5 file of another format", &other);
}

#[test]
fn resume_and_energy_on_a_truncated_hdf5_file() {
    let work = tempfile::tempdir().unwrap();
    let out = real_run(work.path(), "run.h5");
    let bytes = std::fs::read(&out).unwrap();
    std::fs::write(&out, &bytes[..bytes.len() / 2]).unwrap();
    check_broken_file("a vesica file truncated to half its size", &out);
}

/// An interrupted-looking vesica file whose checkpoint is gone: resume cannot find
/// OUT.h5.checkpoint; energy has no final state to check.
#[test]
fn resume_and_energy_on_an_unfinished_file_without_checkpoint() {
    let work = tempfile::tempdir().unwrap();
    let out = real_run(work.path(), "run.h5");
    let cp = PathBuf::from(format!("{}.checkpoint", out.display()));
    if cp.exists() {
        std::fs::remove_file(&cp).unwrap();
    }
    {
        let _h5 = h5_here();
        let f = hdf5::File::open_rw(&out).unwrap();
        vesica::os::h5::attr_str(&f, "status", "interrupted").unwrap();
    }
    check_broken_file("an interrupted vesica file without its checkpoint", &out);
}
