//! Scene to HDF5 file: builds the chains, drives the tempering engine (R = 1 with a
//! cooling schedule for annealing), samples, and hands records to the writer thread.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::io::checkpoint::{self, Checkpoint};
use crate::io::writer::{Final, Frame, RunInfo, Sample, Writer};
use crate::mc::{MoveStats, VesicleChain};
use crate::mesh::Mesh;
use crate::minimize::{self, QuenchOptions, QuenchReport};
use crate::model::{Energies, Material, Model, Term};
use crate::sampler::{Schedule, Tempering};
use crate::scene::{BendKind, InputError, Ladder, LoadedScene, SamplerKind, Scene};
use crate::setup::{
    place_types, resolve_types, stream, with_model, Continuum, TypeInfo, WithModel,
};
use crate::state::Shell;
use rayon::prelude::*;

pub use crate::error::RunError;

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub output: PathBuf,
    pub force: bool,
    /// Progress bar on a terminal, plain log lines otherwise, or nothing.
    pub progress: Progress,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    Auto,
    Quiet,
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
    pub wall_seconds: f64,
    pub moves_per_second: f64,
}

/// The slot temperatures as a function of sweep.
#[derive(Debug, Clone)]
pub struct Temperatures {
    ladder: Vec<f64>,
    schedule: Option<Schedule>,
    /// Annealing: the schedule gives T itself; tempering: it scales the ladder.
    absolute: bool,
}

impl Temperatures {
    pub fn from_scene(s: &Scene) -> Temperatures {
        let sp = &s.sampler;
        let schedule = sp.schedule.as_ref().map(|sc| Schedule {
            kind: sc.kind,
            t_start: sc.t_start,
            t_end: sc.t_end,
            exponent: sc.exponent,
            sweeps: sp.sweeps,
        });
        match sp.kind {
            SamplerKind::Anneal | SamplerKind::Population => Temperatures {
                ladder: vec![1.0],
                schedule: Some(schedule.unwrap_or(Schedule {
                    kind: crate::sampler::schedule::ScheduleKind::Linear,
                    t_start: 1e-3,
                    t_end: 0.0,
                    exponent: 2.0,
                    sweeps: sp.sweeps,
                })),
                absolute: true,
            },
            SamplerKind::Tempering => Temperatures {
                ladder: sp.base_ladder(),
                schedule,
                absolute: false,
            },
        }
    }

    pub fn slots(&self) -> usize {
        self.ladder.len()
    }

    /// The starting ladder (the engine owns the current one: an adaptive ladder moves).
    pub fn initial_ladder(&self) -> &[f64] {
        &self.ladder
    }

    /// What multiplies the ladder at a sweep: annealing, T(n) itself (ladder = [1]);
    /// tempering with a schedule, T(n) / t_start; otherwise 1.
    #[inline]
    pub fn factor(&self, sweep: u64) -> f64 {
        match (&self.schedule, self.absolute) {
            (Some(s), true) => s.at(sweep),
            (Some(s), false) if s.t_start > 0.0 => s.at(sweep) / s.t_start,
            _ => 1.0,
        }
    }

    pub fn slot_temperatures(&self, ladder: &[f64], sweep: u64) -> Vec<f64> {
        let f = self.factor(sweep);
        ladder.iter().map(|t| t * f).collect()
    }
}

/// Set by the signal handler (SIGINT, SIGTERM): the run checkpoints at its next stop
/// and ends with `RunError::Interrupted`.
static STOP: AtomicBool = AtomicBool::new(false);

pub fn request_stop() -> bool {
    STOP.swap(true, Ordering::SeqCst)
}

fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Runs a scene to its output file.
pub fn run(loaded: &LoadedScene, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    refuse_unimplemented(loaded)?;
    if opts.output.exists() && !opts.force {
        return Err(InputError(format!(
            "{}: output exists; use --force to overwrite it",
            opts.output.display()
        ))
        .into());
    }
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = resolve_types(scene, &mesh, &loaded.path)?;
    let driver = Driver {
        scene,
        opts,
        types: &types,
        mesh: mesh.clone(),
        resume: None,
        initial: load_initial(loaded, &mesh, &types)?,
    };
    with_model(scene, mesh, &types, driver)
}

/// Scene keys this driver does not run yet (the new samplers of issue 8): refused with
/// exit 2 rather than silently run as something else.
fn refuse_unimplemented(loaded: &LoadedScene) -> Result<(), InputError> {
    let s = &loaded.scene.sampler;
    let key = if s.kind == SamplerKind::Population {
        Some("sampler.kind")
    } else if s.hmc.is_some() {
        Some("sampler.hmc")
    } else if s.parameter_ladder.is_some() {
        Some("sampler.parameter_ladder")
    } else {
        None
    };
    match key {
        Some(k) => Err(InputError::at(
            &loaded.path,
            k,
            "is not implemented by this version's driver yet",
        )),
        None => Ok(()),
    }
}

/// Continues an interrupted run from the checkpoint beside its output file.
pub fn resume(output: &Path, progress: Progress) -> Result<RunSummary, RunError> {
    let bad = |m: String| InputError(format!("{}: {m}", output.display()));
    let (scene_text, status) = {
        let f = hdf5::File::open(output).map_err(|e| {
            let hint = if e.to_string().contains("h5clear") {
                " (a file killed while in SWMR mode needs `h5clear -s` from hdf5-tools first)"
            } else {
                ""
            };
            bad(format!("cannot open as HDF5: {e}{hint}"))
        })?;
        let format = crate::io::h5::read_attr_str(&f, "format")
            .map_err(|_| bad("not a vesica file".into()))?;
        if format != crate::io::writer::FORMAT {
            return Err(bad(format!("not a vesica file (format {format:?})")).into());
        }
        (
            crate::io::h5::read_attr_str(&f, "scene")
                .map_err(|e| bad(format!("scene attribute: {e}")))?,
            crate::io::h5::read_attr_str(&f, "status").unwrap_or_default(),
        )
    };
    if status == "complete" {
        return Err(bad("the run is already complete; nothing to resume".into()).into());
    }
    let scene_path = PathBuf::from(format!("{}:/scene", output.display()));
    let loaded = crate::scene::parse(&scene_path, &scene_text, &[])?;
    let scene = &loaded.scene;
    let cp_path = checkpoint::path_for(output, scene.output.checkpoint.as_deref());
    let cp = checkpoint::read(&cp_path)?;
    if cp.scene != scene_text {
        return Err(InputError(format!(
            "{}: the checkpoint belongs to another scene than {}",
            cp_path.display(),
            output.display()
        ))
        .into());
    }
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = resolve_types(scene, &mesh, &loaded.path)?;
    let n = mesh.n_vertices();
    let slots = Temperatures::from_scene(scene).slots();
    if cp.chains.len() != slots
        || cp
            .chains
            .iter()
            .any(|c| c.x.len() != n || c.types.len() != n)
        || cp.engine.ladder.len() != slots
        || cp.done > scene.sampler.sweeps
    {
        return Err(InputError(format!(
            "{}: the checkpoint does not fit its scene",
            cp_path.display()
        ))
        .into());
    }
    let opts = RunOptions {
        output: output.to_path_buf(),
        force: false,
        progress,
    };
    let driver = Driver {
        scene,
        opts: &opts,
        types: &types,
        mesh: mesh.clone(),
        resume: Some(cp),
        initial: None,
    };
    with_model(scene, mesh, &types, driver)
}

struct Driver<'a> {
    scene: &'a Scene,
    opts: &'a RunOptions,
    types: &'a [TypeInfo],
    mesh: Arc<Mesh>,
    resume: Option<Checkpoint>,
    initial: Option<Initial>,
}

/// A starting configuration taken from an earlier run (`[initial] from = "old.h5"`).
#[derive(Debug, Clone)]
pub struct Initial {
    pub x: Vec<crate::mesh::Vec3>,
    pub types: Vec<u8>,
}

/// Reads `[initial]`: the final state of a slot of an earlier, complete run, which must
/// have the same mesh and the same number of vertices of each type.
pub fn load_initial(
    loaded: &LoadedScene,
    mesh: &Mesh,
    types: &[TypeInfo],
) -> Result<Option<Initial>, InputError> {
    let Some(spec) = &loaded.scene.initial else {
        return Ok(None);
    };
    let here = |m: String| InputError::at(&loaded.path, "initial.from", m);
    let (x, t) =
        crate::io::reader::read_slot(Path::new(&spec.from), spec.slot).map_err(|e| here(e.0))?;
    if x.len() != mesh.n_vertices() {
        return Err(here(format!(
            "{} has {} vertices; this scene's mesh has {}",
            spec.from,
            x.len(),
            mesh.n_vertices()
        )));
    }
    for (k, info) in types.iter().enumerate() {
        let have = t.iter().filter(|&&v| v as usize == k).count();
        if have != info.count {
            return Err(here(format!(
                "{} has {have} vertices of type {k}; this scene needs {} (`{}`)",
                spec.from, info.count, info.name
            )));
        }
    }
    if t.iter().any(|&v| v as usize >= types.len()) {
        return Err(here(format!(
            "{} has more vertex types than this scene",
            spec.from
        )));
    }
    Ok(Some(Initial { x, types: t }))
}

/// The chains of a fresh run: replica r draws its type placement and its moves from
/// stream r + 1 of the seed.
/// With `initial`, every replica starts from that configuration instead of the sphere
/// with randomly placed types.
pub fn make_chains<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    scene: &Scene,
    model: &Arc<Model<M, B, L, P>>,
    types: &[TypeInfo],
    slots: usize,
    initial: Option<&Initial>,
) -> Vec<VesicleChain<M, B, L, P>> {
    (0..slots)
        .map(|r| {
            let mut rng = stream(scene.seed, r as u64 + 1);
            let shell = match initial {
                Some(i) => Shell::new(&model.mesh, i.x.clone(), i.types.clone()),
                None => {
                    let t = place_types(types, &mut rng);
                    Shell::new(&model.mesh, model.mesh.positions.clone(), t)
                }
            };
            VesicleChain::new(model.clone(), shell, types.len(), rng, scene.sampler.step)
        })
        .collect()
}

fn run_info<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    scene: &Scene,
    model: &Model<M, B, L, P>,
    types: &[TypeInfo],
    slots: usize,
) -> RunInfo {
    let mesh = &model.mesh;
    let c0 = Continuum::of(types[0].eps, types[0].kappa, mesh.radius);
    let tempering = scene.sampler.kind == SamplerKind::Tempering;
    RunInfo {
        seed: scene.seed,
        scene_toml: scene.to_toml(),
        mesh: mesh.clone(),
        slots,
        terms: model.term_names(),
        gamma: c0.gamma,
        young_modulus: c0.young_modulus,
        bending_rigidity: c0.bending_rigidity,
        type_names: types.iter().map(|t| t.name.clone()).collect(),
        type_eps: types.iter().map(|t| t.eps).collect(),
        type_kappa: types.iter().map(|t| t.kappa).collect(),
        type_count: types.iter().map(|t| t.count as i64).collect(),
        line_tension: scene.material.line_tension,
        bend: match scene.energy.bend {
            BendKind::SeungNelson => "seung-nelson".into(),
            BendKind::Critical => "critical".into(),
        },
        theta_c_deg: if scene.energy.bend == BendKind::Critical {
            scene.energy.theta_c_deg
        } else {
            f64::NAN
        },
        pressure: scene.energy.pressure,
        sampler: if tempering { "tempering" } else { "anneal" }.into(),
        tempering,
    }
}

impl WithModel for Driver<'_> {
    type Output = Result<RunSummary, RunError>;

    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Self::Output {
        let Driver {
            scene,
            opts,
            types,
            mesh,
            resume,
            initial,
        } = self;
        let started = Instant::now();
        let temps = Temperatures::from_scene(scene);
        let r = temps.slots();
        let n = mesh.n_vertices();
        let model = Arc::new(model);
        let tempering = scene.sampler.kind == SamplerKind::Tempering;
        let info = run_info(scene, &model, types, r);
        let cp_path = checkpoint::path_for(&opts.output, scene.output.checkpoint.as_deref());
        let fail = |what: &str, e: &dyn std::fmt::Display| {
            RunError::Failed(format!("{}: {what}: {e}", opts.output.display()))
        };

        let (
            mut engine,
            writer,
            mut done,
            mut last_stats,
            mut max_drift,
            mut samples,
            mut frames,
            wall_before,
        );
        let fresh = resume.is_none();
        match resume {
            None => {
                if opts.force && opts.output.exists() {
                    std::fs::remove_file(&opts.output).map_err(|e| fail("cannot remove", &e))?;
                }
                writer = Writer::create(&opts.output, &info, scene.output.swmr).map_err(|e| {
                    InputError(format!(
                        "{}: cannot create output: {e}",
                        opts.output.display()
                    ))
                })?;
                engine = Tempering::new(
                    make_chains(scene, &model, types, r, initial.as_ref()),
                    temps.initial_ladder().to_vec(),
                    stream(scene.seed, 0),
                );
                done = 0;
                last_stats = vec![MoveStats::default(); r];
                max_drift = 0.0f64;
                samples = 0u64;
                frames = 0u64;
                wall_before = 0.0;
            }
            Some(cp) => {
                writer = Writer::append(
                    &opts.output,
                    &info,
                    cp.samples_written as usize,
                    cp.frames_written as usize,
                    scene.output.swmr,
                )
                .map_err(|e| {
                    InputError(format!(
                        "{}: cannot reopen output to resume: {e}",
                        opts.output.display()
                    ))
                })?;
                let chains = cp
                    .chains
                    .into_iter()
                    .map(|c| VesicleChain::from_state(model.clone(), c))
                    .collect();
                engine = Tempering::from_state(chains, cp.engine);
                done = cp.done;
                last_stats = cp.last_stats;
                max_drift = cp.max_drift;
                samples = cp.samples_written;
                frames = cp.frames_written;
                wall_before = cp.wall_seconds;
            }
        }

        let out = &scene.output;
        let sweeps = scene.sampler.sweeps;
        let exchange_every = scene.sampler.exchange_every;
        let adaptive = scene.sampler.ladder == Ladder::Adaptive && tempering;
        let burnin = scene.sampler.burnin;
        let progress = Reporter::new(opts.progress, sweeps);
        let take_sample = |engine: &mut Tempering<VesicleChain<M, B, L, P>>,
                           done: u64,
                           last_stats: &mut [MoveStats],
                           max_drift: &mut f64| {
            let mut s = Sample {
                step: done,
                temperature: temps.slot_temperatures(&engine.ladder, done.saturating_sub(1)),
                energies: Vec::with_capacity(r),
                acceptance_displacement: Vec::with_capacity(r),
                acceptance_swap: Vec::with_capacity(r),
                drift: Vec::with_capacity(r),
                replica: Vec::with_capacity(r),
            };
            for slot in 0..r {
                let rep = engine.replica_in_slot[slot];
                let chain = &mut engine.chains[rep];
                let (fresh, drift) = chain.resync();
                *max_drift = max_drift.max(drift.abs() / fresh.total().abs().max(1.0));
                let (now, then) = (chain.stats, last_stats[rep]);
                last_stats[rep] = now;
                s.energies.push(fresh);
                s.acceptance_displacement
                    .push(now.displacement.since(&then.displacement).rate());
                s.acceptance_swap.push(now.swap.since(&then.swap).rate());
                s.drift.push(drift);
                s.replica.push(rep as i32);
            }
            s
        };
        let frame = |engine: &Tempering<VesicleChain<M, B, L, P>>, done: u64| {
            let mut positions = Vec::with_capacity(r * n * 3);
            let mut tp = Vec::with_capacity(r * n);
            for slot in 0..r {
                let sh = &engine.chains[engine.replica_in_slot[slot]].shell;
                positions.extend(sh.x.iter().flat_map(|v| [v.x, v.y, v.z]));
                tp.extend_from_slice(&sh.types);
            }
            Frame {
                step: done,
                positions,
                types: tp,
            }
        };
        let checkpoint_now = |engine: &Tempering<VesicleChain<M, B, L, P>>,
                              done,
                              last_stats: &[MoveStats],
                              max_drift,
                              samples,
                              frames| Checkpoint {
            format: checkpoint::FORMAT.into(),
            format_version: checkpoint::FORMAT_VERSION,
            scene: info.scene_toml.clone(),
            done,
            chains: engine.chains.iter().map(|c| c.state()).collect(),
            engine: engine.state(),
            last_stats: last_stats.to_vec(),
            max_drift,
            samples_written: samples,
            frames_written: frames,
            wall_seconds: wall_before + started.elapsed().as_secs_f64(),
        };

        if fresh {
            writer.sample(take_sample(&mut engine, 0, &mut last_stats, &mut max_drift));
            writer.frame(frame(&engine, 0));
            samples = 1;
            frames = 1;
            // From the first moment on there is something to resume from.
            writer.checkpoint(
                checkpoint_now(&engine, 0, &last_stats, max_drift, samples, frames),
                cp_path.clone(),
            );
        }
        let mut last_checkpoint = Instant::now();
        while done < sweeps {
            let mut next = sweeps;
            for every in [out.sample_every, out.frame_every, out.checkpoint_every] {
                next = next.min((done / every + 1) * every);
            }
            if tempering {
                next = next.min((done / exchange_every + 1) * exchange_every);
            }
            let ladder = engine.ladder.clone();
            engine.run_sweeps(done, next - done, |slot, sweep| {
                ladder[slot] * temps.factor(sweep)
            });
            done = next;
            if tempering && done % exchange_every == 0 && r > 1 {
                engine.exchange(&temps.slot_temperatures(&engine.ladder, done - 1));
                if adaptive && done <= burnin {
                    engine.adapt_ladder();
                    if done + exchange_every > burnin {
                        // Frozen from here on: the statistics describe the final ladder.
                        engine.reset_stats();
                    }
                }
            }
            if done % out.sample_every == 0 || done == sweeps {
                let s = take_sample(&mut engine, done, &mut last_stats, &mut max_drift);
                if let Some(slot) = s.energies.iter().position(|e| !e.total().is_finite()) {
                    // Never let a NaN or an infinity propagate: stop, keep the last good checkpoint.
                    let shell = &engine.chains[engine.replica_in_slot[slot]].shell;
                    let (term, vertex) = model.diagnose_non_finite(shell).unwrap_or(("total", 0));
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
                samples += 1;
            }
            if done % out.frame_every == 0 {
                writer.frame(frame(&engine, done));
                frames += 1;
            }
            let interrupted = stop_requested();
            let due = done % out.checkpoint_every == 0
                || out
                    .checkpoint_seconds
                    .is_some_and(|t| last_checkpoint.elapsed().as_secs_f64() >= t);
            if (due || interrupted) && done < sweeps {
                writer.checkpoint(
                    checkpoint_now(&engine, done, &last_stats, max_drift, samples, frames),
                    cp_path.clone(),
                );
                last_checkpoint = Instant::now();
            }
            if interrupted && done < sweeps {
                progress.finish();
                writer.interrupt().map_err(|e| fail("writing failed", &e))?;
                return Err(RunError::Interrupted {
                    output: opts.output.clone(),
                    checkpoint: cp_path,
                    done,
                });
            }
        }
        progress.finish();

        // The final quench: every slot's configuration relaxed to its local minimum,
        // in parallel (each quench is deterministic on its own).
        let quench = scene.sampler.quench.then(|| {
            let opts = QuenchOptions {
                force_tolerance: scene.sampler.quench_tolerance,
                max_iterations: scene.sampler.quench_max_iterations,
            };
            let order: Vec<usize> = engine.replica_in_slot.clone();
            let chains = &mut engine.chains;
            let mut shells: Vec<(usize, Shell)> = order
                .iter()
                .map(|&rep| (rep, chains[rep].shell.clone()))
                .collect();
            let reports: Vec<QuenchReport> = shells
                .par_iter_mut()
                .map(|(_, sh)| minimize::quench(&model, sh, &opts))
                .collect();
            for (rep, sh) in shells {
                chains[rep].shell = sh;
            }
            reports
        });
        let f = frame(&engine, done);
        let energies: Vec<Energies> = (0..r)
            .map(|slot| model.energies(&engine.chains[engine.replica_in_slot[slot]].shell))
            .collect();
        let wall = wall_before + started.elapsed().as_secs_f64();
        let moves: u64 = engine
            .chains
            .iter()
            .map(|c| c.stats.displacement.tried)
            .sum();
        let summary = RunSummary {
            output: opts.output.clone(),
            n_vertices: n,
            terms: model.term_names(),
            sweeps,
            final_energies: energies.clone(),
            final_temperatures: temps.slot_temperatures(&engine.ladder, done.saturating_sub(1)),
            acceptance: engine
                .chains
                .iter()
                .map(|c| c.stats.displacement.rate())
                .collect(),
            exchange_acceptance: engine.stats.acceptance(),
            round_trips: engine.stats.total_round_trips(),
            max_drift,
            quench: quench.clone(),
            wall_seconds: wall,
            moves_per_second: moves as f64 / wall,
        };
        writer
            .finish(Final {
                step: done,
                positions: f.positions,
                types: f.types,
                temperature: temps.slot_temperatures(&engine.ladder, done.saturating_sub(1)),
                energies,
                replica: engine.replica_in_slot.iter().map(|&x| x as i32).collect(),
                exchange: if tempering {
                    Some(engine.stats.clone())
                } else {
                    None
                },
                exchange_every,
                ladder: engine.ladder.clone(),
                quench: quench.clone(),
                wall_seconds: wall,
                threads: rayon::current_num_threads(),
            })
            .map_err(|e| fail("writing failed", &e))?;
        // The run is whole: its checkpoint has nothing left to continue.
        if cp_path.exists() {
            let _ = std::fs::remove_file(&cp_path);
        }
        Ok(summary)
    }
}

/// Progress: an indicatif bar on a terminal, a log line every ~5% otherwise.
struct Reporter {
    bar: Option<ProgressBar>,
    log: bool,
    every: u64,
    next_log: std::cell::Cell<u64>,
    sweeps: u64,
}

impl Reporter {
    fn new(mode: Progress, sweeps: u64) -> Reporter {
        let every = (sweeps / 20).max(1);
        if mode == Progress::Quiet {
            return Reporter {
                bar: None,
                log: false,
                every: u64::MAX,
                next_log: 0.into(),
                sweeps,
            };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(sweeps);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} sweeps  {msg}  ETA {eta}")
                    .expect("template"),
            );
            Reporter {
                bar: Some(bar),
                log: false,
                every,
                next_log: 0.into(),
                sweeps,
            }
        } else {
            Reporter {
                bar: None,
                log: true,
                every,
                next_log: every.into(),
                sweeps,
            }
        }
    }

    fn update(&self, done: u64, s: &Sample, n_vertices: usize, started: Instant) {
        let msg = format!(
            "T {:.3e}  E/N {:.6}  acc {:.3}",
            s.temperature[0],
            s.energies[0].total() / n_vertices as f64,
            s.acceptance_displacement[0]
        );
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(msg);
        } else if self.log && (done >= self.next_log.get() || done == self.sweeps) {
            self.next_log.set((done / self.every + 1) * self.every);
            let el = started.elapsed().as_secs_f64();
            let eta = el / done as f64 * (self.sweeps - done) as f64;
            eprintln!(
                "sweep {done}/{}  {msg}  elapsed {el:.1}s  ETA {eta:.1}s",
                self.sweeps
            );
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Output path default: the scene's file stem with .h5, in the working directory.
pub fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.h5"))
}
