//! `[energy]`: the bending form, its critical angle and the pressure.

use super::{Check, Checked};
use crate::scene::message::Num;
use crate::scene::{BendKind, EnergySpec};

pub(super) fn check(c: &Check, e: &EnergySpec) -> Checked {
    if e.bend == BendKind::Critical && !(e.theta_c_deg > 0.0 && e.theta_c_deg <= 180.0) {
        return c.out_of_range(
            "energy.theta_c_deg",
            Num(e.theta_c_deg),
            "must be in (0, 180] degrees",
        );
    }
    // Also when the bending form does not use it: a stored scene states it.
    c.finite("energy.theta_c_deg", e.theta_c_deg)?;
    c.finite("energy.pressure", e.pressure)?;
    Ok(())
}
