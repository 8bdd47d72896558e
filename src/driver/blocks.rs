//! The block loop of a run: sweeps in blocks that end where a periodic event is due,
//! each event a method of [`Blocks`], in this order (what `drive` does, in full):
//!
//! ```text
//! fresh run:  sample 0, frame 0, checkpoint 0 (written before the first sweep)
//! while sweeps remain:
//!     sweep up to the next sweep at which any event is due (in chunks: SIGINT or
//!         SIGTERM inside a block checkpoints that sweep and stops)
//!     stop if the writer failed
//!     exchange     every sampler.exchange_every (tempering), adapting the ladder in
//!                  the burn-in (ladder = "adaptive")
//!     step stage   every sampler.step_adapt.every
//!     sample       every output.sample_every and at the last sweep (a non-finite
//!                  energy stops the run; the best configuration is kept)
//!     frame        every output.frame_every
//!     at the last sweep: leave the loop
//!     checkpoint   on SIGUSR1 (on disk before going on), before a stop, every
//!                  output.checkpoint_every or output.checkpoint_seconds
//!     stop         on SIGINT/SIGTERM, or before a block would pass --max-hours
//! end of sampling: checkpoint, then the quench and the final records (`finish`)
//! ```
//!
//! Every event acts between sweeps only, so the chain's trajectory does not depend on
//! how blocks and chunks are cut.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::control::{self, Control, Halt, TimeLimit};
use super::ensemble::LadderStep;
use super::progress::Reporter;
use super::triggers::Triggers;
use super::{log_line, Counters, Ensemble, Progress, RunError, RunOptions, RunSummary};
use crate::format::best::BestRecord;
use crate::format::checkpoint::{self, Checkpoint};
use crate::format::writer::{Final, RunInfo, Sample, Writer};
use crate::spec::{EngineSpec, RunSpec};

/// A run between its start and its end: what the events act on.
pub(super) struct Blocks<'a> {
    spec: &'a RunSpec,
    opts: &'a RunOptions,
    info: &'a RunInfo,
    ens: Box<dyn Ensemble>,
    writer: Writer,
    c: Counters,
    started: Instant,
    control: Control,
    progress: Reporter,
    last_checkpoint: Instant,
    chunks: control::Chunks,
}

/// The block loop, the quench and the final records.
pub(super) fn drive(
    spec: &RunSpec,
    opts: &RunOptions,
    info: &RunInfo,
    ens: Box<dyn Ensemble>,
    writer: Writer,
    c: Counters,
) -> Result<RunSummary, RunError> {
    let triggers = Triggers::of(spec);
    let mut run = Blocks::new(spec, opts, info, ens, writer, c);
    if run.c.done == 0 && run.c.samples == 0 {
        if let Err(m) = run.first_records() {
            return Err(run.discard(m));
        }
    }
    let sweeps = spec.sweeps;
    let sampled_here = run.c.done < sweeps;
    // The longest block so far (with its records): the time limit stops the run before
    // another one like it would pass the limit.
    let mut longest_block = Duration::ZERO;
    while run.c.done < sweeps {
        let block_started = Instant::now();
        let next = triggers.block_end(run.c.done, sweeps);
        if let Err(h) = run.sweep_to(next) {
            return Err(run.stop(h));
        }
        crate::os::fault::kill_point("block");
        run.check_writer()?;
        let done = run.c.done;
        if triggers.exchange.due(done) {
            run.exchange(done);
        }
        if triggers.step_stage.due(done) {
            run.adapt_steps();
        }
        let sample_due = triggers.sample.due(done);
        if sample_due || done == sweeps {
            if let Err(m) = run.sample(sample_due) {
                return Err(run.fail(m));
            }
        }
        if triggers.frame.due(done) {
            run.frame();
        }
        longest_block = longest_block.max(block_started.elapsed());
        if done == sweeps {
            break;
        }
        let halt = run.control.halt(longest_block);
        run.checkpoint_if_due(triggers.checkpoint.due(done) || halt.is_some())?;
        if let Some(h) = halt {
            return Err(run.stop(h));
        }
    }
    run.finish(sampled_here)
}

impl<'a> Blocks<'a> {
    fn new(
        spec: &'a RunSpec,
        opts: &'a RunOptions,
        info: &'a RunInfo,
        ens: Box<dyn Ensemble>,
        writer: Writer,
        c: Counters,
    ) -> Blocks<'a> {
        let started = Instant::now();
        Blocks {
            spec,
            opts,
            info,
            ens,
            writer,
            progress: Reporter::new(opts.progress, c.done, spec.sweeps),
            c,
            started,
            control: Control {
                limit: opts.max_hours.map(|h| TimeLimit::new(h, started)),
            },
            last_checkpoint: started,
            chunks: control::Chunks::default(),
        }
    }

    fn cp_path(&self) -> PathBuf {
        self.spec.recording.checkpoint.clone()
    }

    /// A fresh run's sample, frame and checkpoint of sweep 0: from the first moment on
    /// there is something to resume from, and a checkpoint that cannot be written is
    /// found here, not hours later.
    fn first_records(&mut self) -> Result<(), String> {
        let s = self.take_sample();
        self.writer.sample(s);
        self.writer.frame(self.ens.frame(0));
        self.c.samples = 1;
        self.c.frames = 1;
        self.writer
            .checkpoint_sync(self.checkpoint(), self.cp_path())?;
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// A run that could not write its first checkpoint: its file removed.
    fn discard(self, why: String) -> RunError {
        let _ = self.writer.discard();
        RunError::Failed(why)
    }

    /// A run stopped by a failure `why`: the file marked failed, with the reason.
    fn fail(self, why: String) -> RunError {
        self.writer.fail(&why);
        RunError::Failed(why)
    }

    /// Sweeps up to sweep `next`, in chunks of whole sweeps (control::Chunks), so that
    /// an interrupt stops the run at the end of the chunk under way, with a checkpoint
    /// of that sweep (which continues the block bitwise, as a whole one would).
    fn sweep_to(&mut self, next: u64) -> Result<(), Halt> {
        while self.c.done < next {
            let count = self.chunks.next(next - self.c.done);
            let t = Instant::now();
            self.ens.run_block(self.c.done, count, &self.spec.plan);
            self.chunks.record(count, t.elapsed());
            self.c.done += count;
            if let Some(from) = self.ens.take_lineage() {
                // A resampling moved replicas between slots: each slot's counters at the
                // last sample are its parent's (a clone carries its parent's counters),
                // so that the next sample's acceptance is this replica's own and a
                // checkpoint never holds counters above a chain's.
                self.c.last_stats = from.iter().map(|&p| self.c.last_stats[p]).collect();
            }
            crate::os::fault::kill_point("chunk");
            if self.c.done < next && control::stop_requested() {
                self.writer.checkpoint(self.checkpoint(), self.cp_path());
                return Err(Halt::Interrupt);
            }
        }
        Ok(())
    }

    /// Stops at once on a failed write: the file and the last good checkpoint stay as
    /// they were.
    fn check_writer(&mut self) -> Result<(), RunError> {
        match self.writer.failure() {
            None => Ok(()),
            Some(m) => {
                self.progress.finish();
                Err(RunError::Failed(m))
            }
        }
    }

    /// Tempering's exchange of configurations between neighbouring slots.
    fn exchange(&mut self, done: u64) {
        if self.ens.slots() < 2 {
            return;
        }
        let ladder = match self.spec.engine {
            EngineSpec::Tempering {
                adapt_until: Some(burnin),
            } if done <= burnin => {
                if done + self.spec.exchange_every > burnin {
                    // Frozen from here on: the statistics describe the final ladder.
                    LadderStep::AdaptAndFreeze
                } else {
                    LadderStep::Adapt
                }
            }
            _ => LadderStep::Keep,
        };
        self.ens.exchange(&self.spec.plan, done - 1, ladder);
    }

    /// The end of a stage of `[sampler.step_adapt]`: the next stage's step.
    fn adapt_steps(&mut self) {
        if let Some(a) = self.spec.step_adapt {
            self.ens.adapt_steps(a.target);
        }
    }

    /// A sample of every slot; `on_grid`: at a multiple of `sample_every` (else the
    /// end of sampling's extra sample). Never lets a NaN or an infinity propagate: Err
    /// says where one appeared, and the run stops and keeps its last good checkpoint.
    fn sample(&mut self, on_grid: bool) -> Result<(), String> {
        let done = self.c.done;
        let s = self.take_sample();
        if let Some(slot) = s.energies.iter().position(|e| !e.total().is_finite()) {
            let (term, vertex) = self.ens.diagnose_non_finite(slot).unwrap_or(("total", 0));
            self.progress.finish();
            let msg = format!(
                "{}: non-finite energy at sweep {done} in slot {slot}: term `{term}`, vertex {vertex}; \
                 the last good checkpoint is {}",
                self.opts.output.display(),
                self.spec.recording.checkpoint.display()
            );
            return Err(msg);
        }
        self.progress
            .update(done, &s, self.ens.n_vertices(), self.started);
        self.writer.sample(s);
        self.c.samples += 1;
        if !on_grid {
            self.c.extra_samples += 1;
        }
        Ok(())
    }

    fn frame(&mut self) {
        self.writer.frame(self.ens.frame(self.c.done));
        self.c.frames += 1;
    }

    /// SIGUSR1's checkpoint, on disk before the run goes on (so the line that says so
    /// tells the truth); or, when `due` (its period, or a stop to come) or
    /// `checkpoint_seconds` passed, one handed to the writer.
    fn checkpoint_if_due(&mut self, due: bool) -> Result<(), RunError> {
        let rec = &self.spec.recording;
        if control::take_checkpoint_request() {
            self.writer
                .checkpoint_sync(self.checkpoint(), self.cp_path())
                .map_err(RunError::Failed)?;
            self.last_checkpoint = Instant::now();
            if self.opts.progress != Progress::Quiet {
                log_line(&format!(
                    "SIGUSR1: checkpoint of sweep {} written to {}",
                    self.c.done,
                    rec.checkpoint.display()
                ));
            }
        } else if due
            || rec
                .checkpoint_seconds
                .is_some_and(|t| self.last_checkpoint.elapsed().as_secs_f64() >= t)
        {
            self.writer.checkpoint(self.checkpoint(), self.cp_path());
            self.last_checkpoint = Instant::now();
        }
        Ok(())
    }

    /// A stop before the end: the file marked interrupted (its last checkpoint was
    /// sent before) and the error that says why.
    fn stop(self, h: Halt) -> RunError {
        self.progress.finish();
        let cp_path = self.cp_path();
        super::halted(h, self.writer, self.opts, cp_path, self.c.done)
    }

    /// One sample: every slot's fresh energy, drift and acceptance since the last one.
    fn take_sample(&mut self) -> Sample {
        super::take_sample(
            self.ens.as_mut(),
            self.spec,
            &mut self.c,
            self.info.hmc,
            self.info.step_adapt,
        )
    }

    fn checkpoint(&self) -> Checkpoint {
        let st = self.ens.state();
        let c = &self.c;
        Checkpoint {
            format: checkpoint::FORMAT.into(),
            format_version: checkpoint::FORMAT_VERSION,
            scene: self.info.scene_toml.clone(),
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
            wall_seconds: c.wall_before + self.started.elapsed().as_secs_f64(),
        }
    }

    /// The end of sampling (checkpointed: what a stop in the quench resumes from, and
    /// what `--extend` continues), the quench of every slot and of the best
    /// configuration, and the final records.
    fn finish(mut self, sampled_here: bool) -> Result<RunSummary, RunError> {
        let spec = self.spec;
        let opts = self.opts;
        let cp_path = self.cp_path();
        self.progress.finish();
        if sampled_here {
            self.writer
                .checkpoint_sync(self.checkpoint(), cp_path.clone())
                .map_err(RunError::Failed)?;
        }
        let _ = control::take_checkpoint_request();
        let done = self.c.done;
        let mut best = self.c.best.take();
        crate::os::fault::kill_point("sampled");
        let mut ens = self.ens;
        let writer = self.writer;
        // Every slot's configuration relaxed to its local minimum, in parallel (each
        // quench is deterministic on its own), and a copy of the best one.
        let (quench, best_quench) = match &spec.quench {
            Some(q) => {
                // A process that started at the quench always finishes it (a chain of
                // time-limited jobs ends); an interrupt stops it in any case.
                let limit = Control {
                    limit: self.control.limit.filter(|_| sampled_here),
                };
                if let Some(h) = limit.halt(Duration::ZERO) {
                    return Err(super::halted(h, writer, opts, cp_path, done));
                }
                match super::quench::quench_stage(
                    ens.as_mut(),
                    best.as_ref(),
                    q,
                    opts.progress,
                    limit,
                ) {
                    Ok((q, b)) => (Some(q), b),
                    Err(h) => return Err(super::halted(h, writer, opts, cp_path, done)),
                }
            }
            None => (None, None),
        };
        if control::take_checkpoint_request() && opts.progress != Progress::Quiet {
            log_line(&format!(
                "SIGUSR1 in the quench: the checkpoint of the end of sampling (sweep {done}) is {}",
                cp_path.display()
            ));
        }
        let f = ens.frame(done);
        let end = ens.ending();
        let energies = end.energies;
        let best = best.take().map(|b| {
            let lowest_final = energies[..spec.target_slots()]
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
        let c = &self.c;
        let wall = c.wall_before + self.started.elapsed().as_secs_f64();
        let temperatures = ens.temperatures(&spec.plan, done.saturating_sub(1));
        let stats = end.exchange;
        let tempering = spec.tempering();
        let keep = opts.keep_final_checkpoint && spec.extendable && cp_path.exists();
        let summary = RunSummary {
            output: opts.output.clone(),
            n_vertices: ens.n_vertices(),
            terms: ens.term_names(),
            sweeps: spec.sweeps,
            final_energies: energies.clone(),
            final_temperatures: temperatures.clone(),
            acceptance: end.acceptance,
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
            moves_per_second: end.moves as f64 / wall,
            kept_checkpoint: keep.then(|| cp_path.clone()),
        };
        control::set_finishing(true);
        let finished = writer.finish(Final {
            step: done,
            positions: f.positions,
            types: f.types,
            temperature: temperatures,
            energies,
            replica: end.replica_in_slot.iter().map(|&x| x as i32).collect(),
            exchange: if tempering { stats } else { None },
            exchange_every: spec.exchange_every,
            ladder: end.ladder,
            quench,
            wall_seconds: wall,
            threads: rayon::current_num_threads(),
            best,
            population: end.population,
        });
        control::set_finishing(false);
        // The writer's errors already name the file, the cause and the last good
        // checkpoint.
        finished.map_err(|e| RunError::Failed(e.to_string()))?;
        // The run is whole: its checkpoint has nothing left to continue, unless
        // `--extend` can continue it at constant temperature.
        if !keep && cp_path.exists() {
            let _ = std::fs::remove_file(&cp_path);
        }
        Ok(summary)
    }
}
