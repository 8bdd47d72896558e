//! `Tmpfs`: a small file system of its own for a full-disk test, filled on demand.
//!
//! ```ignore
//! let Some(fs) = Tmpfs::mount(8 << 20) else { return }; // skipped, said, without root
//! fs.fill(0);   // the disk is full
//! fs.unfill();  // space freed
//! ```

use std::path::Path;

/// A tiny tmpfs, unmounted on drop; None (and a message) where mounting is impossible.
pub struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    pub fn mount(bytes: u64) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().unwrap();
        let ok = super::command("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("SKIPPED: cannot mount a tmpfs here (needs root); full-disk case not run");
            return None;
        }
        Some(Tmpfs { dir })
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Fills the file system until at most `leave` bytes are free.
    pub fn fill(&self, leave: u64) {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.path().join("filler"))
            .unwrap();
        let block = vec![0xa5u8; 4096];
        loop {
            let free = vesica::os::fault::free_bytes(self.path()).unwrap();
            if free <= leave {
                break;
            }
            let n = (free - leave).min(block.len() as u64) as usize;
            if f.write_all(&block[..n]).is_err() {
                break;
            }
        }
        let _ = f.flush();
    }

    pub fn unfill(&self) {
        std::fs::remove_file(self.path().join("filler")).unwrap();
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = super::command("umount")
            .arg(self.dir.path())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = super::command("umount")
                .arg("-l")
                .arg(self.dir.path())
                .status();
        }
    }
}
