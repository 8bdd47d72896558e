//! Every value of a scene checked before anything is created, one file per section.
//! A failure is one line naming the file, the key, the value and the allowed range.

mod energy;
mod initial;
mod ladders;
mod material;
mod mesh;
mod methods;
mod output;
mod sampler;

use std::fmt::Display;
use std::path::Path;

use super::message::Num;
use super::{InputError, Scene};

/// The file being checked, and the forms of failure.
pub(super) struct Check<'a> {
    pub file: &'a Path,
}

pub(super) type Checked = Result<(), InputError>;

impl Check<'_> {
    pub fn fail(&self, key: &str, msg: impl Display) -> InputError {
        InputError::at(self.file, key, msg)
    }

    pub fn out_of_range(&self, key: &str, value: impl Display, allowed: &str) -> Checked {
        Err(self.fail(key, format!("{value} is out of range: {allowed}")))
    }

    pub fn finite(&self, key: &str, v: f64) -> Checked {
        if v.is_finite() {
            Ok(())
        } else {
            self.out_of_range(key, Num(v), "must be finite")
        }
    }

    pub fn positive(&self, key: &str, v: f64) -> Checked {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            self.out_of_range(key, Num(v), "must be a finite number > 0")
        }
    }

    pub fn non_negative(&self, key: &str, v: f64) -> Checked {
        if v >= 0.0 && v.is_finite() {
            Ok(())
        } else {
            self.out_of_range(key, Num(v), "must be a finite number >= 0")
        }
    }

    pub fn at_least_one(&self, key: &str, v: u64) -> Checked {
        if v >= 1 {
            Ok(())
        } else {
            self.out_of_range(key, v, "must be >= 1")
        }
    }
}

impl Scene {
    /// Checks every section; the first failure is returned.
    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        let c = Check { file };
        mesh::check(&c, &self.mesh)?;
        material::check(&c, &self.material)?;
        energy::check(&c, &self.energy)?;
        sampler::check(&c, self)?;
        output::check(&c, &self.output)?;
        if let Some(i) = &self.initial {
            initial::check(&c, i)?;
        }
        Ok(())
    }
}
