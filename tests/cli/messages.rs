//! Issue 22, item 6: messages in a user's words and small promises of the command line.

use crate::common::{code_of, Run, Scene};

#[test]
fn integer_keys_take_integral_floats_and_messages_speak_plainly() {
    let d = tempfile::tempdir().unwrap();
    let scene = Scene::tiny().write(d.path(), "a.toml");
    let out = d.path().join("a.h5");
    let run = || Run::new(&scene).output(&out);
    // 1e3 is a whole number: 1000 sweeps, in the file and on the command line.
    let (code, e) = run().set("sampler.sweeps", "1e3").code();
    assert_eq!(code, Some(0), "{e}");
    let f = hdf5::File::open(&out).unwrap();
    let text = crate::common::attr_text(&f, "scene");
    assert!(text.contains("sweeps = 1000\n"), "{text}");
    drop(f);
    let floats = Scene::tiny()
        .set("sampler.sweeps", 20.0)
        .write(d.path(), "f.toml");
    let (code, e) = Run::new(&floats).output(&d.path().join("f.h5")).code();
    assert_eq!(code, Some(0), "{e}");
    // Not whole, or not a number: in words, and on the command line when it came from there.
    let (code, e) = run().force().set("sampler.sweeps", "1.5").code();
    assert_eq!(code, Some(2));
    assert!(e.contains("--set sampler.sweeps=1.5 (command line"), "{e}");
    assert!(e.contains("expected a whole number"), "{e}");
    assert!(!e.contains("u64"), "{e}");
    let (code, e) = run().force().set("material.eps", "abc").code();
    assert_eq!(code, Some(2));
    assert!(
        e.contains("--set material.eps=abc") && e.contains("expected a number"),
        "{e}"
    );
    assert!(!e.contains("f64"), "{e}");
    // A range error of a --set value names the command line too.
    let (code, e) = run().force().set("sampler.step", 2).code();
    assert_eq!(code, Some(2));
    assert!(e.contains("--set sampler.step=2 (command line"), "{e}");
    // The same mistake in the file names the file.
    let bad = Scene::tiny()
        .set("sampler.sweeps", 1.5)
        .write(d.path(), "b.toml");
    let (code, e) = Run::new(&bad).output(&out).force().code();
    assert_eq!(code, Some(2));
    assert!(
        e.contains("b.toml: `sampler.sweeps`") && e.contains("a whole number"),
        "{e}"
    );
}

#[test]
fn info_on_a_missing_file_is_one_clean_line() {
    let (code, e) = code_of(&["info", "nope.h5"]);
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
