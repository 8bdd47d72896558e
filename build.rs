//! Build script: the source revision recorded in every run's file (the root attribute
//! `source_revision`, src/io/provenance.rs).
//!
//! `VESICA_SOURCE_REVISION` is `git describe --always --dirty --tags` of the checkout
//! being built ("-dirty" when a tracked file differs from the commit), or the value of
//! that variable in the build's environment if set (for builds from a tarball), or
//! "unknown" when neither is available. Git is asked again when HEAD, the branch it
//! names, the index, or a file of the package's sources changes, so the value follows
//! commits and edits without rerunning on every test build.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn main() {
    println!("cargo:rerun-if-env-changed=VESICA_SOURCE_REVISION");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-changed=src");
    if let Ok(v) = std::env::var("VESICA_SOURCE_REVISION") {
        println!("cargo:rustc-env=VESICA_SOURCE_REVISION={v}");
        return;
    }
    // The files whose change means another revision or another dirty state; in a
    // worktree they live in the common git directory or the worktree's own.
    let mut watched = vec![
        "HEAD".to_string(),
        "index".to_string(),
        "packed-refs".to_string(),
    ];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        watched.push(branch);
    }
    for name in &watched {
        if let Some(p) = git(&["rev-parse", "--path-format=absolute", "--git-path", name]) {
            if Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    let revision = git(&["describe", "--always", "--dirty", "--tags"])
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=VESICA_SOURCE_REVISION={revision}");
}
