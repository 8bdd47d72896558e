//! Scene composition: `base = "PATH"` at the top of a scene names another scene (relative
//! to this file's directory, or absolute) whose tables this one is merged onto, key by
//! key, the later file winning and arrays replaced whole. A base may have a base. The
//! merged tables have no `base` key: the stored scene is the result.

use std::path::{Path, PathBuf};

use super::message::{clip, toml_syntax};
use super::InputError;

/// More bases than this in one chain are refused (a chain that long is a mistake, not a
/// design); the chain holds the scene itself and its bases so far.
const MAX_DEPTH: usize = 64;

/// A file's text as a TOML table, refusing NUL bytes with their position.
pub(super) fn read_table(path: &Path, text: &str) -> Result<toml::Table, InputError> {
    if let Some(at) = text.find('\0') {
        let before = &text[..at];
        let line = before.matches('\n').count() + 1;
        let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        return Err(InputError(format!(
            "{}: not valid TOML at line {line}, column {col}: a NUL byte (a scene is text)",
            path.display()
        )));
    }
    toml::from_str(text).map_err(|e| toml_syntax(path, text, &e))
}

/// `table` (read from `path`) with its chain of bases merged under it, and the paths of
/// those bases (as named, relative to the working directory).
pub(super) fn resolve(
    path: &Path,
    table: toml::Table,
) -> Result<(toml::Table, Vec<PathBuf>), InputError> {
    let mut chain = vec![identity(path)];
    let mut bases = Vec::new();
    let t = resolve_in(path, table, &mut chain, &mut bases)?;
    Ok((t, bases))
}

fn resolve_in(
    path: &Path,
    mut table: toml::Table,
    chain: &mut Vec<PathBuf>,
    bases: &mut Vec<PathBuf>,
) -> Result<toml::Table, InputError> {
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let fail = |m: String| InputError::at(path, "base", m);
    let toml::Value::String(name) = &base else {
        return Err(fail(format!(
            "must be a path (a string), not {}",
            clip(&base.to_string())
        )));
    };
    if name.is_empty() || name.contains('\0') {
        return Err(fail("must be a non-empty path".into()));
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    let base_path = dir.join(name);
    let shown = clip(&base_path.display().to_string());
    let text = crate::os::input::read_text(&base_path)
        .map_err(|e| fail(format!("cannot read {shown}: {e}")))?;
    let id = identity(&base_path);
    if let Some(i) = chain.iter().position(|p| *p == id) {
        let cycle: Vec<String> = chain[i..]
            .iter()
            .chain([&id])
            .map(|p| clip(&p.display().to_string()))
            .collect();
        return Err(fail(format!("a cycle of bases: {}", cycle.join(" -> "))));
    }
    if chain.len() > MAX_DEPTH {
        return Err(fail(format!("more than {MAX_DEPTH} bases deep")));
    }
    let base_table = read_table(&base_path, &text).map_err(|e| fail(e.0))?;
    chain.push(id);
    bases.push(base_path.clone());
    let mut merged = resolve_in(&base_path, base_table, chain, bases)?;
    chain.pop();
    merge(&mut merged, table);
    Ok(merged)
}

/// What tells two names of one file apart from two files (a file that cannot be
/// resolved, such as the stored scene of an output file, stands for itself).
fn identity(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// `over` merged onto `base`: tables key by key, anything else (values, arrays, arrays
/// of tables) replaced whole.
pub(super) fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// -0.0 read as 0.0 everywhere: a signed zero only ever surprises (kappa = -0.0 would
/// give gamma = -inf).
pub(super) fn unsign_zeros(v: &mut toml::Value) {
    match v {
        toml::Value::Float(x) if *x == 0.0 => *x = 0.0,
        toml::Value::Array(a) => a.iter_mut().for_each(unsign_zeros),
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| unsign_zeros(v)),
        _ => {}
    }
}
