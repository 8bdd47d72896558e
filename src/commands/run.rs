//! `vesica run` and `vesica resume`: the thread pool, the signal handler, the run, and
//! the summary printed at its end.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::driver::{self, default_output, Progress, RunOptions, RunSummary};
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
    let loaded = crate::scene::load(&a.scene, &set)?;
    set_threads(a.threads)?;
    catch_signals();
    let opts = RunOptions {
        output: a.output.unwrap_or_else(|| default_output(&a.scene)),
        force: a.force,
        progress: progress(a.quiet),
    };
    let result = driver::run(&loaded, &opts);
    finish(&opts.output, result)
}

/// The views beside a run's file: an H5MD view inside it once complete, and an XDMF
/// description for ParaView beside it once complete or interrupted. Neither is part of
/// the run's result: a failure to write them is a warning.
fn finish(output: &Path, result: Result<RunSummary, RunError>) -> Result<ExitCode, RunError> {
    let complete = result.is_ok();
    if complete || matches!(result, Err(RunError::Interrupted { .. })) {
        if complete {
            let view =
                hdf5::File::open_rw(output).and_then(|f| crate::io::h5md::add_h5md_view(&f, None));
            if let Err(e) = view {
                eprintln!("vesica: warning: {}: no H5MD view: {e}", output.display());
            }
        }
        let xdmf = crate::io::xdmf::xdmf_path(output);
        if let Err(e) = crate::io::xdmf::write_xdmf(output, &xdmf) {
            eprintln!(
                "vesica: warning: {}: no XDMF description: {e}",
                xdmf.display()
            );
        }
    }
    let s = result?;
    print_summary(&s);
    Ok(ExitCode::SUCCESS)
}

pub fn resume(output: PathBuf, threads: Option<usize>, quiet: bool) -> Result<ExitCode, RunError> {
    set_threads(threads)?;
    catch_signals();
    let result = driver::resume(&output, progress(quiet));
    finish(&output, result)
}

pub fn set_threads(threads: Option<usize>) -> Result<(), RunError> {
    if let Some(t) = threads {
        if t == 0 {
            return Err(InputError("--threads: must be >= 1".into()).into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| RunError::Failed(format!("thread pool: {e}")))?;
    }
    Ok(())
}

/// First SIGINT/SIGTERM: checkpoint at the next stop and exit 130; a second: exit now.
pub fn catch_signals() {
    let _ = ctrlc::set_handler(|| {
        if driver::request_stop() {
            eprintln!("vesica: second interrupt, exiting without a new checkpoint");
            std::process::exit(130);
        }
        eprintln!("vesica: interrupt: finishing the current block, then writing a checkpoint");
    });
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
                "  quench slot {slot}: E/N {:.8} -> {:.8}, max force {:.1e} after {} FIRE steps{}",
                r.energy_before.total() / nv,
                r.energy_after.total() / nv,
                r.max_force,
                r.iterations,
                if r.converged {
                    ""
                } else {
                    " (NOT converged: raise sampler.quench_max_iterations)"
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
}
