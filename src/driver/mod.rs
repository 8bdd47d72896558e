//! Scene to HDF5 file. A run is a few stages: its start (fresh, or from a checkpoint),
//! a loop over blocks of sweeps that ends at each periodic event (sample, frame,
//! checkpoint, exchange) and hands records to the writer thread, then the quench and the
//! final records. Compiled once: the chains are behind [`Ensemble`], called once per
//! block.

pub mod ensemble;
pub mod progress;
pub mod triggers;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crate::error::InputError;
pub use crate::error::RunError;
use crate::io::best::{Best, BestRecord};
use crate::io::checkpoint::{self, Checkpoint};
use crate::io::writer::{Final, RunInfo, Sample, Writer};
use crate::mc::MoveStats;
use crate::mesh::Mesh;
use crate::minimize::{QuenchOptions, QuenchReport};
use crate::model::Energies;
use crate::sampler::TemperaturePlan;
use crate::scene::{Ladder, LoadedScene, SamplerKind, Scene};
use crate::setup::{load_initial, resolve_types, run_info, temperature_plan};
pub use ensemble::{Ensemble, SlotReading, Start};
pub use progress::Progress;
use progress::Reporter;
use triggers::{Every, Triggers};

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub output: PathBuf,
    pub force: bool,
    /// Progress bar on a terminal, plain log lines otherwise, or nothing.
    pub progress: Progress,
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
}

/// Set by the signal handler (SIGINT, SIGTERM): the run checkpoints at its next stop
/// and ends with `RunError::Interrupted`.
static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every run in the process to stop at its next block; true if it was asked before.
pub fn request_stop() -> bool {
    STOP.swap(true, Ordering::SeqCst)
}

fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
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
    /// Wall-clock seconds spent before this process took over.
    wall_before: f64,
    /// The lowest-energy configuration the target slots have shown at a sample.
    best: Option<Best>,
}

/// Runs a scene to its output file.
pub fn run(loaded: &LoadedScene, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    // One owner per output: held until the run returns (released by the OS if killed).
    let _lock = crate::io::lock::OutputLock::acquire(&opts.output)?;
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
        wall_before: 0.0,
        best: None,
    };
    drive(scene, opts, &info, &plan, ensemble, writer, counters)
}

/// Continues an interrupted run from the checkpoint beside its output file.
pub fn resume(output: &Path, progress: Progress) -> Result<RunSummary, RunError> {
    let _lock = crate::io::lock::OutputLock::acquire(output)?;
    // Read what the file says, and close it before the writer reopens it for appending.
    let (status, scene_text, loaded, stored_rows) = {
        let f = crate::io::reader::VesicaFile::open(output)?;
        let loaded = f.loaded_scene()?;
        let rows = crate::io::h5::stored_rows(&f.file)
            .map_err(|e| InputError(format!("{}: /samples or /frames: {e}", output.display())))?;
        (f.status, f.scene_text, loaded, rows)
    };
    if status == "complete" {
        return Err(InputError(format!(
            "{}: the run is already complete; nothing to resume",
            output.display()
        ))
        .into());
    }
    let scene = &loaded.scene;
    let cp_path = checkpoint::path_for(output, scene.output.checkpoint.as_deref());
    checkpoint::remove_stale_tmp(&cp_path);
    let cp = checkpoint::read(&cp_path)?;
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = resolve_types(scene, &mesh, &loaded.path)?;
    let n = mesh.n_vertices();
    let plan = temperature_plan(scene);
    let slots = plan.slots();
    let counts: Vec<usize> = types.iter().map(|t| t.count).collect();
    let fixed_ladder = (scene.sampler.kind == SamplerKind::Tempering
        && scene.sampler.ladder != Ladder::Adaptive)
        .then(|| plan.initial_ladder());
    cp.verify(&checkpoint::Expected {
        checkpoint: &cp_path,
        scene: &scene_text,
        slots,
        n_vertices: n,
        type_counts: &counts,
        sweeps: scene.sampler.sweeps,
        stored_samples: stored_rows.0,
        stored_frames: stored_rows.1,
        every: Some((scene.output.sample_every, scene.output.frame_every)),
        ladder: fixed_ladder,
    })?;
    check_extras(&cp, &cp_path, slots, n, counts.len())?;
    let opts = RunOptions {
        output: output.to_path_buf(),
        force: false,
        progress,
    };
    let Checkpoint {
        chains,
        engine,
        done,
        last_stats,
        max_drift,
        samples_written,
        frames_written,
        wall_seconds,
        population,
        best,
        ..
    } = cp;
    let ensemble = ensemble::build(
        scene,
        mesh.clone(),
        &types,
        Start::Resume {
            chains,
            engine: Box::new(engine),
            population: population.map(Box::new),
        },
    );
    let info = run_info(scene, &mesh, ensemble.term_names(), &types, slots);
    let writer = Writer::append(
        output,
        &info,
        samples_written as usize,
        frames_written as usize,
        scene.output.swmr,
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
        wall_before: wall_seconds,
        best,
    };
    drive(scene, &opts, &info, &plan, ensemble, writer, counters)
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

/// One sample: every slot's fresh energy, drift and acceptance since the last sample.
fn take_sample(
    ens: &mut dyn Ensemble,
    plan: &TemperaturePlan,
    c: &mut Counters,
    info_hmc: bool,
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
        wall_seconds: c.wall_before + started.elapsed().as_secs_f64(),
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
    };
    let cp_path = checkpoint::path_for(&opts.output, out.checkpoint.as_deref());
    // The writer's errors already name the file, the cause and the last good checkpoint.
    let fail = |e: &dyn std::fmt::Display| RunError::Failed(e.to_string());
    let mut progress = Reporter::new(opts.progress, sweeps);

    if c.done == 0 && c.samples == 0 {
        writer.sample(take_sample(ens.as_mut(), plan, &mut c, info.hmc));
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
    while c.done < sweeps {
        let next = triggers.block_end(c.done, sweeps);
        ens.run_block(c.done, next - c.done, plan);
        c.done = next;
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
        if triggers.sample.due(done) || done == sweeps {
            let s = take_sample(ens.as_mut(), plan, &mut c, info.hmc);
            if let Some(slot) = s.energies.iter().position(|e| !e.total().is_finite()) {
                // Never let a NaN or an infinity propagate: stop, keep the last good checkpoint.
                let (term, vertex) = ens.diagnose_non_finite(slot).unwrap_or(("total", 0));
                progress.finish();
                drop(writer);
                return Err(RunError::Failed(format!(
                    "{}: non-finite energy at sweep {done} in slot {slot}: term `{term}`, vertex {vertex}; \
                     the last good checkpoint is {}",
                    opts.output.display(),
                    cp_path.display()
                )));
            }
            progress.update(done, &s, n, started);
            writer.sample(s);
            c.samples += 1;
        }
        if triggers.frame.due(done) {
            writer.frame(ens.frame(done));
            c.frames += 1;
        }
        let interrupted = stop_requested();
        let due = triggers.checkpoint.due(done)
            || out
                .checkpoint_seconds
                .is_some_and(|t| last_checkpoint.elapsed().as_secs_f64() >= t);
        if (due || interrupted) && done < sweeps {
            writer.checkpoint(
                checkpoint_of(ens.as_ref(), info, &c, started),
                cp_path.clone(),
            );
            last_checkpoint = Instant::now();
        }
        if interrupted && done < sweeps {
            progress.finish();
            writer.interrupt().map_err(|e| fail(&e))?;
            return Err(RunError::Interrupted {
                output: opts.output.clone(),
                checkpoint: cp_path,
                done,
            });
        }
    }
    progress.finish();

    // The final quench: every slot's configuration relaxed to its local minimum, in
    // parallel (each quench is deterministic on its own), and a copy of the best one.
    let quench_opts = QuenchOptions {
        force_tolerance: sp.quench_tolerance,
        max_iterations: sp.quench_max_iterations,
    };
    let quench = sp.quench.then(|| ens.quench(&quench_opts));
    let done = c.done;
    let f = ens.frame(done);
    let energies = ens.energies();
    let best = c.best.take().map(|b| {
        let quenched = sp.quench.then(|| ens.quench_copy(&b, &quench_opts));
        let lowest_final = energies[..ens.target_slots()]
            .iter()
            .map(|e| e.total())
            .fold(f64::INFINITY, f64::min);
        let best_total = quenched
            .as_ref()
            .map_or(b.energy.total(), |(q, _)| q.energy_after.total());
        BestRecord {
            best: b,
            quench: quenched,
            terms: ens.term_names(),
            lowest_total: lowest_final.min(best_total),
        }
    });
    let wall = c.wall_before + started.elapsed().as_secs_f64();
    let temperatures = plan.slot_temperatures(ens.ladder(), ens.plan_sweep(done.saturating_sub(1)));
    let stats = ens.exchange_stats().cloned();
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
    };
    writer
        .finish(Final {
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
        })
        .map_err(|e| fail(&e))?;
    // The run is whole: its checkpoint has nothing left to continue.
    if cp_path.exists() {
        let _ = std::fs::remove_file(&cp_path);
    }
    Ok(summary)
}

/// Output path default: the scene's file stem with .h5, in the working directory.
pub fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.h5"))
}
