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
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::error::InputError;
pub use crate::error::RunError;
use crate::format::best::{Best, BestRecord};
use crate::format::checkpoint::{self, Checkpoint};
use crate::format::writer::{Final, RunInfo, Sample, Writer};
use crate::mc::MoveStats;
use crate::mesh::Mesh;
use crate::minimize::{QuenchOptions, QuenchReport};
use crate::model::Energies;
use crate::sampler::TemperaturePlan;
use crate::scene::{Ladder, LoadedScene, SamplerKind, Scene};
use crate::setup::{check_memory, load_initial, resolve_types, run_info, temperature_plan};
pub use control::{request_checkpoint, request_stop};
use control::{Control, Halt, TimeLimit};
pub use ensemble::{Ensemble, SlotReading, Start};
use progress::Reporter;
pub use progress::{log_line, Progress};
pub use resume::{
    extendable, leftover_checkpoint, leftovers, resume, resume_with, tidy_complete, ResumeOptions,
};
use triggers::{Every, Triggers};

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
    let n = crate::setup::vertex_count(scene.mesh.p, scene.mesh.q);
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
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = resolve_types(scene, &mesh, &loaded.path)?;
    let initial = load_initial(loaded, &mesh, &types)?;
    let plan = temperature_plan(scene);
    let ensemble = ensemble::build(
        scene,
        mesh.clone(),
        &types,
        Start::Fresh {
            ladder: plan.initial_ladder().to_vec(),
            initial: initial.as_ref(),
        },
    );
    let info = run_info(scene, &mesh, ensemble.term_names(), &types, plan.slots());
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
    let writer = Writer::create(&opts.output, &info, scene.output.swmr).map_err(|e| {
        InputError(format!(
            "{}: cannot create output: {e}",
            opts.output.display()
        ))
    })?;
    let r = plan.slots();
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
    drive(scene, opts, &info, &plan, ensemble, writer, counters)
}

/// One sample: every slot's fresh energy, drift and acceptance since the last sample.
fn take_sample(
    ens: &mut dyn Ensemble,
    plan: &TemperaturePlan,
    c: &mut Counters,
    info_hmc: bool,
    info_step: bool,
) -> Sample {
    let readings = ens.read_slots();
    let r = readings.len();
    let mut s = Sample {
        step: c.done,
        temperature: plan.slot_temperatures(ens.ladder(), ens.plan_sweep(c.done.saturating_sub(1))),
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
        if slot < ens.target_slots()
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

fn checkpoint_of(ens: &dyn Ensemble, info: &RunInfo, c: &Counters, started: Instant) -> Checkpoint {
    let st = ens.state();
    Checkpoint {
        format: checkpoint::FORMAT.into(),
        format_version: checkpoint::FORMAT_VERSION,
        scene: info.scene_toml.clone(),
        done: c.done,
        chains: st.chains,
        engine: st.engine,
        population: st.population,
        best: c.best.clone(),
        last_stats: c.last_stats.clone(),
        max_drift: c.max_drift,
        samples_written: c.samples,
        frames_written: c.frames,
        extra_samples: c.extra_samples,
        wall_seconds: c.wall_before + started.elapsed().as_secs_f64(),
    }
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

/// The block loop, the quench and the final records.
fn drive(
    scene: &Scene,
    opts: &RunOptions,
    info: &RunInfo,
    plan: &TemperaturePlan,
    mut ens: Box<dyn Ensemble>,
    writer: Writer,
    mut c: Counters,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let control = Control {
        limit: opts.max_hours.map(|h| TimeLimit::new(h, started)),
    };
    let sp = &scene.sampler;
    let out = &scene.output;
    let (sweeps, n, r) = (sp.sweeps, ens.n_vertices(), ens.slots());
    let tempering = sp.kind == SamplerKind::Tempering;
    let adaptive = tempering && sp.ladder == Ladder::Adaptive;
    let triggers = Triggers {
        sample: Every::sweeps(out.sample_every),
        frame: Every::sweeps(out.frame_every),
        checkpoint: Every::sweeps(out.checkpoint_every),
        exchange: if tempering {
            Every::sweeps(sp.exchange_every)
        } else {
            Every::never()
        },
        step_stage: match &sp.step_adapt {
            Some(a) => Every::sweeps(a.every),
            None => Every::never(),
        },
    };
    let cp_path = checkpoint::path_for(&opts.output, out.checkpoint.as_deref());
    // The writer's errors already name the file, the cause and the last good checkpoint.
    let fail = |e: &dyn std::fmt::Display| RunError::Failed(e.to_string());
    let mut progress = Reporter::new(opts.progress, c.done, sweeps);

    if c.done == 0 && c.samples == 0 {
        writer.sample(take_sample(
            ens.as_mut(),
            plan,
            &mut c,
            info.hmc,
            info.step_adapt,
        ));
        writer.frame(ens.frame(0));
        c.samples = 1;
        c.frames = 1;
        // From the first moment on there is something to resume from; a checkpoint that
        // cannot be written is found here, not hours later.
        let first = checkpoint_of(ens.as_ref(), info, &c, started);
        if let Err(m) = writer.checkpoint_sync(first, cp_path.clone()) {
            let _ = writer.discard();
            return Err(RunError::Failed(m));
        }
    }
    let mut last_checkpoint = Instant::now();
    // The longest block so far (with its records): the time limit stops the run before
    // another one like it would pass the limit.
    let mut longest_block = Duration::ZERO;
    let sampled_here = c.done < sweeps;
    let mut chunks = control::Chunks::default();
    while c.done < sweeps {
        let block_started = Instant::now();
        let next = triggers.block_end(c.done, sweeps);
        // The block in chunks of whole sweeps (control::Chunks): an interrupt stops the
        // run at the end of the chunk under way, not of the block.
        while c.done < next {
            let count = chunks.next(next - c.done);
            let t = Instant::now();
            ens.run_block(c.done, count, plan);
            chunks.record(count, t.elapsed());
            c.done += count;
            if let Some(from) = ens.take_lineage() {
                // A resampling moved replicas between slots: each slot's counters at the
                // last sample are its parent's (a clone carries its parent's counters),
                // so that the next sample's acceptance is this replica's own and a
                // checkpoint never holds counters above a chain's.
                c.last_stats = from.iter().map(|&p| c.last_stats[p]).collect();
            }
            crate::os::fault::kill_point("chunk");
            if c.done < next && control::stop_requested() {
                // Inside the block: nothing is due at this sweep, and the checkpoint of
                // it continues the block where it stopped (bitwise, as a whole one).
                progress.finish();
                writer.checkpoint(
                    checkpoint_of(ens.as_ref(), info, &c, started),
                    cp_path.clone(),
                );
                return Err(halted(Halt::Interrupt, writer, opts, cp_path, c.done));
            }
        }
        crate::os::fault::kill_point("block");
        if let Some(m) = writer.failure() {
            // Stop at once: the file and the last good checkpoint stay as they were.
            progress.finish();
            drop(writer);
            return Err(RunError::Failed(m));
        }
        let done = c.done;
        if triggers.exchange.due(done) && r > 1 {
            ens.exchange(&plan.slot_temperatures(ens.ladder(), done - 1));
            if adaptive && done <= sp.burnin {
                ens.adapt_ladder();
                if done + sp.exchange_every > sp.burnin {
                    // Frozen from here on: the statistics describe the final ladder.
                    ens.reset_exchange_stats();
                }
            }
        }
        if let (true, Some(a)) = (triggers.step_stage.due(done), &sp.step_adapt) {
            ens.adapt_steps(a.target);
        }
        let sample_due = triggers.sample.due(done);
        if sample_due || done == sweeps {
            let s = take_sample(ens.as_mut(), plan, &mut c, info.hmc, info.step_adapt);
            if let Some(slot) = s.energies.iter().position(|e| !e.total().is_finite()) {
                // Never let a NaN or an infinity propagate: stop, keep the last good checkpoint.
                let (term, vertex) = ens.diagnose_non_finite(slot).unwrap_or(("total", 0));
                progress.finish();
                let msg = format!(
                    "{}: non-finite energy at sweep {done} in slot {slot}: term `{term}`, vertex {vertex}; \
                     the last good checkpoint is {}",
                    opts.output.display(),
                    cp_path.display()
                );
                writer.fail(&msg);
                return Err(RunError::Failed(msg));
            }
            progress.update(done, &s, n, started);
            writer.sample(s);
            c.samples += 1;
            if !sample_due {
                c.extra_samples += 1;
            }
        }
        if triggers.frame.due(done) {
            writer.frame(ens.frame(done));
            c.frames += 1;
        }
        longest_block = longest_block.max(block_started.elapsed());
        if done == sweeps {
            break;
        }
        let halt = control.halt(longest_block);
        if take_checkpoint_request_now() {
            // SIGUSR1: on disk before the run goes on, so the line below tells the truth.
            let cp = checkpoint_of(ens.as_ref(), info, &c, started);
            writer
                .checkpoint_sync(cp, cp_path.clone())
                .map_err(RunError::Failed)?;
            last_checkpoint = Instant::now();
            if opts.progress != Progress::Quiet {
                log_line(&format!(
                    "SIGUSR1: checkpoint of sweep {done} written to {}",
                    cp_path.display()
                ));
            }
        } else if halt.is_some()
            || triggers.checkpoint.due(done)
            || out
                .checkpoint_seconds
                .is_some_and(|t| last_checkpoint.elapsed().as_secs_f64() >= t)
        {
            writer.checkpoint(
                checkpoint_of(ens.as_ref(), info, &c, started),
                cp_path.clone(),
            );
            last_checkpoint = Instant::now();
        }
        if let Some(h) = halt {
            progress.finish();
            return Err(halted(h, writer, opts, cp_path, done));
        }
    }
    progress.finish();
    if sampled_here {
        // The end of sampling: what a stop in the quench resumes from, and what
        // `--extend` continues.
        let cp = checkpoint_of(ens.as_ref(), info, &c, started);
        writer
            .checkpoint_sync(cp, cp_path.clone())
            .map_err(RunError::Failed)?;
    }
    let _ = take_checkpoint_request_now();

    // The final quench: every slot's configuration relaxed to its local minimum, in
    // parallel (each quench is deterministic on its own), and a copy of the best one.
    let quench_opts = QuenchOptions {
        method: sp.quench_method,
        smoothing: sp
            .quench_smoothing
            .clone()
            .unwrap_or_else(|| crate::minimize::SMOOTHING.to_vec()),
        stage_evaluations: sp
            .quench_stage_evaluations
            .unwrap_or(crate::minimize::STAGE_EVALUATIONS),
        force_tolerance: sp.quench_tolerance,
        energy_tolerance: sp.quench_energy_tolerance.unwrap_or(0.0),
        max_iterations: sp.quench_max_iterations,
    };
    let done = c.done;
    let mut best = c.best.take();
    crate::os::fault::kill_point("sampled");
    let (quench, best_quench) = if sp.quench {
        // A process that started at the quench always finishes it (a chain of
        // time-limited jobs ends); an interrupt stops it in any case.
        let limit = Control {
            limit: control.limit.filter(|_| sampled_here),
        };
        if let Some(h) = limit.halt(Duration::ZERO) {
            return Err(halted(h, writer, opts, cp_path, done));
        }
        match quench::quench_stage(
            ens.as_mut(),
            best.as_ref(),
            &quench_opts,
            opts.progress,
            limit,
        ) {
            Ok((q, b)) => (Some(q), b),
            Err(h) => return Err(halted(h, writer, opts, cp_path, done)),
        }
    } else {
        (None, None)
    };
    if take_checkpoint_request_now() && opts.progress != Progress::Quiet {
        log_line(&format!(
            "SIGUSR1 in the quench: the checkpoint of the end of sampling (sweep {done}) is {}",
            cp_path.display()
        ));
    }
    let f = ens.frame(done);
    let energies = ens.energies();
    let best = best.take().map(|b| {
        let lowest_final = energies[..ens.target_slots()]
            .iter()
            .map(|e| e.total())
            .fold(f64::INFINITY, f64::min);
        let best_total = best_quench
            .as_ref()
            .map_or(b.energy.total(), |(q, _)| q.energy_after.total());
        BestRecord {
            best: b,
            quench: best_quench,
            terms: ens.term_names(),
            lowest_total: lowest_final.min(best_total),
        }
    });
    let wall = c.wall_before + started.elapsed().as_secs_f64();
    let temperatures = plan.slot_temperatures(ens.ladder(), ens.plan_sweep(done.saturating_sub(1)));
    let stats = ens.exchange_stats().cloned();
    let keep = opts.keep_final_checkpoint && extendable(scene).is_ok() && cp_path.exists();
    let summary = RunSummary {
        output: opts.output.clone(),
        n_vertices: n,
        terms: ens.term_names(),
        sweeps,
        final_energies: energies.clone(),
        final_temperatures: temperatures.clone(),
        acceptance: ens.acceptance(),
        exchange_acceptance: if tempering {
            stats.as_ref().map(|s| s.acceptance()).unwrap_or_default()
        } else {
            vec![]
        },
        round_trips: stats.as_ref().map_or(0, |s| s.total_round_trips()),
        max_drift: c.max_drift,
        quench: quench.clone(),
        best_total: best.as_ref().map(|b| b.lowest_total),
        wall_seconds: wall,
        moves_per_second: ens.moves() as f64 / wall,
        kept_checkpoint: keep.then(|| cp_path.clone()),
    };
    control::set_finishing(true);
    let finished = writer.finish(Final {
        step: done,
        positions: f.positions,
        types: f.types,
        temperature: temperatures,
        energies,
        replica: ens.replica_in_slot().iter().map(|&x| x as i32).collect(),
        exchange: if tempering { stats } else { None },
        exchange_every: sp.exchange_every,
        ladder: ens.ladder().to_vec(),
        quench,
        wall_seconds: wall,
        threads: rayon::current_num_threads(),
        best,
        population: ens.population(),
    });
    control::set_finishing(false);
    finished.map_err(|e| fail(&e))?;
    // The run is whole: its checkpoint has nothing left to continue, unless `--extend`
    // can continue it at constant temperature.
    if !keep && cp_path.exists() {
        let _ = std::fs::remove_file(&cp_path);
    }
    Ok(summary)
}

/// A SIGUSR1 request, taken (true once per request).
fn take_checkpoint_request_now() -> bool {
    control::take_checkpoint_request()
}

/// Output path default: the scene's file stem with .h5, in the working directory.
pub fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.h5"))
}
