//! The commands of the `vesica` binary, one function each, over the library. `main.rs`
//! only parses the command line and maps the result to an exit code.

mod energy;
mod help;
mod info;
mod mesh;
mod run;

use std::path::Path;
use std::process::ExitCode;

pub use energy::{check_energy, recompute};
pub use help::{completions, man};
pub use info::{gather as gather_info, info, Info};
pub use mesh::describe_mesh;
pub use run::{
    catch_signals, check_max_hours, ignore_usr1_until_caught, max_threads, print_summary, resume,
    run, set_threads, ResumeArgs, RunArgs, MAX_THREADS_PER_CORE,
};

use crate::error::{InputError, RunError};

/// Further tries of an export of a run being written, 200 ms apart.
const LIVE_RETRIES: u32 = 4;

/// `vesica export`: writes the files and prints their names.
pub fn export(
    file: &Path,
    format: crate::export::Format,
    output: &Path,
    (slot, frame, all_frames): (usize, Option<i64>, bool),
    opts: crate::export::Options,
    force: bool,
) -> Result<ExitCode, RunError> {
    // A run being written exports as of its last flush (format::reader, live files). A read
    // of such a file can land on the writer's flush and fail (docs/format.md, "Reading a
    // live run"): tried again, it sees the file as of that flush. A failed try writes
    // nothing.
    let mut tries = 0;
    let written = loop {
        match crate::export::export_with(file, format, output, slot, frame, all_frames, force, opts)
        {
            Ok(w) => break w,
            Err(_) if tries < LIVE_RETRIES && crate::os::lock::holder(file).is_some() => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
            Err(e) => return Err(e.into()),
        }
    };
    for w in &written {
        println!("{}", w.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `vesica analyze`: measures a slot, prints the report (text or JSON), stores it.
pub fn analyze(file: &Path, slot: usize, json: bool, write: bool) -> Result<ExitCode, RunError> {
    // A live run has no final state to analyse (the reader says so); /analysis is
    // never written into a file that a writer holds (io::analysis).
    let report = crate::format::analysis::analyze_file(file, slot, write)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("a report serialises")
        );
    } else {
        println!("{report}");
    }
    Ok(ExitCode::SUCCESS)
}

/// `vesica sweep`: every point of a sweep file (or one, or only their count).
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    file: &Path,
    output: &Path,
    task_index: Option<usize>,
    jobs: Option<usize>,
    force: bool,
    max_hours: Option<f64>,
    count: bool,
    quiet: bool,
) -> Result<ExitCode, RunError> {
    if count {
        println!("{}", crate::sweep::point_count(file)?);
        return Ok(ExitCode::SUCCESS);
    }
    check_max_hours(max_hours)?;
    catch_signals();
    // SIGUSR1: every running point checkpoints (not only the first to see the request).
    crate::sweep::catch_usr1();
    let jobs = jobs_in_range(jobs)?;
    let opts = crate::sweep::SweepOptions {
        task_index,
        jobs,
        force,
        max_hours,
        progress: if quiet {
            crate::driver::Progress::Quiet
        } else {
            crate::driver::Progress::Auto
        },
    };
    let report = crate::sweep::run_sweep_with(file, output, &opts)?;
    println!("{report}");
    Ok(ExitCode::SUCCESS)
}

/// `vesica sweep --estimate`: what the most demanding point needs, one line for a job
/// script: `points=N threads=T memory_mib=M` (T the most replicas of a point, M the
/// largest `spec::memory_estimate` of a point, in MiB rounded up).
pub fn sweep_estimate(file: &Path) -> Result<ExitCode, RunError> {
    let sweep = crate::sweep::open(file)?;
    let (mut threads, mut bytes) = (1u64, 0u64);
    for i in 0..sweep.len() {
        let sc = sweep.point(i)?.scene.scene;
        let n = crate::spec::vertex_count(sc.mesh.p, sc.mesh.q);
        threads = threads.max(sc.sampler.replicas as u64);
        bytes = bytes.max(crate::spec::memory_estimate(&sc, n));
    }
    println!(
        "points={} threads={threads} memory_mib={}",
        sweep.len(),
        bytes.div_ceil(1 << 20)
    );
    Ok(ExitCode::SUCCESS)
}

/// `sweep --jobs`: the cores by default, at most as many as `--threads` allows (each
/// job is a thread; far more only thrash, and a typo like 20000 would exhaust the
/// process table).
fn jobs_in_range(jobs: Option<usize>) -> Result<usize, InputError> {
    let most = run::max_threads();
    match jobs {
        // No more points at once than `--threads` (the global pool's size) allows.
        None => Ok((most / run::MAX_THREADS_PER_CORE).min(rayon::current_num_threads())),
        Some(j) if j > most => Err(InputError(format!(
            "--jobs: {j} is out of range: must be 1 to {most} ({} per core of the {} available)",
            run::MAX_THREADS_PER_CORE,
            most / run::MAX_THREADS_PER_CORE
        ))),
        Some(j) => Ok(j),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn sweep_jobs_default_to_the_cores_and_are_bounded_like_threads() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(super::jobs_in_range(None).unwrap(), cores);
        let most = super::run::max_threads();
        assert_eq!(super::jobs_in_range(Some(most)).unwrap(), most);
        let e = super::jobs_in_range(Some(most + 1))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!(
                "--jobs: {} is out of range: must be 1 to {most}",
                most + 1
            )),
            "{e}"
        );
    }
}
