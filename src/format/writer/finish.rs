//! The finish of a run: one stage for `vesica run`, `vesica resume`, `resume --extend`
//! and every `vesica sweep` point, that turns the running file into the complete one as
//! a whole or not at all.
//!
//! HDF5 rewrites its metadata (heaps, B-trees, the superblock) in place when objects are
//! added, so a kill while /final or the H5MD view is written into the run's own file can
//! leave every group unreadable. The finish therefore never writes into the run's file:
//!
//! 1. the running file, flushed and closed by the writer (status "running"), is copied
//!    to `OUT.h5.finishing` (a reflink where the file system has them);
//! 2. the copy gets the final records ([`write_final_records`]), the H5MD view, the
//!    provenance's end and status "complete", and is closed;
//! 3. `OUT.xdmf` is written (atomically) for the copy's layout under the name `OUT.h5`;
//! 4. the copy is synced and renamed over `OUT.h5`: the one instant the run becomes
//!    complete;
//! 5. only then the driver removes the checkpoint (unless `--extend` may continue it).
//!
//! A kill before step 4 leaves `OUT.h5` as it was, running, with the checkpoint of the
//! end of sampling beside it: `vesica resume` redoes the quench and the finish (and
//! removes the stale copy, [`remove_stale`]), bitwise the same. A kill after step 4 and
//! before step 5 leaves a complete file and a checkpoint that `vesica resume` removes.
//! A full disk or any failure before step 4 removes the copy and leaves the same state
//! as a kill.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::format::writer::{write_final_records, Final, FinalLayout};
use crate::format::Status;
use crate::os::atomic::TempFile;
use crate::os::fault::{describe_h5, describe_io, human_bytes, kill_point};
use crate::os::h5::attr;

/// The copy the finish writes: `OUT.h5.finishing`. Only the holder of the output's lock
/// writes it; one left by a killed process is the next holder's to remove.
pub fn staging_path(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".finishing");
    PathBuf::from(s)
}

/// Removes what a kill left half-made: the finish's copy, the XDMF's temporary, and a
/// new output's staging file.
/// Call with the output's lock held.
pub fn remove_stale(output: &Path) {
    let _ = std::fs::remove_file(staging_path(output));
    let _ = std::fs::remove_file(crate::format::writer::creating_path(output));
    let xdmf = crate::format::xdmf::xdmf_path(output);
    let _ = std::fs::remove_file(crate::os::atomic::fixed_temp_beside(&xdmf));
}

/// Room for HDF5's own growth of the copy beyond the records' estimate.
const SLACK: u64 = 1 << 20;

/// The finish (module doc), steps 1 to 4. `last_checkpoint` (path, sweep) is named in
/// errors: after an Err the output and that checkpoint are as before the call.
pub fn finish(
    output: &Path,
    layout: &FinalLayout,
    f: &Final,
    last_checkpoint: Option<&(PathBuf, u64)>,
) -> Result<(), String> {
    let tail = match last_checkpoint {
        Some((p, done)) => format!(
            "; the last good checkpoint is {} (sweep {done})",
            p.display()
        ),
        None => "; no checkpoint was written".to_string(),
    };
    let fail = |m: String| format!("{m}{tail}");
    kill_point("finish:start");
    remove_stale(output);
    let size = std::fs::metadata(output)
        .map_err(|e| fail(format!("{}: {}", output.display(), describe_io(&e))))?
        .len();
    let need = size + layout.final_bytes(f) + SLACK;
    if let Some(free) = crate::os::fault::free_bytes(output) {
        if free < need {
            return Err(fail(format!(
                "{}: disk full: writing the final records needs {}, {} free",
                output.display(),
                human_bytes(need),
                human_bytes(free)
            )));
        }
    }
    let staged = TempFile::at(staging_path(output));
    let copy = staged.path().to_path_buf();
    std::fs::copy(output, &copy).map_err(|e| {
        fail(format!(
            "{}: copying the run for its final records: {}",
            copy.display(),
            describe_io(&e)
        ))
    })?;
    kill_point("finish:copied");
    let h5 = |what: &str, e: hdf5::Error| {
        fail(format!(
            "{}: writing {what} failed: {}",
            output.display(),
            describe_h5(&e, &copy)
        ))
    };
    {
        let file = hdf5::File::open_rw(&copy).map_err(|e| h5("the final records", e))?;
        write_final_records(&file, layout, f).map_err(|e| h5("the final records", e))?;
        kill_point("finish:records");
        crate::format::h5md::add_h5md_view(&file, None).map_err(|e| h5("the H5MD view", e))?;
        kill_point("finish:h5md");
        let status = || -> hdf5::Result<()> {
            attr(&file, "wall_seconds", f.wall_seconds)?;
            attr(&file, "threads", f.threads as i64)?;
            crate::os::provenance::end(&file, Status::Complete.as_str())?;
            Status::Complete.write(&file)?;
            file.flush()
        };
        status().map_err(|e| h5("the final status", e))?;
        file.close().map_err(|e| h5("the file's close", e))?;
    }
    kill_point("finish:closed");
    let xdmf = crate::format::xdmf::xdmf_path(output);
    let text = crate::format::xdmf::describe(&copy, output, &xdmf).map_err(|e| fail(e.0))?;
    crate::os::atomic::write_atomically_fixed(&xdmf, |w| w.write_all(text.as_bytes())).map_err(
        |e| {
            fail(format!(
                "{}: cannot write: {}",
                xdmf.display(),
                describe_io(&e)
            ))
        },
    )?;
    kill_point("finish:xdmf");
    staged.persist(output).map_err(|e| {
        fail(format!(
            "{}: replacing it with its complete copy {}: {}",
            output.display(),
            copy.display(),
            describe_io(&e)
        ))
    })?;
    kill_point("finish:renamed");
    Ok(())
}

/// Groups of a complete file that its extension writes again (the final records, the
/// analysis of the old final shape, the H5MD view over the old frames).
const REWRITTEN: [&str; 10] = [
    "final",
    "exchange",
    "quench",
    "best",
    "population",
    "analysis",
    "h5md",
    "particles",
    "observables",
    "connectivity",
];

/// The finish undone for `vesica resume --extend`: the complete file at `output` becomes
/// a running one of `new_scene` (its `scene` attribute, status running, the groups the
/// extension writes again removed), edited in a copy renamed over it, like the finish,
/// so that a kill while HDF5 rewrites its metadata never damages the complete run. Err
/// says which step failed and why.
pub fn unfinish(output: &Path, new_scene: &str) -> Result<(), (&'static str, String)> {
    let staged = TempFile::at(staging_path(output));
    std::fs::copy(output, staged.path()).map_err(|e| ("copying the output", e.to_string()))?;
    let f =
        hdf5::File::open_rw(staged.path()).map_err(|e| ("reopening the output", e.to_string()))?;
    let edit = || -> hdf5::Result<()> {
        for g in REWRITTEN {
            if f.link_exists(g) {
                f.unlink(g)?;
            }
        }
        crate::os::h5::attr_str(&f, "scene", new_scene)?;
        Status::Running.write(&f)?;
        f.flush()
    };
    edit().map_err(|e| ("preparing the output", e.to_string()))?;
    f.close()
        .map_err(|e| ("closing the output", e.to_string()))?;
    kill_point("extend:edited");
    staged
        .persist(output)
        .map_err(|e| ("replacing the output with its edited copy", e.to_string()))
}
