//! `vesica run` and `vesica resume`: the thread pool, the signal handlers, the run, and
//! the summary printed at its end.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::driver::{self, default_output, Progress, ResumeOptions, RunOptions, RunSummary};
use crate::error::{InputError, RunError};

/// What `vesica run` was given.
pub struct RunArgs {
    pub scene: PathBuf,
    pub output: Option<PathBuf>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub set: Vec<String>,
    pub force: bool,
    pub quiet: bool,
    /// `--max-hours`: checkpoint and stop (exit 3) before this process has run so long.
    pub max_hours: Option<f64>,
}

/// What `vesica resume` was given.
pub struct ResumeArgs {
    pub output: PathBuf,
    pub threads: Option<usize>,
    pub quiet: bool,
    pub max_hours: Option<f64>,
    /// `--extend SWEEPS`.
    pub extend: Option<u64>,
}

/// `--max-hours H`: a finite number of hours > 0.
pub fn check_max_hours(h: Option<f64>) -> Result<(), InputError> {
    match h {
        Some(h) if !(h.is_finite() && h > 0.0) => Err(InputError(format!(
            "--max-hours: {} is out of range: must be a finite number of hours > 0",
            crate::scene::message::Num(h)
        ))),
        _ => Ok(()),
    }
}

fn progress(quiet: bool) -> Progress {
    if quiet {
        Progress::Quiet
    } else {
        Progress::Auto
    }
}

pub fn run(a: RunArgs) -> Result<ExitCode, RunError> {
    let mut set = a.set;
    if let Some(s) = a.seed {
        set.push(format!("seed={s}"));
    }
    check_max_hours(a.max_hours)?;
    let loaded = crate::scene::load(&a.scene, &set)?;
    set_threads(a.threads)?;
    catch_signals();
    let opts = RunOptions {
        output: a.output.unwrap_or_else(|| default_output(&a.scene)),
        force: a.force,
        progress: progress(a.quiet),
        max_hours: a.max_hours,
        keep_final_checkpoint: true,
    };
    let result = driver::run(&loaded, &opts);
    finish(&opts.output, result)
}

/// The summary of a complete run; the finish stage (driver) wrote its views.
fn finish(_output: &Path, result: Result<RunSummary, RunError>) -> Result<ExitCode, RunError> {
    let s = result?;
    print_summary(&s);
    Ok(ExitCode::SUCCESS)
}

pub fn resume(a: ResumeArgs) -> Result<ExitCode, RunError> {
    check_max_hours(a.max_hours)?;
    if a.extend == Some(0) {
        return Err(InputError("--extend: 0 is out of range: must be >= 1 sweep".into()).into());
    }
    if a.extend.is_none() && !driver::leftovers(&a.output, true).is_empty() {
        // Complete, but killed after its finish, before its checkpoint was removed or its
        // lock file released: tidy what is left.
        let removed = driver::tidy_complete(&a.output, true)?;
        let list: Vec<String> = removed.iter().map(|p| p.display().to_string()).collect();
        println!(
            "{}: already complete; removed {}, left by a kill after the run's finish",
            a.output.display(),
            list.join(" and ")
        );
        return Ok(ExitCode::SUCCESS);
    }
    set_threads(a.threads)?;
    catch_signals();
    let opts = ResumeOptions {
        progress: progress(a.quiet),
        max_hours: a.max_hours,
        extend: a.extend,
        keep_final_checkpoint: true,
    };
    let result = driver::resume_with(&a.output, &opts);
    finish(&a.output, result)
}

/// Threads beyond this many per core only add overhead (the output never depends on
/// the count); far beyond it, spawning them can exhaust the process table.
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The most `--threads` allows here: MAX_THREADS_PER_CORE x the cores this process may
/// use (std::thread::available_parallelism: the affinity mask and cgroup quota).
pub fn max_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()) * MAX_THREADS_PER_CORE
}

pub fn set_threads(threads: Option<usize>) -> Result<(), RunError> {
    if let Some(t) = threads {
        let most = max_threads();
        if t == 0 || t > most {
            return Err(InputError(format!(
                "--threads: {t} is out of range: must be 1 to {most} ({MAX_THREADS_PER_CORE} \
                 per core of the {} available)",
                most / MAX_THREADS_PER_CORE
            ))
            .into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| RunError::Failed(format!("thread pool: {e}")))?;
    }
    Ok(())
}

/// First SIGINT/SIGTERM: checkpoint at the next stop and exit 130; a second: exit now.
/// SIGUSR1: a checkpoint at the next block boundary, and the run goes on.
pub fn catch_signals() {
    let _ = ctrlc::set_handler(|| {
        if driver::request_stop() {
            driver::log_line("vesica: second interrupt, exiting without a new checkpoint");
            std::process::exit(130);
        }
        if driver::control::finishing() {
            driver::log_line(
                "vesica: interrupt while the final records are written: the run finishes \
                 them (it is then complete, exit 0); a second interrupt exits at once, \
                 leaving the checkpoint for `vesica resume`",
            );
        } else {
            driver::log_line(
                "vesica: interrupt: finishing the current sweep (or stopping the quench), \
                 then writing a checkpoint",
            );
        }
    });
    catch_usr1();
}

/// SIGUSR1 ignored from the first instruction of `main` until a run installs its handler
/// (`catch_signals`): its default action ends the process, so a request sent while a run
/// is still reading its scene would kill it. Commands without a run ignore it throughout.
pub fn ignore_usr1_until_caught() {
    // SAFETY: setting a signal's disposition to SIG_IGN; no handler runs.
    unsafe {
        libc::signal(libc::SIGUSR1, libc::SIG_IGN);
    }
}

extern "C" fn on_usr1(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    driver::request_checkpoint();
}

fn catch_usr1() {
    // SAFETY: a zeroed sigaction with a handler that only stores to an atomic; SA_RESTART
    // so that no system call of the run (HDF5's writes) fails with EINTR.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_usr1 as extern "C" fn(libc::c_int) as libc::sighandler_t;
        sa.sa_flags = libc::SA_RESTART;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGUSR1, &sa, std::ptr::null_mut());
    }
}

pub fn print_summary(s: &RunSummary) {
    let nv = s.n_vertices as f64;
    println!(
        "{}: {} sweeps of N = {} in {:.1} s ({:.2e} attempted displacements/s)",
        s.output.display(),
        s.sweeps,
        s.n_vertices,
        s.wall_seconds,
        s.moves_per_second
    );
    for (slot, (e, t)) in s
        .final_energies
        .iter()
        .zip(&s.final_temperatures)
        .enumerate()
    {
        let parts: Vec<String> = s
            .terms
            .iter()
            .filter_map(|t| {
                let k = crate::model::TERM_NAMES.iter().position(|n| n == t)?;
                Some(format!("{t} {:.6}", e.values()[k] / nv))
            })
            .collect();
        println!(
            "  slot {slot}: T = {t:.3e}  E/N = {:.8}  ({})",
            e.total() / nv,
            parts.join(", ")
        );
    }
    if !s.exchange_acceptance.is_empty() {
        let list = s
            .exchange_acceptance
            .iter()
            .map(|a| {
                if a.is_nan() {
                    "-".to_string()
                } else {
                    format!("{a:.2}")
                }
            })
            .collect::<Vec<_>>()
            .join(" ");
        let worst = s
            .exchange_acceptance
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, a)| !a.is_nan())
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((worst, acc)) => println!(
                "  exchange acceptance per pair: {list}; worst pair {worst}-{} at {acc:.3}; {} round trips",
                worst + 1,
                s.round_trips
            ),
            None => println!("  no exchange was attempted (sweeps < exchange_every?)"),
        }
    }
    if let Some(q) = &s.quench {
        for (slot, r) in q.iter().enumerate() {
            println!(
                "  quench slot {slot}: E/N {:.8} -> {:.8}, {}{}",
                r.energy_before.total() / nv,
                r.energy_after.total() / nv,
                crate::driver::describe_quench(r),
                if r.converged {
                    ""
                } else {
                    " (NOT at a minimum: raise sampler.quench_max_iterations)"
                }
            );
        }
    }
    if let Some(b) = s.best_total {
        println!(
            "  lowest energy of the run (best seen or final, quenched when asked): E/N = {:.8}",
            b / nv
        );
    }
    println!(
        "  largest relative energy drift between samples: {:.1e}",
        s.max_drift
    );
    if let Some(cp) = &s.kept_checkpoint {
        println!(
            "  kept {} (the end of sampling): `vesica resume {} --extend SWEEPS` continues the run",
            cp.display(),
            s.output.display()
        );
    }
}
