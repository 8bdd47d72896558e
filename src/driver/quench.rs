//! The final quench as a stage of the run: every slot relaxed by FIRE (in parallel) and a
//! copy of the best configuration, with progress on stderr (a bar on a terminal,
//! timestamped lines otherwise) and the stops of its [`Control`] (SIGINT/SIGTERM; the
//! time limit only when this process has sampled: a process resumed at its quench
//! always finishes it, so that a chain of time-limited jobs ends). A stopped quench changes nothing: the checkpoint of
//! the end of sampling, written before it, makes `vesica resume` redo it exactly.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use super::control::{Control, Halt};
use super::{log_line, Ensemble, Progress};
use crate::format::best::Best;
use crate::minimize::{QuenchOptions, QuenchReport};

/// Seconds between the heartbeat lines of a long quench (log mode).
const HEARTBEAT: Duration = Duration::from_secs(30);
/// How often the progress bar is redrawn.
const TICK: Duration = Duration::from_millis(200);

const RUNNING: u8 = 0;
const CONVERGED: u8 = 1;
const NOT_CONVERGED: u8 = 2;
const STOPPED: u8 = 3;

/// Shared by the quench jobs (slot 0, 1, ..., then the best copy) and the reporter:
/// each job's steps (FIRE steps or L-BFGS evaluations) and largest force so far, and its state.
pub struct QuenchWatch {
    steps: Vec<AtomicU64>,
    force: Vec<AtomicU64>,
    state: Vec<AtomicU8>,
    control: Control,
    /// 0, or 1 + the `Halt` that stopped it.
    halted: AtomicU8,
    log: bool,
    names: Vec<String>,
}

impl QuenchWatch {
    fn new(names: Vec<String>, control: Control, log: bool) -> QuenchWatch {
        let k = names.len();
        QuenchWatch {
            steps: (0..k).map(|_| AtomicU64::new(0)).collect(),
            force: (0..k).map(|_| AtomicU64::new(f64::NAN.to_bits())).collect(),
            state: (0..k).map(|_| AtomicU8::new(RUNNING)).collect(),
            control,
            halted: AtomicU8::new(0),
            log,
            names,
        }
    }

    /// After each step of job `job`: records its progress; false asks it to stop.
    pub fn observe(&self, job: usize, steps: u64, max_force: f64) -> bool {
        self.steps[job].store(steps, Ordering::Relaxed);
        self.force[job].store(max_force.to_bits(), Ordering::Relaxed);
        match self.control.halt(Duration::ZERO) {
            None => true,
            Some(h) => {
                let code = 1 + h as u8;
                let _ = self
                    .halted
                    .compare_exchange(0, code, Ordering::SeqCst, Ordering::SeqCst);
                false
            }
        }
    }

    /// Job `job` has ended: with its report, or stopped (None).
    pub fn finished(&self, job: usize, report: Option<&QuenchReport>) {
        let state = match report {
            None => STOPPED,
            Some(r) if r.converged => CONVERGED,
            Some(_) => NOT_CONVERGED,
        };
        self.state[job].store(state, Ordering::SeqCst);
        if let (true, Some(r)) = (self.log, report) {
            log_line(&format!(
                "quench {}: {}",
                self.names[job],
                describe_quench(r)
            ));
        }
    }

    fn halt(&self) -> Halt {
        match self.halted.load(Ordering::SeqCst) {
            2 => Halt::TimeLimit,
            _ => Halt::Interrupt,
        }
    }

    /// Jobs ended, and the largest step count and force among the running ones.
    fn summary(&self) -> (usize, u64, f64) {
        let mut done = 0;
        let (mut steps, mut force) = (0u64, 0.0f64);
        for j in 0..self.names.len() {
            if self.state[j].load(Ordering::Relaxed) != RUNNING {
                done += 1;
                continue;
            }
            steps = steps.max(self.steps[j].load(Ordering::Relaxed));
            let f = f64::from_bits(self.force[j].load(Ordering::Relaxed));
            if f.is_finite() {
                force = force.max(f);
            }
        }
        (done, steps, force)
    }
}

/// One line on how a quench ended: its stopping criterion, the measure that rule read,
/// and its cost.
pub fn describe_quench(r: &QuenchReport) -> String {
    use crate::minimize::StopCriterion as C;
    let why = match r.criterion {
        C::Force => format!("at a minimum (max force {:.1e})", r.max_subgradient),
        C::Subgradient => format!(
            "at a minimum (max subgradient {:.1e}; exact-law max force {:.1e})",
            r.max_subgradient, r.max_force
        ),
        C::Energy => format!(
            "at a minimum (energy no longer falls; max subgradient {:.1e})",
            r.max_subgradient
        ),
        C::Precision => format!(
            "at a minimum to floating-point precision (max subgradient {:.1e})",
            r.max_subgradient
        ),
        C::Cap => format!(
            "stopped at the iteration cap (max force {:.1e})",
            r.max_subgradient
        ),
    };
    let cost = if r.stages > 1 {
        format!(
            "{} gradient evaluations in {} smoothing stages",
            r.iterations, r.stages
        )
    } else {
        format!("{} steps", r.iterations)
    };
    format!("{why}, {cost}")
}

/// The quench's results: one report per slot, and the best configuration's quenched copy.
pub(super) type Quenched = (Vec<QuenchReport>, Option<(QuenchReport, Vec<[f64; 3]>)>);

/// Quenches every slot and a copy of `best`; Err if `control` stopped it (nothing
/// changed).
pub(super) fn quench_stage(
    ens: &mut dyn Ensemble,
    best: Option<&Best>,
    opts: &QuenchOptions,
    progress: Progress,
    control: Control,
) -> Result<Quenched, Halt> {
    let slots = ens.slots();
    let mut names: Vec<String> = (0..slots).map(|s| format!("slot {s}")).collect();
    if best.is_some() {
        names.push("best".into());
    }
    let jobs = names.len();
    let shown = progress != Progress::Quiet;
    let bar = (shown && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(jobs as u64);
        b.set_style(
            ProgressStyle::with_template("quench {bar:20} {pos}/{len}  {msg}  {elapsed}")
                .expect("template"),
        );
        b
    });
    let log = shown && bar.is_none();
    if log {
        log_line(&format!(
            "quench: {slots} configuration{}{} by {} to max force <= {:e}, at most {} steps each",
            if slots == 1 { "" } else { "s" },
            if best.is_some() { " and the best" } else { "" },
            match opts.method {
                crate::minimize::QuenchMethod::Fire => "FIRE",
                crate::minimize::QuenchMethod::Lbfgs => "L-BFGS",
            },
            opts.force_tolerance,
            opts.max_iterations
        ));
    }
    let watch = QuenchWatch::new(names, control, log);
    let (tx, rx) = crossbeam_channel::bounded::<()>(0);
    let result = std::thread::scope(|scope| {
        let w = &watch;
        let bar = bar.as_ref();
        scope.spawn(move || report(w, bar, log, &rx, opts.force_tolerance));
        let out = ens.quench(opts, &watch, best).ok_or_else(|| watch.halt());
        drop(tx);
        out
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    result
}

/// The reporter thread: redraws the bar, or prints a heartbeat line in log mode, until
/// the channel closes.
fn report(
    w: &QuenchWatch,
    bar: Option<&ProgressBar>,
    log: bool,
    rx: &crossbeam_channel::Receiver<()>,
    tol: f64,
) {
    let mut last_line = Instant::now();
    while let Err(crossbeam_channel::RecvTimeoutError::Timeout) = rx.recv_timeout(TICK) {
        let (done, steps, force) = w.summary();
        let msg = format!("step {steps}, max force {force:.1e} (to {tol:.0e})");
        if let Some(b) = bar {
            b.set_position(done as u64);
            b.set_message(msg);
        } else if log && last_line.elapsed() >= HEARTBEAT {
            last_line = Instant::now();
            log_line(&format!(
                "quench: {done}/{} done; the others at {msg}",
                w.names.len()
            ));
        }
    }
}
