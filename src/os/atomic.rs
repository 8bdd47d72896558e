//! The one way vesica replaces a file: write a temporary file in the same directory,
//! flush it to disk (fsync), rename it over the target, fsync the directory. A reader
//! sees the old file or the new one, never a part; after a crash or a full disk the
//! target is the old file or the new one, and the temporary file is removed by a
//! [`Drop`] guard whenever the write fails (a SIGKILL can still leave one behind: its
//! name, [`temp_beside`], says whose it was).
//!
//! [`write_atomically`] for files written through `std::fs::File`; [`TempFile`] (with
//! [`TempFile::persist`]) or [`replace_with`] for files a library must create by path
//! (HDF5); [`Staged`] for several files that appear together or not at all;
//! [`write_atomically_fixed`] for a file that only the holder of its output's lock
//! writes (the checkpoint), through the one known temporary name [`fixed_temp_beside`],
//! so that the next holder can remove what a killed writer left.

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary name beside `path`: `PATH.tmp-<pid>-<n>`, `n` counting within the
/// process, so that concurrent writers (threads, or the tasks of a job array finishing
/// together) never share one.
pub fn temp_beside(path: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut s: OsString = path.as_os_str().to_owned();
    s.push(format!(".tmp-{}-{n}", std::process::id()));
    PathBuf::from(s)
}

/// The one temporary name of a file with a single writer: `PATH.tmp`. Only the holder
/// of the output's lock may write through it ([`write_atomically_fixed`]); a temporary
/// left there by a killed writer is the next holder's to remove or overwrite.
pub fn fixed_temp_beside(path: &Path) -> PathBuf {
    let mut s: OsString = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// A temporary file that is removed when dropped, unless [`TempFile::persist`] moved
/// it onto its target.
#[derive(Debug)]
pub struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl TempFile {
    /// A guard for a new temporary name beside `target` (nothing is created yet).
    pub fn beside(target: &Path) -> TempFile {
        TempFile {
            path: temp_beside(target),
            armed: true,
        }
    }

    /// A guard for the temporary `path` (nothing is created yet): a name of the caller's,
    /// in the target's directory.
    pub fn at(path: PathBuf) -> TempFile {
        TempFile { path, armed: true }
    }

    /// A guard for the fixed temporary name of `target` ([`fixed_temp_beside`]).
    pub fn fixed_beside(target: &Path) -> TempFile {
        TempFile {
            path: fixed_temp_beside(target),
            armed: true,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// fsync the temporary file, rename it to `target`, fsync the directory.
    pub fn persist(mut self, target: &Path) -> io::Result<()> {
        replace_with(&self.path, target)?;
        self.armed = false;
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// fsync a directory, so that a rename in it survives a crash. Filesystems that cannot
/// sync a directory (EINVAL) are left as they are.
fn sync_dir(dir: &Path) -> io::Result<()> {
    match File::open(dir).and_then(|d| d.sync_all()) {
        Err(e) if e.kind() == io::ErrorKind::InvalidInput => Ok(()),
        r => r,
    }
}

/// Replaces `path` by the finished file `temp` (same directory): fsync `temp`, rename,
/// fsync the directory. On failure `temp` is left for the caller (see [`TempFile`]).
pub fn replace_with(temp: &Path, path: &Path) -> io::Result<()> {
    File::open(temp)?.sync_all()?;
    std::fs::rename(temp, path)?;
    sync_dir(parent_dir(path))
}

/// Writes `path` atomically: `f` writes a new temporary file beside it, which is then
/// flushed, synced and renamed over `path`. If `f` or any step fails, `path` is as it
/// was and the temporary file is gone.
pub fn write_atomically(
    path: &Path,
    f: impl FnOnce(&mut File) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = TempFile::beside(path);
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(tmp.path())?;
    write_then_persist(tmp, file, path, f)
}

/// [`write_atomically`] through the fixed temporary name `PATH.tmp` (truncated if a
/// killed writer left one), for a file that only the holder of its output's lock
/// writes: the checkpoint. If `f` or any step fails, `path` is as it was and `PATH.tmp`
/// is gone.
pub fn write_atomically_fixed(
    path: &Path,
    f: impl FnOnce(&mut File) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = TempFile::fixed_beside(path);
    let file = File::create(tmp.path())?;
    write_then_persist(tmp, file, path, f)
}

fn write_then_persist(
    tmp: TempFile,
    mut file: File,
    path: &Path,
    f: impl FnOnce(&mut File) -> io::Result<()>,
) -> io::Result<()> {
    f(&mut file)?;
    file.sync_all()?;
    drop(file);
    tmp.persist(path)
}

/// Several files replaced as one (a trajectory export): each is written to a temporary
/// beside its target and synced by [`Staged::add`]; [`Staged::commit`] renames them all
/// into place, in order, once every one is complete. Dropped before the commit (an error
/// on the way), it removes every temporary: no target is touched.
#[derive(Debug, Default)]
pub struct Staged {
    files: Vec<(TempFile, PathBuf)>,
}

impl Staged {
    pub fn new() -> Staged {
        Staged::default()
    }

    /// Writes `target`'s new content (through a buffer) to a new synced temporary file.
    pub fn add(
        &mut self,
        target: &Path,
        f: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> io::Result<()> {
        let tmp = TempFile::beside(target);
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(tmp.path())?;
        let mut w = BufWriter::with_capacity(1 << 16, file);
        f(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        self.files.push((tmp, target.to_path_buf()));
        Ok(())
    }

    /// Renames every file into place, in order, and returns the targets. On an error
    /// the files renamed so far stay, the others' temporaries are removed.
    pub fn commit(self) -> io::Result<Vec<PathBuf>> {
        let mut written = Vec::with_capacity(self.files.len());
        for (tmp, target) in self.files {
            tmp.persist(&target)?;
            written.push(target);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces_leaving_only_the_target() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.csv");
        write_atomically(&p, |f| f.write_all(b"one\n")).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"one\n");
        write_atomically(&p, |f| f.write_all(b"two\n")).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two\n");
        assert_eq!(names(d.path()), ["a.csv"]);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_removes_the_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.csv");
        std::fs::write(&p, b"old").unwrap();
        let e = write_atomically(&p, |f| {
            f.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(d.path()), ["a.csv"]);
        // A directory in the way: the rename fails, nothing is left behind.
        let dir = d.path().join("sub");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("x"), b"x").unwrap();
        assert!(write_atomically(&dir, |f| f.write_all(b"new")).is_err());
        assert_eq!(names(d.path()), ["a.csv", "sub"]);
        assert_eq!(names(&dir), ["x"]);
    }

    #[test]
    fn the_fixed_temporary_replaces_a_stale_one_and_never_stays() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("run.h5.checkpoint");
        assert_eq!(
            fixed_temp_beside(&p),
            d.path().join("run.h5.checkpoint.tmp")
        );
        // What a killed writer left, longer than the new content: truncated, renamed.
        std::fs::write(fixed_temp_beside(&p), b"stale and long").unwrap();
        write_atomically_fixed(&p, |f| f.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(names(d.path()), ["run.h5.checkpoint"]);
        let e = write_atomically_fixed(&p, |f| {
            f.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(names(d.path()), ["run.h5.checkpoint"]);
    }

    #[test]
    fn staged_files_appear_together_or_not_at_all() {
        let d = tempfile::tempdir().unwrap();
        let (a, b) = (d.path().join("f_0.vtp"), d.path().join("f.pvd"));
        std::fs::write(&a, b"old").unwrap();
        // A failure after one file was staged: the old target stays, no temporary is left.
        let mut s = Staged::new();
        s.add(&a, |w| w.write_all(b"frame")).unwrap();
        assert!(s.add(&b, |_| Err(io::Error::other("disk full"))).is_err());
        drop(s);
        assert_eq!(names(d.path()), ["f_0.vtp"]);
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        let mut s = Staged::new();
        s.add(&a, |w| w.write_all(b"frame")).unwrap();
        s.add(&b, |w| w.write_all(b"collection")).unwrap();
        assert_eq!(
            names(d.path()).len(),
            3,
            "the targets are untouched until the commit"
        );
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        assert_eq!(s.commit().unwrap(), vec![a.clone(), b.clone()]);
        assert_eq!(names(d.path()), ["f.pvd", "f_0.vtp"]);
        assert_eq!(std::fs::read(&a).unwrap(), b"frame");
        assert_eq!(std::fs::read(&b).unwrap(), b"collection");
    }

    #[test]
    fn temporary_names_are_unique_and_beside_the_target() {
        let p = Path::new("/some/dir/summary.h5");
        let a = temp_beside(p);
        let b = temp_beside(p);
        assert_ne!(a, b);
        assert_eq!(a.parent(), p.parent());
        assert!(a
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("summary.h5.tmp-"));
        // A bare name stays in the current directory.
        assert_eq!(temp_beside(Path::new("x")).parent(), Some(Path::new("")));
    }

    #[test]
    fn a_temp_file_guard_persists_or_cleans_up() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.h5");
        {
            let t = TempFile::beside(&p);
            std::fs::write(t.path(), b"abandoned").unwrap();
        }
        assert!(names(d.path()).is_empty(), "dropped: removed");
        let t = TempFile::beside(&p);
        std::fs::write(t.path(), b"kept").unwrap();
        t.persist(&p).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"kept");
        assert_eq!(names(d.path()), ["s.h5"]);
        // A missing temporary file: an error, the target untouched.
        let t = TempFile::beside(&p);
        assert!(t.persist(&p).is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"kept");
    }
}
