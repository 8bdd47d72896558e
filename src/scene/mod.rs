//! The scene file: a TOML schema (unknown keys are errors), `--set` overrides, and
//! validation that names the file, the key, the value and the allowed range.
//!
//! The rooms: `schema` (the serde structs), `defaults` (one function per default, named
//! for its meaning), `forms` (values with more than one written form: the ladder, the
//! seed, tables), `compose` (`base = "PATH"`), `overrides` (`--set`), `validate/` (one
//! file per section), `message` (one-line errors, compact numbers, clipped echoes).
//! docs/scene.md documents every key.
//!
//! Reading a scene: TOML text -> table -> bases merged under it -> `--set` overrides ->
//! the schema (kind-dependent defaults resolved) -> validation.

mod compose;
mod defaults;
mod forms;
pub mod message;
mod overrides;
mod schema;
mod validate;

use std::path::{Path, PathBuf};

pub use crate::error::InputError;
pub use overrides::apply_override;
pub use schema::*;

/// A scene with the file it came from (for error messages).
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub path: PathBuf,
    pub scene: Scene,
    /// The scenes named by `base`, in the order they were read (relative to the
    /// working directory, like `path`).
    pub bases: Vec<PathBuf>,
}

/// Reads a scene, applies `key.path=value` overrides, checks every value.
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, InputError> {
    crate::os::fault::kill_point("scene:reading");
    let text = crate::os::input::read_text(path)
        .map_err(|e| InputError(format!("{}: cannot read scene: {e}", path.display())))?;
    parse(path, &text, overrides)
}

/// A scene from its text (`path` names it in messages and anchors a relative `base`),
/// with its bases merged, overrides applied and every value checked.
pub fn parse(path: &Path, text: &str, overrides: &[String]) -> Result<LoadedScene, InputError> {
    let table = compose::read_table(path, text)?;
    parse_table(path, table, overrides)
}

/// A scene as a vesica file or checkpoint stores it (its resolved text), parsed and
/// checked again. Resolved text leaves out `sampler.order` when the order is "random",
/// as every file did before the key existed and while random was the default: so a
/// stored scene without it is a random-order run, whatever today's default for new
/// scenes (docs/format.md).
pub fn parse_stored(path: &Path, text: &str) -> Result<LoadedScene, InputError> {
    let mut table = compose::read_table(path, text)?;
    if let toml::Value::Table(sampler) = table
        .entry("sampler")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
    {
        sampler
            .entry("order")
            .or_insert_with(|| toml::Value::String("random".into()));
        // Stored before the L-BFGS quench existed: FIRE, the quench they ran.
        sampler
            .entry("quench_method")
            .or_insert_with(|| toml::Value::String("fire".into()));
    }
    parse_table(path, table, &[])
}

fn parse_table(
    path: &Path,
    table: toml::Table,
    overrides: &[String],
) -> Result<LoadedScene, InputError> {
    let (mut table, bases) = compose::resolve(path, table)?;
    for o in overrides {
        let at = |m: String| {
            InputError(format!(
                "{}: --set {}: {m}",
                path.display(),
                message::clip(o)
            ))
        };
        apply_override(&mut table, o).map_err(at)?;
        if table.contains_key("base") {
            return Err(at(
                "`base` is read from the file, before any --set: it cannot be set".into(),
            ));
        }
    }
    let mut value = toml::Value::Table(table);
    compose::unsign_zeros(&mut value);
    message::integral_floats_to_integers(&mut value);
    // A mistake in a --set value is on the command line: say so, not the file.
    let from_set = |e: InputError| -> InputError {
        let shown = format!("{}: ", path.display());
        for o in overrides.iter().rev() {
            let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k.trim());
            if e.0.contains(&format!("`{key}`")) {
                if let Some(rest) = e.0.strip_prefix(&shown) {
                    return InputError(format!(
                        "--set {} (command line, over {}): {rest}",
                        message::clip(o),
                        path.display()
                    ));
                }
            }
        }
        e
    };
    let scene: Scene = serde_path_to_error::deserialize(value)
        .map_err(|e| from_set(message::schema_error(path, e)))?;
    scene.validate(path).map_err(from_set)?;
    Ok(LoadedScene {
        path: path.to_path_buf(),
        scene,
        bases,
    })
}

impl Scene {
    /// The fully resolved scene as TOML (all defaults filled in).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    pub fn n_types(&self) -> usize {
        self.material.types.as_ref().map_or(1, |t| t.len())
    }
}

#[cfg(test)]
mod tests;
