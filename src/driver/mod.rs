//! Scene to HDF5 file. A run is a few stages: its start (fresh, or from a checkpoint),
//! a loop over blocks of sweeps that ends at each periodic event (sample, frame,
//! checkpoint, exchange) and hands records to the writer thread, then the quench and the
//! final records. Compiled once: the chains are behind [`Ensemble`], called once per
//! block.
//!
//! Between blocks the run obeys [`control`]: SIGINT/SIGTERM and `--max-hours` checkpoint
//! and stop, SIGUSR1 checkpoints and goes on. The end of sampling is checkpointed before
//! the quench, so a stop during the quench loses nothing and `vesica resume` redoes it
//! exactly; a complete run at constant temperature keeps that checkpoint for
//! `vesica resume --extend` ([`resume`]).

mod blocks;
pub mod control;
pub mod ensemble;
mod paths;
pub mod progress;
mod quench;
pub use quench::describe_quench;
mod replica;
pub mod resume;
pub mod triggers;

use std::path::{Path, PathBuf};

use crate::error::InputError;
pub use crate::error::RunError;
use crate::format::best::Best;
use crate::format::checkpoint::{self};
use crate::format::writer::{Sample, Writer};
use crate::mc::MoveStats;
use crate::minimize::QuenchReport;
use crate::model::Energies;
use crate::scene::LoadedScene;
pub use crate::spec::extendable;
use crate::spec::{check_memory, RunSpec};
use blocks::drive;
use control::Halt;
pub use control::{request_checkpoint, request_stop};
pub use ensemble::{Ensemble, SlotReading, Start};
pub use progress::{log_line, Progress};
pub use resume::{
    leftover_checkpoint, leftovers, resume, resume_with, tidy_complete, ResumeOptions,
};

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub output: PathBuf,
    pub force: bool,
    /// Progress bar on a terminal, plain log lines otherwise, or nothing.
    pub progress: Progress,
    /// `--max-hours`: checkpoint and stop (exit 3) before this process has run this long.
    pub max_hours: Option<f64>,
    /// Keep the checkpoint of the end of sampling once the run is complete, when
    /// `vesica resume --extend` can continue it (`vesica run` and `resume`; not the
    /// sweep's points).
    pub keep_final_checkpoint: bool,
}

impl RunOptions {
    /// Options of a run to `output` with no time limit, keeping no final checkpoint.
    pub fn new(output: PathBuf, force: bool, progress: Progress) -> RunOptions {
        RunOptions {
            output,
            force,
            progress,
            max_hours: None,
            keep_final_checkpoint: false,
        }
    }
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub output: PathBuf,
    pub n_vertices: usize,
    /// Names of the energy terms present.
    pub terms: Vec<&'static str>,
    pub sweeps: u64,
    pub final_energies: Vec<Energies>,
    pub final_temperatures: Vec<f64>,
    pub acceptance: Vec<f64>,
    pub exchange_acceptance: Vec<f64>,
    pub round_trips: u64,
    pub max_drift: f64,
    pub quench: Option<Vec<QuenchReport>>,
    /// The lowest total energy of the target slots: final (quenched) or best seen.
    pub best_total: Option<f64>,
    pub wall_seconds: f64,
    pub moves_per_second: f64,
    /// The checkpoint kept for `vesica resume --extend`, if any.
    pub kept_checkpoint: Option<PathBuf>,
}

/// The counters of a run that a checkpoint carries over.
#[derive(Debug, Clone)]
struct Counters {
    /// Sweeps completed.
    done: u64,
    /// Move counters at the last sample, per replica.
    last_stats: Vec<MoveStats>,
    max_drift: f64,
    samples: u64,
    frames: u64,
    /// Samples taken at the end of sampling off the `sample_every` grid.
    extra_samples: u64,
    /// Wall-clock seconds spent before this process took over.
    wall_before: f64,
    /// The lowest-energy configuration the target slots have shown at a sample.
    best: Option<Best>,
}

/// Runs a scene to its output file.
pub fn run(loaded: &LoadedScene, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    // Before anything is written: the checkpoint must be the run's own file, and the
    // run must fit in memory.
    let cp_path = checkpoint::path_for(&opts.output, scene.output.checkpoint.as_deref());
    paths::check_output_path(loaded, &opts.output)?;
    paths::check_checkpoint_path(loaded, &opts.output, &cp_path)?;
    let n = crate::spec::vertex_count(scene.mesh.p, scene.mesh.q);
    check_memory(&loaded.path, scene, n as usize)?;
    // One owner per output: held until the run returns (released by the OS if killed).
    let _lock = crate::os::lock::OutputLock::acquire(&opts.output)?;
    crate::os::fault::kill_point("run:locked");
    if opts.output.exists() && !opts.force {
        return Err(InputError(format!(
            "{}: output exists; use --force to overwrite it",
            opts.output.display()
        ))
        .into());
    }
    let spec = RunSpec::resolve(&loaded.path, scene, &opts.output)?;
    let initial = spec.load_initial()?;
    let ensemble = ensemble::build(
        &spec,
        Start::Fresh {
            ladder: spec.plan.initial_ladder().to_vec(),
            initial: initial.as_ref(),
        },
    );
    let info = spec.run_info(ensemble.term_names());
    if opts.force && opts.output.exists() {
        // --force replaces a regular file, never a directory, device, FIFO or link.
        let regular = std::fs::symlink_metadata(&opts.output).is_ok_and(|m| m.is_file());
        if !regular {
            return Err(InputError(format!(
                "{}: not a regular file; --force replaces only a regular file",
                opts.output.display()
            ))
            .into());
        }
        std::fs::remove_file(&opts.output).map_err(|e| {
            RunError::Failed(format!("{}: cannot remove: {e}", opts.output.display()))
        })?;
    }
    crate::format::writer::finish::remove_stale(&opts.output);
    let writer = Writer::create(&opts.output, &info, spec.recording.swmr).map_err(|e| {
        InputError(format!(
            "{}: cannot create output: {e}",
            opts.output.display()
        ))
    })?;
    let r = spec.slots();
    let counters = Counters {
        done: 0,
        last_stats: vec![MoveStats::default(); r],
        max_drift: 0.0,
        samples: 0,
        frames: 0,
        extra_samples: 0,
        wall_before: 0.0,
        best: None,
    };
    drive(&spec, opts, &info, ensemble, writer, counters)
}

/// One sample: every slot's fresh energy, drift and acceptance since the last sample.
fn take_sample(
    ens: &mut dyn Ensemble,
    spec: &RunSpec,
    c: &mut Counters,
    info_hmc: bool,
    info_step: bool,
) -> Sample {
    let readings = ens.read_slots();
    let r = readings.len();
    let mut s = Sample {
        step: c.done,
        temperature: ens.temperatures(&spec.plan, c.done.saturating_sub(1)),
        energies: Vec::with_capacity(r),
        acceptance_displacement: Vec::with_capacity(r),
        acceptance_swap: Vec::with_capacity(r),
        acceptance_hmc: Vec::with_capacity(r),
        step_size: if info_step { ens.steps() } else { Vec::new() },
        drift: Vec::with_capacity(r),
        replica: Vec::with_capacity(r),
    };
    for (slot, rd) in readings.into_iter().enumerate() {
        let total = rd.energy.total();
        if slot < spec.target_slots()
            && total.is_finite()
            && c.best.as_ref().is_none_or(|b| total < b.energy.total())
        {
            c.best = Some(ens.snapshot(c.done, slot));
        }
        c.max_drift = c
            .max_drift
            .max(rd.drift.abs() / rd.energy.total().abs().max(1.0));
        let then = c.last_stats[rd.replica];
        c.last_stats[rd.replica] = rd.stats;
        s.energies.push(rd.energy);
        s.acceptance_displacement
            .push(rd.stats.displacement.since(&then.displacement).rate());
        s.acceptance_swap
            .push(rd.stats.swap.since(&then.swap).rate());
        if info_hmc {
            s.acceptance_hmc.push(rd.stats.hmc.since(&then.hmc).rate());
        }
        s.drift.push(rd.drift);
        s.replica.push(rd.replica as i32);
    }
    s
}

/// How a run that stops early ends: the file marked interrupted (its last checkpoint
/// was sent before) and the error that says why.
fn halted(h: Halt, writer: Writer, opts: &RunOptions, cp_path: PathBuf, done: u64) -> RunError {
    if let Err(e) = writer.interrupt() {
        return RunError::Failed(e.to_string());
    }
    let output = opts.output.clone();
    // The frames so far, for ParaView; not part of the run's result: a warning at most.
    let xdmf = crate::format::xdmf::xdmf_path(&output);
    if let Err(e) = crate::format::xdmf::write_xdmf(&output, &xdmf) {
        if opts.progress != Progress::Quiet {
            log_line(&format!(
                "vesica: warning: {}: no XDMF description: {e}",
                xdmf.display()
            ));
        }
    }
    match h {
        Halt::Interrupt => RunError::Interrupted {
            output,
            checkpoint: cp_path,
            done,
        },
        Halt::TimeLimit => RunError::TimeLimit {
            output,
            checkpoint: cp_path,
            done,
            hours: opts.max_hours.unwrap_or(f64::NAN),
        },
    }
}

/// Output path default: the scene's file stem with .h5, in the working directory.
pub fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.h5"))
}
