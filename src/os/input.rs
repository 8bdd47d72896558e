//! Reading a user's input file (a scene, a base, a sweep file) with a size bound: a
//! device (`/dev/zero`), a FIFO or a huge file named by mistake is refused at once,
//! instead of growing memory without bound or waiting for ever.

use std::io::Read;
use std::path::Path;

/// The largest scene or sweep file read: far beyond any real one (a few kB).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// The text of the regular file `path`, at most `MAX_INPUT_BYTES`. Err is one phrase
/// for a message that names the file: "not a regular file (a device, FIFO or
/// directory)", "larger than 16 MB", or the I/O error.
pub fn read_text(path: &Path) -> Result<String, String> {
    // stat, not open: opening a FIFO for reading would wait for a writer.
    let m = std::fs::metadata(path).map_err(|e| super::fault::describe_io(&e))?;
    if m.is_dir() {
        return Err("is a directory".into());
    }
    if !m.is_file() {
        return Err("not a regular file (a device or a FIFO?)".into());
    }
    let too_big = || {
        format!(
            "larger than {} (not a scene?)",
            super::fault::human_bytes(MAX_INPUT_BYTES)
        )
    };
    if m.len() > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    let f = std::fs::File::open(path).map_err(|e| super::fault::describe_io(&e))?;
    let mut bytes = Vec::new();
    f.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| super::fault::describe_io(&e))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(too_big());
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_fifos_and_directories_are_refused_at_once() {
        assert!(read_text(Path::new("/dev/zero"))
            .unwrap_err()
            .contains("not a regular file"));
        assert_eq!(read_text(Path::new("/")).unwrap_err(), "is a directory");
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(read_text(&fifo).unwrap_err().contains("not a regular file"));
        let big = d.path().join("big.toml");
        std::fs::File::create(&big)
            .unwrap()
            .set_len(MAX_INPUT_BYTES + 1)
            .unwrap();
        assert!(read_text(&big).unwrap_err().starts_with("larger than"));
        let ok = d.path().join("s.toml");
        std::fs::write(&ok, "seed = 1\n").unwrap();
        assert_eq!(read_text(&ok).unwrap(), "seed = 1\n");
    }
}
