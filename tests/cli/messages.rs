//! Issue 22, item 6: messages in a user's words and small promises of the command line.

use crate::common::{s, vesica, write_scene};

const SMALL: &str = "seed = 2\n[mesh]\np = 2\nq = 1\n[material]\neps = 2.0\nfvk = 500.0\n\
                     [sampler]\nsweeps = 20\n[output]\nsample_every = 5\nframe_every = 10\n";

fn stderr_of(args: &[&str]) -> (Option<i32>, String) {
    let o = vesica().args(args).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn integer_keys_take_integral_floats_and_messages_speak_plainly() {
    let d = tempfile::tempdir().unwrap();
    let scene = write_scene(d.path(), "a.toml", SMALL);
    let out = d.path().join("a.h5");
    // 1e3 is a whole number: 1000 sweeps, in the file and on the command line.
    let (code, e) = stderr_of(&[
        "run",
        s(&scene),
        "-o",
        s(&out),
        "-q",
        "--set",
        "sampler.sweeps=1e3",
    ]);
    assert_eq!(code, Some(0), "{e}");
    let f = hdf5::File::open(&out).unwrap();
    let text = vesica::os::h5::read_attr_str(&f, "scene").unwrap();
    assert!(text.contains("sweeps = 1000\n"), "{text}");
    drop(f);
    let floats = write_scene(
        d.path(),
        "f.toml",
        &SMALL.replace("sweeps = 20", "sweeps = 20.0"),
    );
    let (code, e) = stderr_of(&["run", s(&floats), "-o", s(&d.path().join("f.h5")), "-q"]);
    assert_eq!(code, Some(0), "{e}");
    // Not whole, or not a number: in words, and on the command line when it came from there.
    let (code, e) = stderr_of(&[
        "run",
        s(&scene),
        "-o",
        s(&out),
        "-q",
        "--force",
        "--set",
        "sampler.sweeps=1.5",
    ]);
    assert_eq!(code, Some(2));
    assert!(e.contains("--set sampler.sweeps=1.5 (command line"), "{e}");
    assert!(e.contains("expected a whole number"), "{e}");
    assert!(!e.contains("u64"), "{e}");
    let (code, e) = stderr_of(&[
        "run",
        s(&scene),
        "-o",
        s(&out),
        "-q",
        "--force",
        "--set",
        "material.eps=abc",
    ]);
    assert_eq!(code, Some(2));
    assert!(
        e.contains("--set material.eps=abc") && e.contains("expected a number"),
        "{e}"
    );
    assert!(!e.contains("f64"), "{e}");
    // A range error of a --set value names the command line too.
    let (code, e) = stderr_of(&[
        "run",
        s(&scene),
        "-o",
        s(&out),
        "-q",
        "--force",
        "--set",
        "sampler.step=2",
    ]);
    assert_eq!(code, Some(2));
    assert!(e.contains("--set sampler.step=2 (command line"), "{e}");
    // The same mistake in the file names the file.
    let bad = write_scene(
        d.path(),
        "b.toml",
        &SMALL.replace("sweeps = 20", "sweeps = 1.5"),
    );
    let (code, e) = stderr_of(&["run", s(&bad), "-o", s(&out), "-q", "--force"]);
    assert_eq!(code, Some(2));
    assert!(
        e.contains("b.toml: `sampler.sweeps`") && e.contains("a whole number"),
        "{e}"
    );
}

#[test]
fn info_on_a_missing_file_is_one_clean_line() {
    let (code, e) = stderr_of(&["info", "nope.h5"]);
    assert_eq!(code, Some(2));
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("nope.h5") && e.contains("no such file"), "{e}");
    assert!(!e.contains("H5F") && !e.contains("HDF5-DIAG"), "{e}");
}

#[test]
fn the_package_and_the_binary_have_one_version() {
    let root = env!("CARGO_MANIFEST_DIR");
    let py = std::fs::read_to_string(format!("{root}/python/pyproject.toml")).unwrap();
    let init = std::fs::read_to_string(format!("{root}/python/vesica/__init__.py")).unwrap();
    let want = format!("version = \"{}\"", env!("CARGO_PKG_VERSION"));
    assert!(
        py.lines().any(|l| l.trim() == want),
        "pyproject.toml lacks {want}"
    );
    let want = format!("__version__ = \"{}\"", env!("CARGO_PKG_VERSION"));
    assert!(
        init.lines().any(|l| l.starts_with(&want)),
        "__init__.py lacks {want}"
    );
}
