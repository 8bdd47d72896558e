//! The checkpoint is the run's own file. `output.checkpoint` is resolved relative to the
//! output's directory (an absolute path stays as it is; see
//! [`crate::format::checkpoint::path_for`]), the same way by `run` and by `resume` from any
//! working directory. Before anything is written, the path must not be the output, its
//! lock or XDMF description, the scene, one of its bases or the `[initial]` file; it
//! must not be a directory or any existing file other than a vesica checkpoint, and its
//! directory must exist.

use std::path::{Path, PathBuf};

use crate::error::InputError;
use crate::scene::LoadedScene;

/// What tells two names of one file apart from two files, for a path that may not exist
/// yet: its directory made canonical, then its file name (a link is followed when the
/// path itself exists).
fn identity(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = dir.map_or_else(|| std::fs::canonicalize("."), std::fs::canonicalize);
    match (dir, p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// A name beside `output`: `OUT.h5` + `suffix`.
fn beside(output: &Path, suffix: &str) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The output of a run of `loaded` must not be one of its inputs (the scene, a base, the
/// `[initial]` file), with or without `--force`: a mistyped `-o` never replaces them.
pub(super) fn check_output_path(loaded: &LoadedScene, output: &Path) -> Result<(), InputError> {
    let me = identity(output);
    let mut inputs: Vec<(PathBuf, String)> = vec![(loaded.path.clone(), "the scene file".into())];
    for b in &loaded.bases {
        inputs.push((b.clone(), format!("the base scene {}", b.display())));
    }
    if let Some(i) = &loaded.scene.initial {
        inputs.push((
            PathBuf::from(&i.from),
            format!("the initial configuration's file ({})", i.from),
        ));
    }
    match inputs.iter().find(|(p, _)| identity(p) == me) {
        Some((_, what)) => Err(InputError(format!(
            "{}: the output is {what}, an input of the run; name another output with -o \
             (--force never replaces an input)",
            output.display()
        ))),
        None => Ok(()),
    }
}

/// Checks the checkpoint path `cp` of a run of `loaded` to `output` (see the module
/// comment); Err names the scene file and `output.checkpoint` (or the default path).
pub(super) fn check_checkpoint_path(
    loaded: &LoadedScene,
    output: &Path,
    cp: &Path,
) -> Result<(), InputError> {
    let chosen = loaded.scene.output.checkpoint.as_deref();
    let fail = |m: String| match chosen {
        Some(c) => InputError::at(
            &loaded.path,
            "output.checkpoint",
            format!(
                "{:?} (resolved against the output's directory: {}) {m}",
                crate::scene::message::clip(c),
                cp.display()
            ),
        ),
        None => InputError(format!("{}: the checkpoint {m}", cp.display())),
    };
    let me = identity(cp);
    let mut taken: Vec<(PathBuf, String)> = vec![
        (output.to_path_buf(), "is the output file itself".into()),
        (beside(output, ".lock"), "is the output's lock file".into()),
        (
            crate::format::xdmf::xdmf_path(output),
            "is the output's XDMF description".into(),
        ),
        (loaded.path.clone(), "is the scene file".into()),
    ];
    for b in &loaded.bases {
        taken.push((b.clone(), format!("is the base scene {}", b.display())));
    }
    if let Some(i) = &loaded.scene.initial {
        taken.push((
            PathBuf::from(&i.from),
            format!("is the initial configuration's file ({})", i.from),
        ));
    }
    if let Some((_, why)) = taken.iter().find(|(p, _)| identity(p) == me) {
        return Err(fail(why.clone()));
    }
    if let Some(dir) = cp.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(fail(format!(
                "is in {}, which is not a directory",
                dir.display()
            )));
        }
    }
    match std::fs::symlink_metadata(cp) {
        Err(_) => Ok(()),
        Ok(m) if m.is_dir() => Err(fail("is a directory".into())),
        Ok(m) if !m.is_file() => Err(fail(
            "exists and is not a regular file (a link, device or FIFO)".into(),
        )),
        Ok(_) => {
            // An old checkpoint (of this output, say) may be replaced; any other file not.
            if is_checkpoint(cp) {
                Ok(())
            } else {
                Err(fail(
                    "exists and is not a vesica checkpoint; remove it or name another path".into(),
                ))
            }
        }
    }
}

/// Whether the file starts like a vesica checkpoint (either format version).
fn is_checkpoint(p: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 64];
    let Ok(mut f) = std::fs::File::open(p) else {
        return false;
    };
    let mut got = 0;
    while got < head.len() {
        match f.read(&mut head[got..]) {
            Ok(0) | Err(_) => break,
            Ok(k) => got += k,
        }
    }
    let text = String::from_utf8_lossy(&head[..got]);
    text.starts_with(&format!(
        "{{\"format\":\"{}\"",
        crate::format::checkpoint::FORMAT
    ))
}
