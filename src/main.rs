//! The `vesica` command line: a thin layer over the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vesica::mesh::Mesh;
use vesica::run::{default_output, resume, run, Progress, RunError, RunOptions};
use vesica::scene::InputError;

#[derive(Parser)]
#[command(
    name = "vesica",
    version,
    about = "Low-energy shapes of elastic crystalline vesicles"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (annealing or parallel tempering) and write an HDF5 file.
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Output file (default: the scene's name with .h5, in the working directory).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Seed (overrides the scene's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores). The output does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Override a scene value, e.g. --set material.fvk=3500 (repeatable).
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
        /// Overwrite an existing output file.
        #[arg(long)]
        force: bool,
        /// No progress output.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Continue an interrupted run from the checkpoint beside its output file.
    Resume {
        /// The run's output file (its checkpoint is OUT.h5.checkpoint unless the scene names another).
        output: PathBuf,
        /// Worker threads (default: all cores). The output does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        #[arg(short, long)]
        quiet: bool,
    },
    /// Recompute the final energies stored in an output file and compare.
    Energy { file: PathBuf },
    /// Write a configuration (or a whole trajectory) for ParaView, MeshLab or Blender.
    Export {
        /// A vesica output file.
        file: PathBuf,
        /// vtk (XML PolyData .vtp; a trajectory adds a .pvd ParaView opens as one animation) or ply.
        #[arg(long, value_enum)]
        format: vesica::io::export::Format,
        /// Output file (its extension may be left out).
        #[arg(short, long)]
        output: PathBuf,
        /// Temperature slot (0: the coldest).
        #[arg(long, default_value_t = 0)]
        slot: usize,
        /// A stored frame instead of the final state (negative counts from the end).
        #[arg(long, allow_hyphen_values = true)]
        frame: Option<i64>,
        /// Every stored frame of the slot, as a numbered series.
        #[arg(long)]
        all_frames: bool,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
    /// Measure the final shape of a slot (asphericity, defects, facets, ridges, shape
    /// class), print it and store it under /analysis in the file.
    Analyze {
        file: PathBuf,
        /// Temperature slot (0: the coldest).
        #[arg(long, default_value_t = 0)]
        slot: usize,
        /// Print JSON instead of the human summary.
        #[arg(long)]
        json: bool,
        /// Do not write /analysis into the file.
        #[arg(long)]
        no_write: bool,
    },
    /// Run a base scene over a grid (or list) of scene values: one output per point,
    /// skipping complete ones, and DIR/summary.csv + summary.h5 with each point's
    /// parameters, energies and shape class.
    Sweep {
        /// The sweep file (TOML: base, [grid] or [[points]], optional [set]).
        file: PathBuf,
        /// Output directory.
        #[arg(short, long)]
        output: PathBuf,
        /// Run only point I (a SLURM job-array task); the summary is written once all are complete.
        #[arg(long)]
        task_index: Option<usize>,
        /// Points run at the same time (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Re-run points whose complete output came from a different scene.
        #[arg(long)]
        force: bool,
        /// Only print the number of points (to size a job array).
        #[arg(long)]
        count: bool,
    },
    /// Describe the (p,q) icosadeltahedral triangulation.
    Mesh { p: u32, q: u32 },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // One line, like every other input error.
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("")
                .trim_start_matches("error: ");
            eprintln!("vesica: error: {first} (see vesica --help)");
            return ExitCode::from(2);
        }
    };
    match dispatch(cli) {
        Ok(code) => code,
        Err(RunError::Input(e)) => {
            // Messages from HDF5 can carry newlines: keep the promise of one line.
            eprintln!("vesica: error: {}", e.to_string().replace('\n', " "));
            ExitCode::from(2)
        }
        Err(RunError::Failed(e)) => {
            eprintln!("vesica: failed: {e}");
            ExitCode::from(1)
        }
        Err(e @ RunError::Interrupted { .. }) => {
            eprintln!("vesica: {e}");
            ExitCode::from(130)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode, RunError> {
    match cli.command {
        Command::Run {
            scene,
            output,
            seed,
            threads,
            mut set,
            force,
            quiet,
        } => {
            if let Some(s) = seed {
                set.push(format!("seed={s}"));
            }
            let loaded = vesica::scene::load(&scene, &set)?;
            set_threads(threads)?;
            catch_signals();
            let opts = RunOptions {
                output: output.unwrap_or_else(|| default_output(&scene)),
                force,
                progress: if quiet {
                    Progress::Quiet
                } else {
                    Progress::Auto
                },
            };
            let s = run(&loaded, &opts)?;
            print_summary(&s);
            Ok(ExitCode::SUCCESS)
        }
        Command::Resume {
            output,
            threads,
            quiet,
        } => {
            set_threads(threads)?;
            catch_signals();
            let s = resume(
                &output,
                if quiet {
                    Progress::Quiet
                } else {
                    Progress::Auto
                },
            )?;
            print_summary(&s);
            Ok(ExitCode::SUCCESS)
        }
        Command::Export {
            file,
            format,
            output,
            slot,
            frame,
            all_frames,
            force,
        } => {
            let written =
                vesica::io::export::export(&file, format, &output, slot, frame, all_frames, force)?;
            for w in &written {
                println!("{}", w.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Analyze {
            file,
            slot,
            json,
            no_write,
        } => {
            let report = vesica::io::analysis::analyze_file(&file, slot, !no_write)?;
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
        Command::Sweep {
            file,
            output,
            task_index,
            jobs,
            force,
            count,
        } => {
            if count {
                println!("{}", vesica::sweep::point_count(&file)?);
                return Ok(ExitCode::SUCCESS);
            }
            catch_signals();
            let jobs =
                jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let report = vesica::sweep::run_sweep(&file, &output, task_index, jobs, force)?;
            println!("{report}");
            Ok(ExitCode::SUCCESS)
        }
        Command::Energy { file } => vesica::io::reader::check_energy(&file),
        Command::Mesh { p, q } => {
            if p == 0 && q == 0 {
                return Err(InputError("vesica mesh: p and q must not both be 0".into()).into());
            }
            if p as u64 + q as u64 > 200 {
                return Err(InputError("vesica mesh: p + q must be at most 200".into()).into());
            }
            let m = Mesh::icosadeltahedron(p, q);
            let l: Vec<f64> = m
                .edges
                .iter()
                .map(|e| (m.positions[e[0] as usize] - m.positions[e[1] as usize]).norm())
                .collect();
            let mean = l.iter().sum::<f64>() / l.len() as f64;
            let sd = (l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / l.len() as f64).sqrt();
            let (lo, hi) = l
                .iter()
                .fold((f64::INFINITY, 0.0f64), |a, &x| (a.0.min(x), a.1.max(x)));
            let t = p * p + p * q + q * q;
            println!(
                "({p},{q}) icosadeltahedron, T = {t}{}",
                if p != q && p > 0 && q > 0 {
                    " (chiral)"
                } else {
                    ""
                }
            );
            println!(
                "N = {}  F = {}  E = {}",
                m.n_vertices(),
                m.triangles.len(),
                m.edges.len()
            );
            println!(
                "R = {:.6} (mean vertex radius, mean edge length 1)",
                m.radius
            );
            println!(
                "edge length: min {lo:.6}  max {hi:.6}  sd {sd:.6}  max/min {:.4}",
                hi / lo
            );
            println!(
                "five-fold defects: {}",
                m.defects
                    .iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn set_threads(threads: Option<usize>) -> Result<(), RunError> {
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
fn catch_signals() {
    let _ = ctrlc::set_handler(|| {
        if vesica::run::request_stop() {
            eprintln!("vesica: second interrupt, exiting without a new checkpoint");
            std::process::exit(130);
        }
        eprintln!("vesica: interrupt: finishing the current block, then writing a checkpoint");
    });
}

fn print_summary(s: &vesica::run::RunSummary) {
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
            .map(|t| {
                let k = vesica::model::TERM_NAMES
                    .iter()
                    .position(|n| n == t)
                    .unwrap();
                format!("{t} {:.6}", e.values()[k] / nv)
            })
            .collect();
        println!(
            "  slot {slot}: T = {t:.3e}  E/N = {:.8}  ({})",
            e.total() / nv,
            parts.join(", ")
        );
    }
    if !s.exchange_acceptance.is_empty() {
        let tried: Vec<(usize, f64)> = s
            .exchange_acceptance
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, a)| !a.is_nan())
            .collect();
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
        match tried.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
            Some(&(worst, acc)) => println!(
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
    println!(
        "  largest relative energy drift between samples: {:.1e}",
        s.max_drift
    );
}
