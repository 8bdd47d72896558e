//! `[mesh]`: the icosadeltahedral indices.

use super::{Check, Checked};
use crate::mesh::MAX_P_PLUS_Q;
use crate::scene::MeshSpec;

pub(super) fn check(c: &Check, m: &MeshSpec) -> Checked {
    let (p, q) = (m.p, m.q);
    if p == 0 && q == 0 {
        return c.out_of_range("mesh.p", p, "p and q must not both be 0");
    }
    // The sum is what is bounded: name both keys (u64, so p + q cannot overflow).
    let sum = p as u64 + q as u64;
    if sum > MAX_P_PLUS_Q as u64 {
        return c.out_of_range(
            "mesh.p + mesh.q",
            sum,
            &format!("p + q must be at most {MAX_P_PLUS_Q}"),
        );
    }
    Ok(())
}
