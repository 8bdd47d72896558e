//! The `vesica` command line: a thin layer over the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vesica::commands::{self, ResumeArgs, RunArgs};
use vesica::error::{RunError, EXIT_TIME_LIMIT};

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
        /// Checkpoint and stop (exit 3) before this process has run H hours (at 99% of H).
        #[arg(long, value_name = "H")]
        max_hours: Option<f64>,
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
        /// Checkpoint and stop (exit 3) before this process has run H hours (at 99% of H).
        #[arg(long, value_name = "H")]
        max_hours: Option<f64>,
        /// Continue a complete run at constant temperature for SWEEPS more sweeps.
        #[arg(long, value_name = "SWEEPS")]
        extend: Option<u64>,
    },
    /// Recompute the final energies stored in an output file and compare.
    Energy { file: PathBuf },
    /// Write a configuration (or a whole trajectory) for ParaView, MeshLab or Blender.
    Export {
        /// A vesica output file.
        file: PathBuf,
        /// vtk (.vtp XML PolyData, the default; .vtu XML UnstructuredGrid; .vtk legacy; a
        /// trajectory of .vtp/.vtu adds a .pvd), ply (with vertex colours) or xdmf (describes
        /// the whole run, pointing into the HDF5 file).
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
        /// Also re-run the points whose complete output was made by another scene (the sweep
        /// file or its base scene changed); complete points of the same scene are still
        /// skipped and interrupted ones resumed.
        #[arg(long)]
        force: bool,
        /// Only print the number of points (to size a job array).
        #[arg(long)]
        count: bool,
        /// No progress lines on stderr.
        #[arg(short, long)]
        quiet: bool,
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
        Err(e @ RunError::TimeLimit { .. }) => {
            eprintln!("vesica: {e}");
            ExitCode::from(EXIT_TIME_LIMIT)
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
            force,
        } => commands::export(&file, format, &output, slot, frame, all_frames, force),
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
            count,
            quiet,
        } => commands::sweep(&file, &output, task_index, jobs, force, count, quiet),
        Command::Energy { file } => commands::check_energy(&file),
        Command::Mesh { p, q } => commands::describe_mesh(p, q),
    }
}
