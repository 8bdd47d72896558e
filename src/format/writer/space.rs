//! The disk under the output: space reserved ahead of the file's end (so a full disk
//! is found before a write that could leave the file half-updated), and the freezing of
//! HDF5's descriptor after a failed write.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::records::RunInfo;
use crate::os::fault::{self, describe_io, human_bytes};

/// Disk HDF5 may use for a flush beyond the rows themselves (B-tree nodes, object
/// header continuations, the superblock), and for one record's metadata.
pub(super) const FLUSH_SLACK: u64 = 256 * 1024;
pub(super) const RECORD_SLACK: u64 = 16 * 1024;

/// Disk reserved ahead of the output's end for what HDF5 has still to write.
pub(super) struct Space {
    /// The output, opened read-write for fallocate and fstat only (never written).
    fd: File,
    path: PathBuf,
    /// The end of the reservation.
    reserved_to: u64,
    /// How much to reserve at a time.
    window: u64,
    /// The most disk that the records since the last flush can still take.
    pending: u64,
}

impl Space {
    pub(super) fn open(path: &Path, window: u64) -> Result<Space, String> {
        let fd = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| format!("{}: cannot open: {}", path.display(), describe_io(&e)))?;
        Ok(Space {
            fd,
            path: path.to_path_buf(),
            reserved_to: 0,
            window,
            pending: 0,
        })
    }

    /// Makes sure `more` bytes (and all still pending) can be written and flushed; Err
    /// (disk full, one line) before anything is written otherwise.
    /// The name messages give the file (the output, for its staging copy).
    pub(super) fn named(mut self, path: &Path) -> Space {
        self.path = path.to_path_buf();
        self
    }

    pub(super) fn ensure(&mut self, more: u64, what: &str) -> Result<(), String> {
        let size = self
            .fd
            .metadata()
            .map_err(|e| format!("{}: {}", self.path.display(), describe_io(&e)))?
            .len();
        let need = self.pending + more + FLUSH_SLACK;
        if self.reserved_to < size + need {
            let full = |e: &std::io::Error| {
                let free = fault::free_bytes(&self.path).unwrap_or(0);
                if e.raw_os_error() == Some(libc::ENOSPC) || e.raw_os_error() == Some(libc::EDQUOT)
                {
                    format!(
                        "{}: disk full: {what} needs {}, {} free",
                        self.path.display(),
                        human_bytes(need),
                        human_bytes(free)
                    )
                } else {
                    format!(
                        "{}: cannot reserve disk space: {}",
                        self.path.display(),
                        describe_io(e)
                    )
                }
            };
            let len = need.max(self.window);
            match fault::reserve(&self.fd, &self.path, size, len) {
                Ok(_) => self.reserved_to = size + len,
                Err(_) if len > need => {
                    // Not a whole window: enough for this record will do.
                    fault::reserve(&self.fd, &self.path, size, need).map_err(|e| full(&e))?;
                    self.reserved_to = size + need;
                }
                Err(e) => return Err(full(&e)),
            }
        }
        self.pending += more;
        Ok(())
    }

    pub(super) fn flushed(&mut self) {
        self.pending = 0;
    }

    /// Gives back what is reserved past the end (after the HDF5 file is closed).
    pub(super) fn release(&self) {
        let size = self.fd.metadata().map(|m| m.len()).unwrap_or(0);
        fault::unreserve(
            &self.fd,
            self.reserved_to.saturating_sub(size).max(self.window),
        );
    }
}

/// The most disk one frame and one round of samples can take, twice, and a margin:
/// what the writer keeps reserved ahead of the file's end.
pub fn default_reserve(info: &RunInfo) -> u64 {
    let (r, n) = (info.slots as u64, info.mesh.n_vertices() as u64);
    let frame = r * n * 25 + r * n * 25 / 64 + 4096;
    let series = info.terms.len() as u64 + 1 + 5;
    let samples = 64 * (series * r * 8 + 8);
    2 * (frame + samples) + (1 << 20)
}

/// Header attributes and /mesh, with a margin.
pub(super) fn header_bytes(info: &RunInfo) -> u64 {
    let m = &info.mesh;
    let n = m.n_vertices() as u64;
    (m.triangles.len() as u64) * 12
        + (m.edges.len() as u64) * 8
        + n * 24
        + n * 4
        + info.scene_toml.len() as u64 * 2
        + 64 * 1024
}

/// See `FileState::freeze` (layout.rs): HDF5's descriptor is replaced by one of an
/// anonymous in-memory file, so that whatever HDF5 still writes (its caches, flushed on
/// close) lands there and the close succeeds, leaving the library's state clean and the
/// real file untouched. The real file's descriptor (and HDF5's lock on it) is closed.
pub(super) fn freeze_fd(file: &hdf5::File) {
    let id = file.id();
    let mut handle: *mut std::ffi::c_void = std::ptr::null_mut();
    // SAFETY: a valid file id; HDF5 writes a pointer to the sec2 driver's int fd.
    let rc = hdf5::sync::sync(|| unsafe {
        hdf5_sys::h5f::H5Fget_vfd_handle(id, hdf5_sys::h5p::H5P_DEFAULT, &mut handle)
    });
    if rc < 0 || handle.is_null() {
        return;
    }
    // SAFETY: the sec2 (default) driver's handle is a pointer to its int descriptor.
    let fd = unsafe { *(handle as *const libc::c_int) };
    let sink = sink_fd();
    if sink >= 0 {
        // SAFETY: both descriptors are open; dup2 replaces fd atomically.
        unsafe {
            libc::dup2(sink, fd);
            libc::close(sink);
        }
    }
}

#[cfg(target_os = "linux")]
fn sink_fd() -> libc::c_int {
    // SAFETY: a NUL-terminated name; returns a new descriptor or -1.
    unsafe { libc::memfd_create(c"vesica-frozen".as_ptr(), libc::MFD_CLOEXEC) }
}

#[cfg(not(target_os = "linux"))]
fn sink_fd() -> libc::c_int {
    use std::os::fd::IntoRawFd;
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open("/dev/null")
        .map_or(-1, |f| f.into_raw_fd())
}
