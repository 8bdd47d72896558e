//! Unit tests of scene composition (`base = "PATH"`).

use std::path::{Path, PathBuf};

use crate::scene::*;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(d) = p.parent() {
        std::fs::create_dir_all(d).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

const METHOD: &str = "[sampler]\nkind = \"tempering\"\nsweeps = 500\nreplicas = 3\n\
    ladder = [1e-4, 2e-4, 4e-4]\n[sampler.schedule]\nkind = \"linear\"\nt_start = 1e-3\n\
    t_end = 1e-4\n[output]\nsample_every = 10\nframe_every = 100\n";

const SHELL: &str = "[mesh]\np = 3\nq = 1\n[material]\nline_tension = 0.1\n\
    [[material.types]]\nname = \"a\"\neps = 2.0\nkappa = 0.2\nfraction = 0.5\n\
    [[material.types]]\nname = \"b\"\neps = 1.0\nkappa = 0.1\nfraction = 0.5\n";

#[test]
fn tables_merge_key_by_key_the_later_file_winning_arrays_whole() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "method.toml", METHOD);
    let top = write(
        d.path(),
        "top.toml",
        &format!(
            "base = \"method.toml\"\n{SHELL}[sampler]\nsweeps = 800\nladder = [1e-3, 2e-3, 3e-3]\n\
             [sampler.schedule]\nt_end = 0.0\n[output]\nframe_every = 50\n"
        ),
    );
    let s = load(&top, &[]).unwrap().scene;
    // Later wins, nested tables merged key by key.
    assert_eq!(s.sampler.sweeps, 800);
    assert_eq!(s.sampler.kind, SamplerKind::Tempering);
    assert_eq!(s.sampler.replicas, 3);
    let sc = s.sampler.schedule.as_ref().unwrap();
    assert_eq!((sc.t_start, sc.t_end), (1e-3, 0.0));
    assert_eq!((s.output.sample_every, s.output.frame_every), (10, 50));
    // Arrays replaced whole.
    assert_eq!(s.sampler.ladder, Ladder::List(vec![1e-3, 2e-3, 3e-3]));
    // The resolved scene has no base: it is the merged result, and reads back as itself.
    let text = s.to_toml();
    assert!(!text.contains("base"), "{text}");
    assert_eq!(parse(Path::new("stored"), &text, &[]).unwrap().scene, s);
}

#[test]
fn arrays_of_tables_are_replaced_whole_and_bases_chain() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "lib/method.toml", METHOD);
    write(
        d.path(),
        "lib/shell.toml",
        &format!("base = \"method.toml\"\n{SHELL}"),
    );
    let one_type = "[material]\nline_tension = 0.0\n[[material.types]]\nname = \"only\"\n\
        eps = 3.0\nkappa = 0.3\nfraction = 1.0\n";
    let top = write(
        d.path(),
        "runs/top.toml",
        &format!("base = \"../lib/shell.toml\"\n{one_type}"),
    );
    let s = load(&top, &[]).unwrap().scene;
    let types = s.material.types.as_ref().unwrap();
    assert_eq!(types.len(), 1);
    assert_eq!((types[0].name.as_str(), types[0].eps), ("only", 3.0));
    assert_eq!(s.mesh.p, 3);
    assert_eq!(s.sampler.sweeps, 500);
}

/// A relative base is found from the scene's directory, whatever the working directory
/// (the scene is named here by a path relative to another directory than its own).
#[test]
fn relative_bases_are_relative_to_the_scene_file() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "a/b/method.toml", METHOD);
    let top = write(
        d.path(),
        "a/b/top.toml",
        &format!("base = \"method.toml\"\n{SHELL}"),
    );
    let cwd = std::env::current_dir().unwrap();
    let rel = pathdiff(&top, &cwd);
    assert!(rel.is_relative());
    let s = load(&rel, &[]).unwrap().scene;
    assert_eq!(s.sampler.sweeps, 500);
    // An absolute base works too.
    let abs = d.path().join("a/b/method.toml");
    let top2 = write(
        d.path(),
        "c/top.toml",
        &format!("base = {:?}\n{SHELL}", abs.display().to_string()),
    );
    assert_eq!(load(&top2, &[]).unwrap().scene.sampler.sweeps, 500);
}

/// `to` relative to `from` (both absolute), with `..` segments.
fn pathdiff(to: &Path, from: &Path) -> PathBuf {
    let to: Vec<_> = to.components().collect();
    let from: Vec<_> = from.components().collect();
    let common = to.iter().zip(&from).take_while(|(a, b)| a == b).count();
    let mut p = PathBuf::new();
    for _ in common..from.len() {
        p.push("..");
    }
    for c in &to[common..] {
        p.push(c);
    }
    p
}

#[test]
fn overrides_apply_after_composition() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "method.toml", METHOD);
    let top = write(
        d.path(),
        "top.toml",
        &format!("base = \"method.toml\"\n{SHELL}[sampler]\nsweeps = 800\n"),
    );
    let set = vec![
        "sampler.sweeps=900".to_string(),
        "output.sample_every=5".into(),
    ];
    let s = load(&top, &set).unwrap().scene;
    assert_eq!((s.sampler.sweeps, s.output.sample_every), (900, 5));
    let e = load(&top, &["base=method.toml".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--set base=method.toml") && e.contains("cannot be set"),
        "{e}"
    );
}

#[test]
fn missing_cyclic_and_broken_bases_name_the_file_and_base() {
    let d = tempfile::tempdir().unwrap();
    let top = write(
        d.path(),
        "top.toml",
        &format!("base = \"nope.toml\"\n{SHELL}"),
    );
    let e = load(&top, &[]).unwrap_err().to_string();
    assert!(
        e.contains("top.toml: `base`: cannot read") && e.contains("nope.toml"),
        "{e}"
    );

    let a = write(
        d.path(),
        "a.toml",
        "base = \"b.toml\"\n[mesh]\np = 3\nq = 1\n",
    );
    write(
        d.path(),
        "b.toml",
        "base = \"a.toml\"\n[sampler]\nsweeps = 5\n",
    );
    let e = load(&a, &[]).unwrap_err().to_string();
    assert!(e.contains("`base`: a cycle of bases:"), "{e}");
    assert!(e.contains("a.toml -> ") && e.contains("b.toml -> "), "{e}");
    let selfish = write(d.path(), "self.toml", "base = \"./self.toml\"\n");
    let e = load(&selfish, &[]).unwrap_err().to_string();
    assert!(e.contains("self.toml: `base`: a cycle of bases"), "{e}");

    write(d.path(), "bad.toml", "[mesh\np = 3\n");
    let top = write(
        d.path(),
        "top2.toml",
        &format!("base = \"bad.toml\"\n{SHELL}"),
    );
    let e = load(&top, &[]).unwrap_err().to_string();
    assert!(
        e.contains("top2.toml: `base`:") && e.contains("bad.toml: not valid TOML at line 1"),
        "{e}"
    );

    let top = write(d.path(), "top3.toml", &format!("base = 3\n{SHELL}"));
    let e = load(&top, &[]).unwrap_err().to_string();
    assert!(e.contains("top3.toml: `base`: must be a path"), "{e}");
}

/// A value that is wrong only in the merged scene is blamed on the scene named on the
/// command line (the one whose merged result is checked).
#[test]
fn validation_errors_of_the_merged_scene_name_the_given_file() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "method.toml", METHOD);
    let top = write(
        d.path(),
        "top.toml",
        &format!("base = \"method.toml\"\n{SHELL}[sampler]\nreplicas = 4\n"),
    );
    let e = load(&top, &[]).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}: `sampler.ladder`", top.display())),
        "{e}"
    );
}

#[test]
fn merge_semantics_on_tables() {
    let mut base: toml::Table =
        toml::from_str("a = 1\n[t]\nx = 1\ny = [1, 2]\n[t.u]\nz = 1\n").unwrap();
    let over: toml::Table = toml::from_str("b = 2\n[t]\ny = [3]\n[t.u]\nw = 2\n").unwrap();
    compose::merge(&mut base, over);
    let want: toml::Table =
        toml::from_str("a = 1\nb = 2\n[t]\nx = 1\ny = [3]\n[t.u]\nz = 1\nw = 2\n").unwrap();
    assert_eq!(base, want);
    // A value replaced by a table and a table by a value: the later file wins.
    let mut base: toml::Table = toml::from_str("a = 1\n[t]\nx = 1\n").unwrap();
    compose::merge(&mut base, toml::from_str("t = 5\n[a]\nx = 2\n").unwrap());
    assert_eq!(
        base,
        toml::from_str::<toml::Table>("t = 5\n[a]\nx = 2\n").unwrap()
    );
}
