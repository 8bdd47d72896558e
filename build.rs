//! Build script: the source revision recorded in every run's file (the root attribute
//! `source_revision`, src/io/provenance.rs).
//!
//! `VESICA_SOURCE_REVISION` is `git describe --always --tags` of the checkout being
//! built, with "-dirty" appended when a file the binary is built from (src/, build.rs,
//! Cargo.toml, Cargo.lock) differs from the commit; or the value of that variable in the
//! build's environment if set (for builds from a tarball); or "unknown" when neither is
//! available.
//!
//! Git is asked again when HEAD, the branch it names, the packed refs or one of those
//! files changes, and never writes anything itself: `git describe --dirty` refreshes
//! and rewrites the index (it did in every fresh clone), and a watched index then made
//! the next cargo command rebuild the whole library, `cargo test` after `cargo build`
//! included. The index is not watched: staging changes no built file.

use std::path::Path;
use std::process::Command;

/// The package's build inputs, for the dirty check and the rerun triggers.
const BUILT_FROM: [&str; 4] = ["src", "build.rs", "Cargo.toml", "Cargo.lock"];

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8(out.stdout).ok()?.trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=VESICA_SOURCE_REVISION");
    for path in BUILT_FROM {
        println!("cargo:rerun-if-changed={path}");
    }
    if let Ok(v) = std::env::var("VESICA_SOURCE_REVISION") {
        println!("cargo:rustc-env=VESICA_SOURCE_REVISION={v}");
        return;
    }
    // The files whose change means another revision; in a worktree they live in the
    // common git directory or the worktree's own.
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]).filter(|b| !b.is_empty()) {
        watched.push(branch);
    }
    for name in &watched {
        if let Some(p) = git(&["rev-parse", "--path-format=absolute", "--git-path", name]) {
            if Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    let revision = git(&["describe", "--always", "--tags"])
        .filter(|r| !r.is_empty())
        .map(|r| {
            // Tracked changes and untracked files under the build inputs; `status` with
            // --no-optional-locks reads the index without rewriting it.
            let mut args = vec!["status", "--porcelain", "--"];
            args.extend(BUILT_FROM);
            match git(&args) {
                Some(changes) if changes.is_empty() => r,
                _ => format!("{r}-dirty"),
            }
        })
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=VESICA_SOURCE_REVISION={revision}");
}
