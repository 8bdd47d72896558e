//! `vesica resume`: continue a run from the checkpoint beside its output, bitwise as if
//! it had never stopped; with `--extend SWEEPS`, continue a finished run at constant
//! temperature for more sweeps, appending to /samples and /frames.
//!
//! Extending keeps the result of run(n) + extend(m) bitwise that of run(n + m) when n is
//! a multiple of `output.sample_every`: the checkpoint a complete run keeps is the end of
//! its sampling, before the quench, so the quench of run(n) does not enter the extension.
//! Otherwise the sample that run(n) took at its last sweep (off the sample grid) stays in
//! /samples, and its energy re-synchronisation changes the later drift values.

use std::path::{Path, PathBuf};

use super::{drive, Counters, Progress, RunOptions, RunSummary};
use crate::error::{InputError, RunError};
use crate::format::checkpoint::{self, Checkpoint};
use crate::format::writer::Writer;
use crate::scene::{Ladder, SamplerKind};
use crate::spec::{check_memory, extendable, RunSpec};

/// What `vesica resume` was asked.
#[derive(Debug, Clone, Copy)]
pub struct ResumeOptions {
    pub progress: Progress,
    /// `--max-hours`.
    pub max_hours: Option<f64>,
    /// `--extend SWEEPS`: this many sweeps beyond the run's `sampler.sweeps`.
    pub extend: Option<u64>,
    /// Keep the end-of-sampling checkpoint of the complete run (see [`RunOptions`]).
    pub keep_final_checkpoint: bool,
}

/// The checkpoint beside a complete run that nothing will continue: left by a kill
/// between the finish and the checkpoint's removal. With `keep_extendable`, the one
/// `vesica run` keeps for `--extend` (a scene at constant temperature) is not one.
pub fn leftover_checkpoint(output: &Path, keep_extendable: bool) -> Option<PathBuf> {
    let f = crate::format::reader::VesicaFile::open(output).ok()?;
    if f.status != crate::format::Status::Complete {
        return None;
    }
    let loaded = f.loaded_scene().ok()?;
    let cp = checkpoint::path_for(output, loaded.scene.output.checkpoint.as_deref());
    if !cp.exists() || (keep_extendable && extendable(&loaded.scene).is_ok()) {
        return None;
    }
    Some(cp)
}

/// What a kill left beside a complete run: a checkpoint nothing continues
/// ([`leftover_checkpoint`]) and a lock file no process holds.
pub fn leftovers(output: &Path, keep_extendable: bool) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = leftover_checkpoint(output, keep_extendable)
        .into_iter()
        .collect();
    let lock = crate::os::lock::lock_path(output);
    let complete = crate::format::reader::VesicaFile::open(output)
        .is_ok_and(|f| f.status == crate::format::Status::Complete);
    if complete && lock.exists() && crate::os::lock::holder(output).is_none() {
        v.push(lock);
    }
    v
}

/// Removes a complete run's [`leftovers`] under the output's lock (the lock file goes
/// with the lock): what `vesica resume` does to a complete run, and a sweep to a point it
/// skips. The files removed.
pub fn tidy_complete(output: &Path, keep_extendable: bool) -> Result<Vec<PathBuf>, RunError> {
    let found = leftovers(output, keep_extendable);
    let _lock = crate::os::lock::OutputLock::acquire(output)?;
    crate::format::writer::finish::remove_stale(output);
    if let Some(cp) = leftover_checkpoint(output, keep_extendable) {
        std::fs::remove_file(&cp)
            .map_err(|e| RunError::Failed(format!("{}: cannot remove: {e}", cp.display())))?;
        checkpoint::remove_stale_tmp(&cp);
    }
    Ok(found)
}

/// Continues an interrupted run from the checkpoint beside its output file.
pub fn resume(output: &Path, progress: Progress) -> Result<RunSummary, RunError> {
    resume_with(
        output,
        &ResumeOptions {
            progress,
            max_hours: None,
            extend: None,
            keep_final_checkpoint: false,
        },
    )
}

/// `vesica resume` with its options: see [`ResumeOptions`].
pub fn resume_with(output: &Path, o: &ResumeOptions) -> Result<RunSummary, RunError> {
    let _lock = crate::os::lock::OutputLock::acquire(output)?;
    // A finish killed half-way left its copy: the output itself is still the running file.
    crate::format::writer::finish::remove_stale(output);
    // A SWMR run killed hard keeps HDF5's "open for writing" mark: cleared here, as
    // `h5clear -s` would (the lock says no writer is alive).
    crate::format::swmr::clear_mark(output).map_err(|e| {
        RunError::Failed(format!(
            "{}: clearing the SWMR mark of a killed run: {}",
            output.display(),
            crate::os::fault::describe_io(&e)
        ))
    })?;
    // Read what the file says, and close it before the writer reopens it for appending.
    let (status, scene_text, loaded, stored_rows) = {
        let f = crate::format::reader::VesicaFile::open(output)?;
        let loaded = f.loaded_scene()?;
        let rows = crate::os::h5::stored_rows(&f.file)
            .map_err(|e| InputError(format!("{}: /samples or /frames: {e}", output.display())))?;
        (f.status, f.scene_text, loaded, rows)
    };
    let bad = |m: String| RunError::from(InputError(format!("{}: {m}", output.display())));
    let complete = status == crate::format::Status::Complete;
    if complete && o.extend.is_none() {
        return Err(bad(
            "the run is already complete; nothing to resume (`--extend SWEEPS` continues \
             a run at constant temperature)"
                .into(),
        ));
    }
    let old = &loaded.scene;
    let cp_path = checkpoint::path_for(output, old.output.checkpoint.as_deref());
    let mut scene = old.clone();
    if let Some(m) = o.extend {
        extendable(old).map_err(|why| bad(format!("--extend: cannot extend this run: {why}")))?;
        // TOML integers (the stored scene) are i64: a total beyond is out of range too.
        scene.sampler.sweeps = old
            .sampler
            .sweeps
            .checked_add(m)
            .filter(|&t| t <= i64::MAX as u64)
            .ok_or_else(|| {
                bad(format!(
                    "--extend {m}: out of range: the run's {} sweeps plus {m} must be at \
                     most {} sweeps",
                    old.sampler.sweeps,
                    i64::MAX
                ))
            })?;
        scene.validate(&loaded.path)?;
        if complete && !cp_path.exists() {
            return Err(bad(format!(
                "--extend: no checkpoint to continue from ({} does not exist: it is \
                 removed when a run cannot be extended, by a sweep, or by hand)",
                cp_path.display()
            )));
        }
    }
    let scene = &scene;
    let new_text = scene.to_toml();
    checkpoint::remove_stale_tmp(&cp_path);
    let cp = checkpoint::read(&cp_path)?;
    // An extension killed between rewriting the checkpoint and the file holds the new
    // scene in the checkpoint: the same extension, asked again.
    let cp_scene = if o.extend.is_some() && cp.scene == new_text {
        &new_text
    } else {
        &scene_text
    };
    let spec = RunSpec::resolve(&loaded.path, scene, output)?;
    let n = spec.mesh.n_vertices();
    let plan = &spec.plan;
    let slots = spec.slots();
    check_memory(&loaded.path, scene, n)?;
    let counts: Vec<usize> = spec.types.iter().map(|t| t.count).collect();
    let fixed_ladder = (scene.sampler.kind == SamplerKind::Tempering
        && scene.sampler.ladder != Ladder::Adaptive)
        .then(|| plan.initial_ladder());
    cp.verify(&checkpoint::Expected {
        checkpoint: &cp_path,
        scene: cp_scene,
        slots,
        n_vertices: n,
        type_counts: &counts,
        sweeps: old.sampler.sweeps,
        stored_samples: stored_rows.0,
        stored_frames: stored_rows.1,
        every: Some((scene.output.sample_every, scene.output.frame_every)),
        ladder: fixed_ladder,
        hmc: spec.chains.hmc,
    })?;
    if complete && cp.done != old.sampler.sweeps {
        return Err(bad(format!(
            "--extend: {} holds sweep {}, not the end of the run ({} sweeps)",
            cp_path.display(),
            cp.done,
            old.sampler.sweeps
        )));
    }
    check_extras(&cp, &cp_path, slots, n, counts.len())?;
    if o.extend.is_some() {
        start_extension(output, &cp_path, &cp, &new_text)?;
    }
    let opts = RunOptions {
        output: output.to_path_buf(),
        force: false,
        progress: o.progress,
        max_hours: o.max_hours,
        keep_final_checkpoint: o.keep_final_checkpoint,
    };
    let Checkpoint {
        chains,
        engine,
        done,
        last_stats,
        max_drift,
        samples_written,
        frames_written,
        extra_samples,
        wall_seconds,
        population,
        best,
        ..
    } = cp;
    let ensemble = super::ensemble::build(
        &spec,
        super::Start::Resume {
            chains,
            engine: Box::new(engine),
            population: population.map(Box::new),
        },
    );
    let info = spec.run_info(ensemble.term_names());
    let writer = Writer::append(
        output,
        &info,
        samples_written as usize,
        frames_written as usize,
        spec.recording.swmr,
    )
    .map_err(|e| {
        InputError(format!(
            "{}: cannot reopen output to resume: {e}",
            output.display()
        ))
    })?;
    let counters = Counters {
        done,
        last_stats,
        max_drift,
        samples: samples_written,
        frames: frames_written,
        extra_samples,
        wall_before: wall_seconds,
        best,
    };
    drive(&spec, &opts, &info, ensemble, writer, counters)
}

/// Turns a run's file and checkpoint into those of its extension, the checkpoint first
/// (sealed with the new scene), then the file: its `scene` attribute, status "running",
/// and the groups the extension writes again removed (in a copy renamed over it). A kill
/// between the two leaves a file that the same `--extend` continues; a kill after, one
/// that `vesica resume` does.
fn start_extension(
    output: &Path,
    cp_path: &Path,
    cp: &Checkpoint,
    new_scene: &str,
) -> Result<(), RunError> {
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        RunError::Failed(format!("{}: --extend: {what}: {e}", output.display()))
    };
    if cp.scene != new_scene {
        let mut sealed = cp.clone();
        sealed.scene = new_scene.to_string();
        checkpoint::write_atomic(cp_path, &sealed)
            .map_err(|e| fail(&format!("rewriting {}", cp_path.display()), &e))?;
    }
    crate::format::writer::finish::unfinish(output, new_scene).map_err(|(what, e)| fail(what, &e))
}

/// The parts of a checkpoint that `Checkpoint::verify` does not know: the population's
/// state and the best configuration.
fn check_extras(
    cp: &Checkpoint,
    path: &Path,
    slots: usize,
    n: usize,
    n_types: usize,
) -> Result<(), InputError> {
    let bad = |m: String| {
        InputError(format!(
            "{}: the checkpoint does not fit the run: {m}",
            path.display()
        ))
    };
    if let Some(p) = &cp.population {
        if p.log_weights.len() != slots || p.ancestors.len() != slots {
            return Err(bad(format!(
                "population has {} weights and {} ancestors for {slots} replicas",
                p.log_weights.len(),
                p.ancestors.len()
            )));
        }
        if p.ancestors.iter().any(|&a| a >= slots) {
            return Err(bad(
                "population.ancestors names a replica beyond the run".into()
            ));
        }
    }
    if let Some(b) = &cp.best {
        if b.x.len() != n || b.types.len() != n || b.slot >= slots || b.replica >= slots {
            return Err(bad("best does not fit the mesh or the slots".into()));
        }
        if b.types.iter().any(|&t| t as usize >= n_types)
            || b.x.iter().flatten().any(|v| !v.is_finite())
        {
            return Err(bad("best holds a bad type or a non-finite position".into()));
        }
    }
    Ok(())
}
