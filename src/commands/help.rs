//! `vesica completions SHELL` and `vesica man [COMMAND] [--dir DIR]`: generated at run
//! time from the command-line definition itself (clap_complete, clap_mangen), so they
//! can never disagree with the binary that prints them.

use std::path::Path;
use std::process::ExitCode;

use crate::error::{InputError, RunError};

/// Prints the completion script for `shell`. Rendered into memory first: the
/// generators panic on a failed write, and stdout may be a closed pipe.
pub fn completions(
    shell: clap_complete::Shell,
    mut cli: clap::Command,
) -> Result<ExitCode, RunError> {
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut cli, "vesica", &mut script);
    print!("{}", String::from_utf8_lossy(&script));
    Ok(ExitCode::SUCCESS)
}

/// Prints the manual page of vesica, or of one of its commands; with `dir`, writes every
/// page into that directory instead and prints their names.
pub fn man(
    cli: clap::Command,
    command: Option<&str>,
    dir: Option<&Path>,
) -> Result<ExitCode, RunError> {
    let mut cli = cli.disable_help_subcommand(true);
    // Gives subcommands their display names (`vesica-run`), used by the pages' titles.
    cli.build();
    if let Some(dir) = dir {
        if !dir.is_dir() {
            return Err(InputError(format!(
                "{}: --dir must name an existing directory",
                dir.display()
            ))
            .into());
        }
        let mut pages = vec![cli.clone()];
        pages.extend(cli.get_subcommands().cloned());
        for page in pages {
            let man = clap_mangen::Man::new(page);
            let path = dir.join(man.get_filename());
            let mut text = Vec::new();
            man.render(&mut text)
                .map_err(|e| RunError::Failed(format!("rendering {}: {e}", path.display())))?;
            crate::os::atomic::write_atomically(&path, |f| std::io::Write::write_all(f, &text))
                .map_err(|e| {
                    RunError::Failed(format!(
                        "{}: cannot write: {}",
                        path.display(),
                        crate::os::fault::describe_io(&e)
                    ))
                })?;
            println!("{}", path.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let page = match command {
        None => cli,
        Some(name) => cli.find_subcommand(name).cloned().ok_or_else(|| {
            let names: Vec<&str> = cli.get_subcommands().map(|c| c.get_name()).collect();
            InputError(format!(
                "vesica man: no command {name:?}; one of {}",
                names.join(", ")
            ))
        })?,
    };
    let mut text = Vec::new();
    clap_mangen::Man::new(page)
        .render(&mut text)
        .map_err(|e| RunError::Failed(format!("rendering the manual page: {e}")))?;
    print!("{}", String::from_utf8_lossy(&text));
    Ok(ExitCode::SUCCESS)
}
