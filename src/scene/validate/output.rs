//! `[output]`: the periods of samples, frames and checkpoints, and the checkpoint path.

use std::path::Path;

use super::{Check, Checked};
use crate::scene::OutputSpec;

pub(super) fn check(c: &Check, o: &OutputSpec) -> Checked {
    c.at_least_one("output.sample_every", o.sample_every)?;
    c.at_least_one("output.frame_every", o.frame_every)?;
    c.at_least_one("output.checkpoint_every", o.checkpoint_every)?;
    if let Some(t) = o.checkpoint_seconds {
        c.positive("output.checkpoint_seconds", t)?;
    }
    if let Some(cp) = &o.checkpoint {
        // Whatever directory it is resolved against, such a name is never a file. The
        // rest (its directory exists; not the output, the scene or an input; not a
        // directory or a foreign file) is checked when the output is known, before
        // anything is written (driver::paths).
        let last = Path::new(cp).file_name();
        let dots = cp.rsplit('/').next().is_some_and(|l| l == "." || l == "..");
        if cp.is_empty()
            || cp.ends_with('/')
            || dots
            || last.is_none()
            || cp.contains('\0')
            || cp.chars().any(char::is_control)
        {
            return Err(c.fail(
                "output.checkpoint",
                format!("{:?} does not name a file", crate::scene::message::clip(cp)),
            ));
        }
        let dir = Path::new(cp).parent().filter(|d| !d.as_os_str().is_empty());
        if let Some(d) = dir.filter(|d| d.is_absolute() && !d.is_dir()) {
            return Err(c.fail(
                "output.checkpoint",
                format!("directory {} does not exist", d.display()),
            ));
        }
    }
    Ok(())
}
