//! The `vesica` command line: a thin layer over the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

use vesica::commands::{self, ResumeArgs, RunArgs};
use vesica::error::{RunError, EXIT_TIME_LIMIT};
// Printing that never panics on a closed pipe (src/console.rs), shadowing std's.
use vesica::eprintln;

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
    /// Run a scene (annealing, parallel tempering or population annealing, then the quench if
    /// asked) and write an HDF5 file.
    #[command(after_help = RUN_EXAMPLES)]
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
        /// Checkpoint and stop (exit 3) before this process has run H hours (at 99% of H).
        #[arg(long, value_name = "H")]
        max_hours: Option<f64>,
    },
    /// Continue an interrupted run from the checkpoint beside its output file.
    #[command(after_help = RESUME_EXAMPLES)]
    Resume {
        /// The run's output file (its checkpoint is OUT.h5.checkpoint unless the scene names another).
        output: PathBuf,
        /// Worker threads (default: all cores). The output does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress output.
        #[arg(short, long)]
        quiet: bool,
        /// Checkpoint and stop (exit 3) before this process has run H hours (at 99% of H).
        #[arg(long, value_name = "H")]
        max_hours: Option<f64>,
        /// Continue a complete run at constant temperature for SWEEPS more sweeps.
        #[arg(long, value_name = "SWEEPS")]
        extend: Option<u64>,
    },
    /// Recompute the final energies stored in an output file and compare.
    #[command(after_help = ENERGY_EXAMPLES)]
    Energy {
        /// A complete vesica output file.
        file: PathBuf,
    },
    /// Write a configuration (or a whole trajectory) for ParaView, MeshLab, Blender, ASE or OVITO.
    #[command(after_help = EXPORT_EXAMPLES)]
    Export {
        /// A vesica output file.
        file: PathBuf,
        /// vtk (.vtp XML PolyData, the default; .vtu XML UnstructuredGrid; .vtk legacy; a
        /// trajectory of .vtp/.vtu adds a .pvd), ply (with vertex colours), xyz (extended
        /// XYZ for ASE and OVITO; all frames in one file) or xdmf (describes the whole run,
        /// pointing into the HDF5 file).
        #[arg(long, value_enum)]
        format: vesica::export::Format,
        /// Output file (its extension may be left out).
        #[arg(short, long)]
        output: PathBuf,
        /// Temperature slot (0: the coldest).
        #[arg(long, default_value_t = 0)]
        slot: usize,
        /// A stored frame instead of the final state (negative counts from the end).
        #[arg(long, allow_hyphen_values = true)]
        frame: Option<i64>,
        /// Every stored frame of the slot, as a numbered series (xyz: all in one file).
        #[arg(long)]
        all_frames: bool,
        /// How numbers are stored: binary (the default for .vtp, .vtu, .ply), base64
        /// (.vtp/.vtu appended data as text) or ascii (the only one for .vtk and .xyz).
        #[arg(long, value_enum)]
        encoding: Option<vesica::export::Encoding>,
        /// zlib-compress the arrays of a binary or base64 .vtp/.vtu.
        #[arg(long)]
        compress: bool,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
    /// Measure the final shape of a slot (asphericity, defects, facets, ridges, shape
    /// class), print it and store it under /analysis in the file.
    #[command(after_help = ANALYZE_EXAMPLES)]
    Analyze {
        /// A complete vesica output file.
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
    #[command(after_help = SWEEP_EXAMPLES)]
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
        /// Also re-run the points whose complete output was made by another scene (the sweep
        /// file or its base scene changed); complete points of the same scene are still
        /// skipped and interrupted ones resumed.
        #[arg(long)]
        force: bool,
        /// Stop before this job has run H hours: running points checkpoint, no new point
        /// starts, exit code 3; the same command continues (a SLURM job's time limit).
        #[arg(long, value_name = "H")]
        max_hours: Option<f64>,
        /// Only print the number of points (to size a job array).
        #[arg(long)]
        count: bool,
        /// Only print what one point needs, as `points=N threads=T memory_mib=M`: T the
        /// most replicas of a point (the threads it can use), M the largest point's memory
        /// estimate in MiB (to size a job array's tasks: scripts/slurm_sweep.sh).
        #[arg(long, conflicts_with = "count")]
        estimate: bool,
        /// Worker threads, shared by the points running at once (default: all cores). The
        /// output does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress lines on stderr.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Describe the (p,q) icosadeltahedral triangulation.
    #[command(after_help = MESH_EXAMPLES)]
    Mesh {
        /// First Caspar-Klug index.
        p: u32,
        /// Second Caspar-Klug index (p + q <= 200).
        q: u32,
    },
    /// Summarise a run's file: scene, status, progress, energies, shape class, provenance,
    /// and how to continue it.
    #[command(after_help = INFO_EXAMPLES)]
    Info {
        /// A vesica output file (complete, interrupted or killed).
        file: PathBuf,
        /// Print JSON (for scripts) instead of the human summary.
        #[arg(long)]
        json: bool,
    },
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    #[command(after_help = COMPLETIONS_EXAMPLES)]
    Completions {
        /// The shell to complete for.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff) of vesica or of one command, or write them all.
    #[command(after_help = MAN_EXAMPLES)]
    Man {
        /// A command (run, resume, ...): its page instead of the main one.
        command: Option<String>,
        /// Write every page (vesica.1, vesica-run.1, ...) into this existing directory
        /// instead, replacing earlier pages of the same names.
        #[arg(long, value_name = "DIR", conflicts_with = "command")]
        dir: Option<PathBuf>,
    },
}

const RUN_EXAMPLES: &str = "Examples:
  vesica run runs/quickstart.toml -o quick.h5
  vesica run runs/quickstart.toml -o gamma170.h5 --set material.fvk=170 --seed 7
  vesica run runs/tempering.toml --threads 2 -q

Exit codes: 0 complete, 1 failed while running, 2 bad input (nothing written),
3 stopped by --max-hours, 130 interrupted (both wrote a checkpoint: continue with
vesica resume).";

const RESUME_EXAMPLES: &str = "Examples:
  vesica resume quick.h5
  vesica resume quick.h5 --threads 1 -q

The result is bitwise identical to an uninterrupted run. `vesica info OUT.h5` says
whether a file can be resumed.";

const ENERGY_EXAMPLES: &str = "Examples:
  vesica energy quick.h5

Exit code 1 if a stored energy differs from its recomputation.";

const EXPORT_EXAMPLES: &str = "Examples:
  vesica export quick.h5 --format vtk -o quick.vtp
  vesica export quick.h5 --format vtk -o quick.vtu --frame -1
  vesica export quick.h5 --format vtk -o traj --all-frames
  vesica export quick.h5 --format ply -o quick.ply --slot 0
  vesica export quick.h5 --format xdmf -o quick.xdmf";

const ANALYZE_EXAMPLES: &str = "Examples:
  vesica analyze quick.h5
  vesica analyze quick.h5 --slot 1 --json --no-write";

const SWEEP_EXAMPLES: &str = "Examples:
  vesica sweep runs/fig6_sweep.toml -o fig6 --count
  vesica sweep runs/fig6_sweep.toml -o fig6 --jobs 2
  vesica sweep runs/fig6_sweep.toml -o fig6 --task-index $SLURM_ARRAY_TASK_ID

On a cluster: scripts/slurm_sweep.sh sizes a job array with --count.";

const MESH_EXAMPLES: &str = "Examples:
  vesica mesh 12 3
  vesica mesh 18 10";

const INFO_EXAMPLES: &str = "Examples:
  vesica info quick.h5
  vesica info quick.h5 --json | python3 -m json.tool";

const COMPLETIONS_EXAMPLES: &str = "Examples:
  vesica completions bash > ~/.local/share/bash-completion/completions/vesica
  vesica completions zsh > ~/.zfunc/_vesica
  vesica completions fish > ~/.config/fish/completions/vesica.fish";

const MAN_EXAMPLES: &str = "Examples:
  vesica man | man -l -
  vesica man run | man -l -
  vesica man --dir ~/.local/share/man/man1";

fn main() -> ExitCode {
    commands::ignore_usr1_until_caught();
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
            eprintln!("vesica: error: {}", one_line(&e));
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
        Err(e @ (RunError::TimeLimit { .. } | RunError::SweepTimeLimit { .. })) => {
            eprintln!("vesica: {e}");
            ExitCode::from(EXIT_TIME_LIMIT)
        }
    }
}

/// A clap error as one line, like every other input error, keeping what it names: clap
/// puts the missing arguments, the possible values, a similar argument or a tip on the
/// lines after its first ("the following required arguments were not provided:\n
/// --format <FORMAT>"), then the usage. All of it but the blank lines and the closing
/// "For more information" is kept, joined; the help to look at is the command's.
fn one_line(e: &clap::Error) -> String {
    let text = e.to_string();
    let mut parts: Vec<String> = Vec::new();
    let mut usage = None;
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with("For more information") {
            continue;
        }
        if let Some(u) = line.strip_prefix("Usage: ") {
            usage = Some(u.to_string());
            continue;
        }
        let line = line.trim_start_matches("error: ");
        // "[possible values: vtk, ply, xdmf]"
        let line = line
            .strip_prefix('[')
            .and_then(|l| l.strip_suffix(']'))
            .unwrap_or(line);
        let listed = parts.len() == 1 && parts[0].contains("were not provided:");
        match parts.last_mut() {
            // The list of missing arguments, one per line after the first.
            Some(last) if listed => {
                if !last.ends_with(':') {
                    last.push(',');
                }
                last.push(' ');
                last.push_str(line);
            }
            _ => parts.push(line.to_string()),
        }
    }
    let mut msg = parts.join("; ");
    // The command whose help to see: from the usage ("vesica export --format ..."), or
    // the first argument if it names a command.
    let command = match &usage {
        Some(u) => u
            .split_whitespace()
            .take_while(|w| !w.starts_with(['-', '<', '[']))
            .collect::<Vec<_>>()
            .join(" "),
        None => {
            let first = std::env::args().nth(1).unwrap_or_default();
            if Cli::command().find_subcommand(&first).is_some() {
                format!("vesica {first}")
            } else {
                "vesica".to_string()
            }
        }
    };
    match &usage {
        Some(u) => msg.push_str(&format!(" (usage: {u}; see {command} --help)")),
        None => msg.push_str(&format!(" (see {command} --help)")),
    }
    msg
}

fn dispatch(cli: Cli) -> Result<ExitCode, RunError> {
    match cli.command {
        Command::Run {
            scene,
            output,
            seed,
            threads,
            set,
            force,
            quiet,
            max_hours,
        } => commands::run(RunArgs {
            scene,
            output,
            seed,
            threads,
            set,
            force,
            quiet,
            max_hours,
        }),
        Command::Resume {
            output,
            threads,
            quiet,
            max_hours,
            extend,
        } => commands::resume(ResumeArgs {
            output,
            threads,
            quiet,
            max_hours,
            extend,
        }),
        Command::Export {
            file,
            format,
            output,
            slot,
            frame,
            all_frames,
            encoding,
            compress,
            force,
        } => commands::export(
            &file,
            format,
            &output,
            (slot, frame, all_frames),
            vesica::export::Options { encoding, compress },
            force,
        ),
        Command::Analyze {
            file,
            slot,
            json,
            no_write,
        } => commands::analyze(&file, slot, json, !no_write),
        Command::Sweep {
            file,
            output,
            task_index,
            jobs,
            force,
            max_hours,
            count,
            estimate,
            threads,
            quiet,
        } => {
            if estimate {
                commands::sweep_estimate(&file)
            } else {
                commands::set_threads(threads)?;
                commands::sweep(
                    &file, &output, task_index, jobs, force, max_hours, count, quiet,
                )
            }
        }
        Command::Energy { file } => commands::check_energy(&file),
        Command::Mesh { p, q } => commands::describe_mesh(p, q),
        Command::Info { file, json } => commands::info(&file, json),
        Command::Completions { shell } => commands::completions(shell, Cli::command()),
        Command::Man { command, dir } => {
            commands::man(Cli::command(), command.as_deref(), dir.as_deref())
        }
    }
}
