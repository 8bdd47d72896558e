//! One owner per output: an exclusive OS lock on a lock file beside it (`OUT.h5.lock`),
//! holding the owner's PID, host and start time.
//!
//! The lock is an open-file-description lock (`F_OFD_SETLK`, Linux; `flock` elsewhere)
//! on `OUT.h5.lock`, never on the HDF5 file itself, so it is independent of HDF5's own
//! locking and of `HDF5_USE_FILE_LOCKING`. The OS releases it when the holder dies,
//! however it dies (SIGKILL included); a lock file left behind by a dead holder is
//! simply taken over by the next acquirer, which rewrites its contents.
//!
//! The lock file is removed when the lock is released normally (drop). This cannot give
//! two holders: an acquirer that locked a file which was unlinked meanwhile notices that
//! the path no longer names the file it locked (device and inode compared after locking)
//! and starts again on the new file.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

use crate::error::InputError;

/// Who holds an output, as recorded in its lock file (fields missing if the file could
/// not be read, e.g. in the instant between the holder's locking and writing it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    pub pid: Option<u32>,
    pub host: Option<String>,
    /// UTC, ISO 8601 (`2026-12-15T02:55:04Z`).
    pub since: Option<String>,
}

impl std::fmt::Display for Holder {
    /// `process 1234 on host node7 since 2026-12-15T02:55:04Z`
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.pid {
            Some(p) => write!(f, "process {p}")?,
            None => write!(f, "another process")?,
        }
        if let Some(h) = &self.host {
            write!(f, " on host {h}")?;
        }
        if let Some(t) = &self.since {
            write!(f, " since {t}")?;
        }
        Ok(())
    }
}

/// An exclusive lock on an output; released (and its lock file removed) on drop, and
/// by the OS if the process dies.
#[derive(Debug)]
pub struct OutputLock {
    file: Option<File>,
    path: PathBuf,
}

/// `OUT.h5` -> `OUT.h5.lock`.
pub fn lock_path(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".lock");
    PathBuf::from(s)
}

/// The one-line refusal: `OUT.h5 is being written by process P on host H since T`.
pub fn busy_message(output: &Path, h: &Holder) -> String {
    format!("{} is being written by {h}", output.display())
}

impl OutputLock {
    /// Takes the exclusive lock on `output`, or says who holds it (exit 2):
    /// "OUT.h5 is being written by process P on host H since T". Never waits.
    pub fn acquire(output: &Path) -> Result<OutputLock, InputError> {
        let path = lock_path(output);
        let fail = |e: std::io::Error| {
            InputError(format!(
                "{}: cannot take the output's lock: {}",
                path.display(),
                super::fault::describe_io(&e)
            ))
        };
        // A few rounds only if the lock file keeps being replaced under us.
        for _ in 0..100 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o644)
                .custom_flags(libc::O_NOFOLLOW)
                .open(&path)
                .map_err(|e| {
                    if e.raw_os_error() == Some(libc::ELOOP) {
                        InputError(format!(
                            "{}: the lock file is a symbolic link; remove it",
                            path.display()
                        ))
                    } else {
                        fail(e)
                    }
                })?;
            if !file.metadata().map_err(fail)?.is_file() {
                return Err(InputError(format!(
                    "{}: the lock file is not a regular file; remove it",
                    path.display()
                )));
            }
            match try_lock(&file) {
                Ok(true) => {}
                Ok(false) => {
                    let h = read_holder(&file);
                    return Err(InputError(busy_message(output, &h)));
                }
                Err(e) => return Err(fail(e)),
            }
            // Locked: is it still the file the path names (not unlinked by a holder
            // that released it between our open and our lock)?
            let ours = file.metadata().map_err(fail)?;
            match std::fs::symlink_metadata(&path) {
                Ok(m) if m.dev() == ours.dev() && m.ino() == ours.ino() => {}
                _ => continue,
            }
            let mut file = file;
            let record = format!(
                "pid={}\nhost={}\nsince={}\n",
                std::process::id(),
                hostname(),
                utc_now()
            );
            file.set_len(0).map_err(fail)?;
            file.seek(SeekFrom::Start(0)).map_err(fail)?;
            file.write_all(record.as_bytes()).map_err(fail)?;
            return Ok(OutputLock {
                file: Some(file),
                path,
            });
        }
        Err(InputError(format!(
            "{}: the lock file keeps being replaced; is another program removing it?",
            path.display()
        )))
    }

    /// The lock file (`OUT.h5.lock`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Releases the lock and removes the lock file (the same as dropping it).
    pub fn release(mut self) {
        self.release_now();
    }

    fn release_now(&mut self) {
        if let Some(f) = self.file.take() {
            // Unlink while still holding the lock: an acquirer that opened the old file
            // sees that it was unlinked and starts again on a new one.
            let _ = std::fs::remove_file(&self.path);
            drop(f);
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        self.release_now();
    }
}

/// Who holds `output`, if anyone: for readers (`analyze`, `energy`, `export`, `info`),
/// which should refuse or warn with [`busy_message`]. Takes no lock itself.
pub fn holder(output: &Path) -> Option<Holder> {
    let file = File::open(lock_path(output)).ok()?;
    if is_locked(&file).unwrap_or(false) {
        Some(read_holder(&file))
    } else {
        None
    }
}

/// For readers: Err with the one-line busy message if a writer holds `output`.
pub fn refuse_if_held(output: &Path) -> Result<(), InputError> {
    match holder(output) {
        Some(h) => Err(InputError(busy_message(output, &h))),
        None => Ok(()),
    }
}

fn read_holder(file: &File) -> Holder {
    let mut h = Holder {
        pid: None,
        host: None,
        since: None,
    };
    // The holder writes its record right after locking: give it a moment.
    for attempt in 0..20 {
        let mut text = String::new();
        let mut f = file;
        if f.seek(SeekFrom::Start(0)).is_ok() && f.take(4096).read_to_string(&mut text).is_ok() {
            for line in text.lines() {
                match line.split_once('=') {
                    Some(("pid", v)) => h.pid = v.trim().parse().ok(),
                    Some(("host", v)) => h.host = Some(v.trim().to_string()),
                    Some(("since", v)) => h.since = Some(v.trim().to_string()),
                    _ => {}
                }
            }
            if h.pid.is_some() && text.ends_with('\n') {
                return h;
            }
        }
        if attempt < 19 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
    h
}

#[cfg(target_os = "linux")]
fn ofd_lock(file: &File, cmd: libc::c_int) -> std::io::Result<libc::flock> {
    // SAFETY: a zeroed flock is a valid value; fcntl reads and writes only it.
    let mut fl: libc::flock = unsafe { std::mem::zeroed() };
    fl.l_type = libc::F_WRLCK as libc::c_short;
    fl.l_whence = libc::SEEK_SET as libc::c_short;
    fl.l_start = 0;
    fl.l_len = 0; // the whole file
    fl.l_pid = 0; // required for OFD locks
                  // SAFETY: fd is open for the lifetime of `file`.
    let rc = unsafe { libc::fcntl(file.as_raw_fd(), cmd, &mut fl) };
    if rc == -1 {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(fl)
    }
}

/// Ok(true): locked; Ok(false): someone else holds it.
#[cfg(target_os = "linux")]
fn try_lock(file: &File) -> std::io::Result<bool> {
    match ofd_lock(file, libc::F_OFD_SETLK) {
        Ok(_) => Ok(true),
        Err(e) if matches!(e.raw_os_error(), Some(libc::EAGAIN) | Some(libc::EACCES)) => Ok(false),
        Err(e) => Err(e),
    }
}

/// Tests for a holder without taking any lock (so it never disturbs an acquirer).
#[cfg(target_os = "linux")]
fn is_locked(file: &File) -> std::io::Result<bool> {
    let fl = ofd_lock(file, libc::F_OFD_GETLK)?;
    Ok(fl.l_type != libc::F_UNLCK as libc::c_short)
}

#[cfg(not(target_os = "linux"))]
fn try_lock(file: &File) -> std::io::Result<bool> {
    // SAFETY: fd is open for the lifetime of `file`.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(false)
    } else {
        Err(e)
    }
}

/// flock has no test: probe with a shared lock (an acquirer racing the probe may be
/// refused once; Linux uses OFD locks and has no such race).
#[cfg(not(target_os = "linux"))]
fn is_locked(file: &File) -> std::io::Result<bool> {
    // SAFETY: fd is open for the lifetime of `file`.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) } == 0 {
        unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_UN) };
        return Ok(false);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(true)
    } else {
        Err(e)
    }
}

/// This machine's name (`?` if it has none).
pub fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is writable for its length.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "?".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let s = String::from_utf8_lossy(&buf[..end]).trim().to_string();
    if s.is_empty() {
        "?".into()
    } else {
        s
    }
}

/// The current time, UTC, as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    utc_string(secs)
}

/// Seconds since 1970 as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian calendar).
pub fn utc_string(secs: i64) -> String {
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc_string(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_string(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_string(1_781_492_104), "2026-06-15T02:55:04Z");
        assert_eq!(utc_string(4_107_542_399), "2100-02-28T23:59:59Z");
    }

    #[test]
    fn second_acquirer_in_process_is_refused_then_takes_over() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.h5");
        let a = OutputLock::acquire(&out).unwrap();
        let text = std::fs::read_to_string(lock_path(&out)).unwrap();
        assert!(
            text.starts_with(&format!("pid={}\n", std::process::id())),
            "{text}"
        );
        let e = OutputLock::acquire(&out).unwrap_err().0;
        let want = format!(
            "{} is being written by process {} on host {} since ",
            out.display(),
            std::process::id(),
            hostname()
        );
        assert!(e.starts_with(&want), "{e}");
        assert!(!e.contains('\n'));
        let h = holder(&out).unwrap();
        assert_eq!(h.pid, Some(std::process::id()));
        assert!(refuse_if_held(&out).is_err());
        drop(a);
        assert!(!lock_path(&out).exists(), "released lock file removed");
        assert_eq!(holder(&out), None);
        assert!(refuse_if_held(&out).is_ok());
        let b = OutputLock::acquire(&out).unwrap();
        assert!(OutputLock::acquire(&out).is_err());
        b.release();
        // A stale lock file (a dead holder's record, no lock) is taken over.
        std::fs::write(lock_path(&out), "pid=1\nhost=elsewhere\nsince=x\n").unwrap();
        assert_eq!(holder(&out), None);
        let c = OutputLock::acquire(&out).unwrap();
        assert_eq!(holder(&out).unwrap().pid, Some(std::process::id()));
        drop(c);
    }

    #[test]
    fn a_symlink_or_directory_as_lock_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.h5");
        let target = dir.path().join("precious");
        std::fs::write(&target, "keep").unwrap();
        std::os::unix::fs::symlink(&target, lock_path(&out)).unwrap();
        let e = OutputLock::acquire(&out).unwrap_err().0;
        assert!(e.contains("symbolic link"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        std::fs::remove_file(lock_path(&out)).unwrap();
        std::fs::create_dir(lock_path(&out)).unwrap();
        let e = OutputLock::acquire(&out).unwrap_err().0;
        assert!(e.contains("o.h5.lock"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn racing_acquirers_never_both_hold() {
        // Threads acquire and release in a loop; a shared counter of current holders
        // must never exceed one (the unlink-on-release protocol).
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Arc;
        let dir = tempfile::tempdir().unwrap();
        let out = Arc::new(dir.path().join("o.h5"));
        let inside = Arc::new(AtomicUsize::new(0));
        let max = Arc::new(AtomicUsize::new(0));
        let got = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let (out, inside, max, got) =
                    (out.clone(), inside.clone(), max.clone(), got.clone());
                std::thread::spawn(move || {
                    for _ in 0..300 {
                        if let Ok(l) = OutputLock::acquire(&out) {
                            let now = inside.fetch_add(1, Ordering::SeqCst) + 1;
                            max.fetch_max(now, Ordering::SeqCst);
                            got.fetch_add(1, Ordering::SeqCst);
                            std::thread::yield_now();
                            inside.fetch_sub(1, Ordering::SeqCst);
                            drop(l);
                        }
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(max.load(Ordering::SeqCst), 1);
        assert!(got.load(Ordering::SeqCst) > 0);
    }
}
