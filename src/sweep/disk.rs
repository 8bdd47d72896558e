//! What is on disk for a point, and what to do with it: skip a complete output made by
//! the same scene, resume an interrupted one from its checkpoint, run afresh otherwise;
//! never remove a file another process is writing.

use std::path::Path;

use crate::error::{InputError, RunError};
use crate::format::checkpoint;
use crate::format::reader::Found;
use crate::format::Status;
use crate::scene::Scene;

/// What is on disk for a point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum OnDisk {
    Missing,
    /// Opened: its status, and whether its stored scene is the point's.
    File {
        status: Status,
        same_scene: bool,
    },
    Unreadable,
    /// Locked by another process writing it (a running task of the same sweep?).
    Busy,
}

/// What to do with a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Plan {
    Fresh,
    Resume,
    Skip,
}

/// Why a point cannot be planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Refusal {
    /// Another process has the output open for writing.
    Busy,
    /// Made by another scene (complete or not), and no `--force`.
    OtherScene,
    /// Not a vesica file (another program's, or damaged), and no `--force`.
    Foreign,
}

/// Two scenes are the same when their fully resolved TOML is: unlike `==` on the
/// values, NaN equals NaN here (a NaN that validation let through must not turn every
/// complete point into "made by another scene").
pub(super) fn same_scene(a: &Scene, b: &Scene) -> bool {
    a == b || a.to_toml() == b.to_toml()
}

pub(super) fn inspect(path: &Path, scene: &Scene) -> OnDisk {
    if !path.exists() {
        return OnDisk::Missing;
    }
    match crate::format::reader::probe(path) {
        Found::Busy => OnDisk::Busy,
        Found::Unreadable => OnDisk::Unreadable,
        Found::Run { status, scene: s } => OnDisk::File {
            status,
            same_scene: s.is_some_and(|s| same_scene(&s, scene)),
        },
    }
}

/// The plan for a point whose output is `on_disk`. `has_checkpoint`: the output's
/// checkpoint exists. A file this sweep did not make (another scene's, complete or not,
/// or no vesica file at all: another program's, or damaged) is refused without `force`
/// and run again with it; nothing else changes: a complete output of the same scene is
/// still skipped and an interrupted one resumed.
pub(super) fn decide(on_disk: &OnDisk, has_checkpoint: bool, force: bool) -> Result<Plan, Refusal> {
    match on_disk {
        // Even --force never removes a file another process is writing.
        OnDisk::Busy => Err(Refusal::Busy),
        OnDisk::Missing => Ok(Plan::Fresh),
        OnDisk::Unreadable if force => Ok(Plan::Fresh),
        OnDisk::Unreadable => Err(Refusal::Foreign),
        OnDisk::File {
            same_scene: false, ..
        } if force => Ok(Plan::Fresh),
        OnDisk::File {
            same_scene: false, ..
        } => Err(Refusal::OtherScene),
        OnDisk::File {
            status: Status::Complete,
            ..
        } => Ok(Plan::Skip),
        OnDisk::File { .. } => Ok(if has_checkpoint {
            Plan::Resume
        } else {
            Plan::Fresh
        }),
    }
}

/// The plan for point `index` (output `output`), or the input error that refuses it.
pub(super) fn plan_point(
    file: &Path,
    label: &str,
    index: usize,
    output: &Path,
    scene: &Scene,
    force: bool,
) -> Result<Plan, InputError> {
    let on_disk = inspect(output, scene);
    let has_checkpoint = checkpoint::path_for(output, None).exists();
    decide(&on_disk, has_checkpoint, force).map_err(|r| match r {
        Refusal::Busy => InputError(format!(
            "{}: point {index} ({label}): {} is open for writing in another process \
             (a task of this sweep still running?): wait for it or stop it",
            file.display(),
            output.display()
        )),
        Refusal::OtherScene => InputError(format!(
            "{}: point {index} ({label}): {} was made by another scene (was the sweep or \
             its base scene changed?); use --force to re-run such points, or another \
             output directory",
            file.display(),
            output.display()
        )),
        Refusal::Foreign => InputError(format!(
            "{}: point {index} ({label}): {} is not a readable vesica file (another \
             program's, or damaged by a kill); nothing was touched: use another output \
             directory, or --force to replace it",
            file.display(),
            output.display()
        )),
    })
}

/// The summary's status of a point: the file's `status` attribute, or `missing`,
/// `unreadable`, `busy`, `other-scene` (complete, but made by another scene).
pub(super) fn status_word(on_disk: OnDisk) -> String {
    match on_disk {
        OnDisk::Missing => "missing".into(),
        OnDisk::Unreadable => "unreadable".into(),
        OnDisk::Busy => "busy".into(),
        OnDisk::File {
            status: Status::Complete,
            same_scene: false,
        } => "other-scene".into(),
        OnDisk::File { status, .. } => status.as_str().into(),
    }
}

/// Takes the sweep directory for this call: exclusively for a whole sweep, shared for a
/// task of a job array (tasks run side by side; a whole sweep excludes them and any
/// other sweep). An OS lock (flock) on the directory itself: released when the
/// returned handle is dropped or the process dies, whatever HDF5's own locking does.
/// A filesystem without locks is used unlocked.
pub(super) fn lock_dir(dir: &Path, exclusive: bool) -> Result<Option<std::fs::File>, InputError> {
    let d = std::fs::File::open(dir)
        .map_err(|e| InputError(format!("{}: cannot open the directory: {e}", dir.display())))?;
    let r = if exclusive {
        d.try_lock()
    } else {
        d.try_lock_shared()
    };
    match r {
        Ok(()) => Ok(Some(d)),
        Err(std::fs::TryLockError::WouldBlock) => Err(InputError(format!(
            "{}: another `vesica sweep` is using this directory ({}): wait for it or stop it",
            dir.display(),
            if exclusive {
                "a whole sweep needs it alone"
            } else {
                "a whole sweep holds it; tasks of a job array may share it"
            }
        ))),
        Err(std::fs::TryLockError::Error(_)) => Ok(None),
    }
}

/// `dir/summary.csv` and `dir/summary.h5` must be this sweep's own (the CSV's header
/// line is this sweep's; the HDF5 file a vesica sweep summary) unless `force`: a sweep
/// never replaces another program's or another sweep's summary unasked.
pub(super) fn check_summaries(
    file: &Path,
    dir: &Path,
    header: &str,
    force: bool,
) -> Result<(), InputError> {
    if force {
        return Ok(());
    }
    let refuse = |p: &Path, why: &str| {
        InputError(format!(
            "{}: {} {why}; nothing was touched: use another output directory, or --force \
             to replace it",
            file.display(),
            p.display()
        ))
    };
    let csv = dir.join("summary.csv");
    if csv.exists() {
        let text = crate::os::input::read_text(&csv).unwrap_or_default();
        if text.lines().next() != Some(header) {
            return Err(refuse(
                &csv,
                "is not this sweep's summary (its header differs)",
            ));
        }
    }
    let h5 = dir.join("summary.h5");
    if h5.exists() && !super::summary::is_summary(&h5) {
        return Err(refuse(&h5, "is not a vesica sweep summary"));
    }
    Ok(())
}

/// Removes a stale output and its checkpoint before a fresh run.
pub(super) fn remove_stale(output: &Path) -> Result<(), RunError> {
    for p in [output.to_path_buf(), checkpoint::path_for(output, None)] {
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| {
                RunError::Failed(format!("{}: cannot remove stale file: {e}", p.display()))
            })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(status: &str, same_scene: bool) -> OnDisk {
        OnDisk::File {
            status: Status::parse(status).unwrap(),
            same_scene,
        }
    }

    #[test]
    fn force_reruns_only_complete_points_of_another_scene() {
        for force in [false, true] {
            assert_eq!(
                decide(&file("complete", true), false, force),
                Ok(Plan::Skip)
            );
            assert_eq!(
                decide(&file("interrupted", true), true, force),
                Ok(Plan::Resume)
            );
            assert_eq!(
                decide(&file("running", true), false, force),
                Ok(Plan::Fresh)
            );
            assert_eq!(decide(&OnDisk::Missing, false, force), Ok(Plan::Fresh));
            assert_eq!(decide(&OnDisk::Busy, false, force), Err(Refusal::Busy));
        }
        // Files the sweep did not make: refused unless --force.
        assert_eq!(
            decide(&file("interrupted", false), true, false),
            Err(Refusal::OtherScene)
        );
        assert_eq!(
            decide(&file("interrupted", false), true, true),
            Ok(Plan::Fresh)
        );
        assert_eq!(
            decide(&OnDisk::Unreadable, true, false),
            Err(Refusal::Foreign)
        );
        assert_eq!(decide(&OnDisk::Unreadable, true, true), Ok(Plan::Fresh));
        assert_eq!(
            decide(&file("complete", false), false, false),
            Err(Refusal::OtherScene)
        );
        assert_eq!(
            decide(&file("complete", false), false, true),
            Ok(Plan::Fresh)
        );
    }

    #[test]
    fn a_nan_scene_is_its_own_scene() {
        let text = "[mesh]\np = 2\nq = 1\n[material]\neps = 2.0\nkappa = 1.0\n";
        let mut a = crate::scene::parse(Path::new("a.toml"), text, &[])
            .unwrap()
            .scene;
        a.energy.theta_c_deg = f64::NAN;
        let b = a.clone();
        assert!(a != b, "== says NaN differs");
        assert!(same_scene(&a, &b));
        let mut c = a.clone();
        c.material.eps = Some(3.0);
        assert!(!same_scene(&a, &c));
    }

    #[test]
    fn status_words() {
        assert_eq!(status_word(file("complete", false)), "other-scene");
        assert_eq!(status_word(file("complete", true)), "complete");
        assert_eq!(status_word(file("interrupted", false)), "interrupted");
        assert_eq!(status_word(OnDisk::Busy), "busy");
    }
}
