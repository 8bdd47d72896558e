//! `[initial]`: start from the final state of an earlier run. Whether the file exists
//! and fits the mesh is checked when it is opened (`spec::RunSpec::load_initial`).

use super::{Check, Checked};
use crate::scene::InitialSpec;

pub(super) fn check(c: &Check, i: &InitialSpec) -> Checked {
    if i.from.is_empty() {
        return Err(c.fail(
            "initial.from",
            "is empty: name a complete vesica output file",
        ));
    }
    if i.from.contains('\0') {
        return Err(c.fail("initial.from", "contains a NUL character"));
    }
    Ok(())
}
