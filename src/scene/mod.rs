//! The scene file: a TOML schema (unknown keys are errors), `--set` overrides, and
//! validation that names the file, the key, the value and the allowed range.
//!
//! The rooms: `schema` (the serde structs), `defaults` (one function per default, named
//! for its meaning), `forms` (values with more than one written form: the ladder),
//! `overrides` (`--set`), `validate/` (one file per section), `message` (one-line
//! errors, compact numbers, clipped echoes). docs/scene.md documents every key.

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
}

/// Reads a scene, applies `key.path=value` overrides, checks every value.
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError(format!("{}: cannot read scene: {e}", path.display())))?;
    parse(path, &text, overrides)
}

/// A scene from its text (`path` names it in messages), with overrides applied and
/// every value checked.
pub fn parse(path: &Path, text: &str, overrides: &[String]) -> Result<LoadedScene, InputError> {
    let mut table: toml::Table =
        toml::from_str(text).map_err(|e| message::toml_syntax(path, text, &e))?;
    for o in overrides {
        apply_override(&mut table, o).map_err(|m| {
            InputError(format!(
                "{}: --set {}: {m}",
                path.display(),
                message::clip(o)
            ))
        })?;
    }
    let scene: Scene = serde_path_to_error::deserialize(toml::Value::Table(table))
        .map_err(|e| message::schema_error(path, e))?;
    scene.validate(path)?;
    Ok(LoadedScene {
        path: path.to_path_buf(),
        scene,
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
