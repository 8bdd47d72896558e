//! Naming I/O failures in one line (disk full, permission, a directory in the way, ...),
//! free space, and reserving disk space ahead of writes so that a full disk is found
//! before a write that could leave a file half-updated.

use std::fs::File;
use std::io;
use std::path::Path;

/// The cause of an errno, as a user reads it.
pub fn cause(errno: i32) -> Option<&'static str> {
    Some(match errno {
        libc::ENOSPC => "disk full",
        libc::EDQUOT => "disk quota exceeded",
        libc::EACCES | libc::EPERM => "permission denied",
        libc::EISDIR => "a directory is in the way",
        libc::ENOTDIR => "a path component is not a directory",
        libc::ENOENT => "no such file or directory",
        libc::EROFS => "read-only file system",
        libc::EIO => "input/output error",
        libc::EFBIG => "file too large",
        libc::ETXTBSY => "file busy",
        _ => return None,
    })
}

/// One line for an I/O error: `disk full (No space left on device)`.
pub fn describe_io(e: &io::Error) -> String {
    let text = one_line(&e.to_string());
    match e.raw_os_error().and_then(cause) {
        Some(c) => {
            // "No space left on device (os error 28)" -> "No space left on device".
            let short = text.split(" (os error").next().unwrap_or(&text).to_string();
            format!("{c} ({short})")
        }
        None => text,
    }
}

/// One line for an HDF5 error. HDF5 puts the errno of a failed system call into its
/// message (`errno = 28, error message = 'No space left on device'`); without one, a
/// file system with no free space left is named as full.
pub fn describe_h5(e: &hdf5::Error, dir: &Path) -> String {
    let text = one_line(&e.to_string());
    let errno = text.find("errno = ").and_then(|i| {
        text[i + 8..]
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|d| d.parse::<i32>().ok())
    });
    let c = errno.and_then(cause).or_else(|| {
        free_bytes(dir)
            .is_some_and(|f| f < 64 * 1024)
            .then_some("disk full")
    });
    let short = short_h5(&text);
    match c {
        Some(c) => format!("{c} ({short})"),
        None => short,
    }
}

/// HDF5 messages carry time stamps and file descriptors: keep the function and its
/// complaint, at most ~200 characters.
fn short_h5(text: &str) -> String {
    let cut = text.find(" time = ").map_or(text, |i| &text[..i]);
    let cut = cut.trim_end_matches([':', ',', ' ']);
    let mut s: String = cut.chars().take(200).collect();
    if s.len() < cut.len() {
        s.push_str("...");
    }
    s
}

/// Newlines and tabs folded into spaces.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Bytes available to an unprivileged writer on the file system holding `path` (its
/// nearest existing ancestor when `path` does not exist yet).
pub fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let mut probe = path;
    while !probe.exists() {
        probe = match probe.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
    }
    let c = std::ffi::CString::new(probe.as_os_str().as_bytes()).ok()?;
    // SAFETY: a zeroed statvfs is valid; statvfs writes only into it.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

/// `1.5 MB`, `320 kB`: sizes in messages.
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.0} kB", b / 1e3)
    } else {
        format!("{b:.0} B")
    }
}

/// What a reservation found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reserved {
    /// The blocks are allocated: writes into them cannot fail for lack of space.
    Yes,
    /// The file system cannot reserve (no fallocate); the free space was checked instead.
    Checked,
}

/// Reserves `len` bytes of disk past `from` for `file` without changing its size
/// (fallocate with FALLOC_FL_KEEP_SIZE), so that HDF5's next writes there cannot run out
/// of space halfway. Where the file system cannot reserve, checks the free space
/// instead. Err(ENOSPC) if the space is not there: nothing was written.
pub fn reserve(file: &File, path: &Path, from: u64, len: u64) -> io::Result<Reserved> {
    if len == 0 {
        return Ok(Reserved::Yes);
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        loop {
            // SAFETY: fd open for the lifetime of `file`.
            let rc = unsafe {
                libc::fallocate(
                    file.as_raw_fd(),
                    libc::FALLOC_FL_KEEP_SIZE,
                    from as libc::off_t,
                    len as libc::off_t,
                )
            };
            if rc == 0 {
                return Ok(Reserved::Yes);
            }
            let e = io::Error::last_os_error();
            match e.raw_os_error() {
                Some(libc::EINTR) => continue,
                Some(libc::EOPNOTSUPP) | Some(libc::ENOSYS) => break,
                _ => return Err(e),
            }
        }
    }
    let _ = (file, from);
    match free_bytes(path) {
        Some(f) if f < len => Err(io::Error::from_raw_os_error(libc::ENOSPC)),
        _ => Ok(Reserved::Checked),
    }
}

/// Gives back blocks reserved past the end of `file`: a hole punched beyond its size
/// (tmpfs, XFS) and a truncation to its own size (ext4 keeps blocks past the end until
/// a truncation; the contents are unchanged). Call only when nothing else writes it.
pub fn unreserve(file: &File, len: u64) {
    let Ok(m) = file.metadata() else { return };
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: fd open for the lifetime of `file`.
        unsafe {
            libc::fallocate(
                file.as_raw_fd(),
                libc::FALLOC_FL_KEEP_SIZE | libc::FALLOC_FL_PUNCH_HOLE,
                m.len() as libc::off_t,
                len.max(1) as libc::off_t,
            )
        };
    }
    let _ = len;
    let _ = file.set_len(m.len());
}

/// The environment variable of [`kill_point`]: `NAME`, `NAME#K`, optionally `@TERM`,
/// `@INT` or `@USR1` for that signal instead of SIGKILL.
pub const KILL_AT: &str = "VESICA_KILL_AT";

/// A deterministic fault-injection point for the kill-anywhere tests: when
/// `VESICA_KILL_AT` is `name` (the first hit) or `name#K` (the K-th hit, from 1), the
/// process sends itself SIGKILL here, as a user's `kill -9` at exactly this instant
/// would. Where timing is too fine to hit an instant with a timer (between two writes of
/// the finish), this hits it every time. With `@TERM` (`@INT`, `@USR1`) the process
/// sends itself that signal instead and waits 200 ms for its handler to run, as a
/// user's `kill -TERM` at that instant would. Unset (always, outside tests) it costs one
/// load of a cell.
pub fn kill_point(name: &str) {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::OnceLock;
    static SPEC: OnceLock<Option<(String, u64, libc::c_int)>> = OnceLock::new();
    static HITS: AtomicU64 = AtomicU64::new(0);
    let spec = SPEC.get_or_init(|| {
        let v = std::env::var(KILL_AT).ok()?;
        let (v, sig) = match v.split_once('@') {
            Some((v, "TERM")) => (v.to_string(), libc::SIGTERM),
            Some((v, "INT")) => (v.to_string(), libc::SIGINT),
            Some((v, "USR1")) => (v.to_string(), libc::SIGUSR1),
            _ => (v, libc::SIGKILL),
        };
        Some(match v.split_once('#') {
            Some((n, k)) => (n.to_string(), k.parse().unwrap_or(1), sig),
            None => (v, 1, sig),
        })
    });
    if let Some((want, k, sig)) = spec {
        if want == name && HITS.fetch_add(1, Ordering::SeqCst) + 1 == *k {
            // SAFETY: signalling this process.
            unsafe {
                libc::kill(libc::getpid(), *sig);
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes_are_named() {
        let e = io::Error::from_raw_os_error(libc::ENOSPC);
        assert_eq!(describe_io(&e), "disk full (No space left on device)");
        let e = io::Error::from_raw_os_error(libc::EISDIR);
        assert_eq!(
            describe_io(&e),
            "a directory is in the way (Is a directory)"
        );
        let e = io::Error::from_raw_os_error(libc::EACCES);
        assert!(describe_io(&e).starts_with("permission denied"));
        let e = hdf5::Error::from(
            "H5Fflush(): unable to flush: file write failed: time = Tue Dec 15, \
             filename = 'x.h5', file descriptor = 3, errno = 28, error message = 'No space'",
        );
        let d = describe_h5(&e, Path::new("."));
        assert!(
            d.starts_with("disk full (H5Fflush(): unable to flush"),
            "{d}"
        );
        assert!(!d.contains("descriptor"), "{d}");
        assert_eq!(human_bytes(1_500_000), "1.5 MB");
        assert!(free_bytes(Path::new("/nonexistent-dir/x.h5")).is_some());
    }
}
