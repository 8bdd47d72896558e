//! FIRE (Bitzek et al., PRL 97, 170201, 2006) on the exact energy: the quench of every
//! run before the L-BFGS quench (`sampler.quench_method = "fire"`), kept bitwise as it was.
//! It needs only forces and ignores the rigid-body zero modes; on a kinked energy it
//! overshoots and circles around the kink, which is why it is no longer the default.

use super::{max_norm, QuenchOptions, QuenchReport, StopCriterion};
use crate::mesh::Vec3;
use crate::model::{Material, Model, Term};
use crate::state::Shell;

// Bitzek et al.'s standard parameters.
const N_MIN: u32 = 5;
const F_INC: f64 = 1.1;
const F_DEC: f64 = 0.5;
const ALPHA_START: f64 = 0.1;
const F_ALPHA: f64 = 0.99;
/// Unit rest length and spring constants O(1) (unit mass): well inside the stable
/// time step of the stiffest spring mode.
const DT_START: f64 = 0.05;
const DT_MAX: f64 = 10.0 * DT_START;
/// Largest displacement of any vertex in one step, a tenth of the rest length, so that
/// no triangle can flip in one step however large the velocity has grown.
const MAX_STEP: f64 = 0.1;
/// FIRE steps over which the lowest energy's decrease is measured (FIRE is not monotone,
/// so a longer window than L-BFGS's).
const FIRE_WINDOW: u64 = 100;

/// Relaxes `shell` by FIRE, calling `watch` after every step (see `super::quench_watched`).
///
/// Never returns a configuration with a higher energy than it was given: FIRE may go
/// uphill transiently, so the lowest-energy configuration seen is kept and returned
/// unless the final one has converged at no higher energy than the start.
pub(super) fn fire<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    opts: &QuenchOptions,
    mut watch: impl FnMut(u64, f64) -> bool,
) -> Option<QuenchReport> {
    let mesh = &*model.mesh;
    let n = shell.x.len();
    shell.refresh_normals(mesh);

    let mut grad = vec![Vec3::zeros(); n];
    let mut vel = vec![Vec3::zeros(); n];
    let mut scratch = vec![Vec3::zeros(); mesh.triangles.len()];
    let mut best_x = shell.x.clone();

    let energy_before = model.energies(shell);
    let mut energy = energy_before;
    let mut best_energy = energy_before;
    model.gradient(shell, &mut grad, &mut scratch);
    let mut max_force = max_norm(&grad);

    let mut dt = DT_START;
    let mut alpha = ALPHA_START;
    let mut since_uphill: u32 = 0;
    let mut iterations = 0u64;
    if !watch(iterations, max_force) {
        return None;
    }

    // The lowest energy after each of the last FIRE_WINDOW steps (a ring), for the energy
    // rule: on only when the scene sets a tolerance, so that older runs quench as before.
    let mut lowest = [f64::NAN; FIRE_WINDOW as usize + 1];
    let ring = lowest.len() as u64;
    lowest[0] = best_energy.total();
    let mut stalled = false;
    while max_force > opts.force_tolerance && iterations < opts.max_iterations {
        if opts.energy_tolerance > 0.0 && iterations >= FIRE_WINDOW {
            let (before, now) = (
                lowest[((iterations - FIRE_WINDOW) % ring) as usize],
                best_energy.total(),
            );
            if before - now <= opts.energy_tolerance * now.abs() {
                stalled = true;
                break;
            }
        }
        iterations += 1;
        // Power P = F . v with F = -grad, and the norms for the velocity mixing.
        let (mut p, mut f2, mut v2) = (0.0, 0.0, 0.0);
        for (g, v) in grad.iter().zip(&vel) {
            p -= g.dot(v);
            f2 += g.norm_squared();
            v2 += v.norm_squared();
        }
        if p > 0.0 {
            // Steer the velocity towards the force, keeping its magnitude.
            let mix = alpha * (v2 / f2).sqrt();
            for (v, g) in vel.iter_mut().zip(&grad) {
                *v = (1.0 - alpha) * *v - mix * g;
            }
            if since_uphill > N_MIN {
                dt = (dt * F_INC).min(DT_MAX);
                alpha *= F_ALPHA;
            }
            since_uphill += 1;
        } else {
            // Going uphill: stop dead and restart cautiously.
            vel.iter_mut().for_each(|v| *v = Vec3::zeros());
            dt *= F_DEC;
            alpha = ALPHA_START;
            since_uphill = 0;
        }
        // Semi-implicit Euler (unit mass), the step scaled down as a whole (keeping its
        // direction) if any vertex would move further than MAX_STEP.
        let mut step2_max: f64 = 0.0;
        for (v, g) in vel.iter_mut().zip(&grad) {
            *v -= dt * g;
            step2_max = step2_max.max(v.norm_squared());
        }
        let step_max = dt * step2_max.sqrt();
        let scale = if step_max > MAX_STEP {
            MAX_STEP / step_max
        } else {
            1.0
        };
        for (x, v) in shell.x.iter_mut().zip(&vel) {
            *x += (dt * scale) * v;
        }
        shell.refresh_normals(mesh);
        energy = model.energies(shell);
        if !energy.total().is_finite() {
            // A degenerate triangle: back to the best configuration, at rest, slower.
            shell.x.copy_from_slice(&best_x);
            shell.refresh_normals(mesh);
            energy = best_energy;
            vel.iter_mut().for_each(|v| *v = Vec3::zeros());
            dt *= F_DEC;
            alpha = ALPHA_START;
            since_uphill = 0;
        } else if energy.total() < best_energy.total() {
            best_energy = energy;
            best_x.copy_from_slice(&shell.x);
        }
        model.gradient(shell, &mut grad, &mut scratch);
        max_force = max_norm(&grad);
        lowest[(iterations % ring) as usize] = best_energy.total();
        if !watch(iterations, max_force) {
            return None;
        }
    }

    let converged_here = max_force <= opts.force_tolerance;
    if !(converged_here && energy.total() <= energy_before.total())
        && best_energy.total() < energy.total()
    {
        shell.x.copy_from_slice(&best_x);
        shell.refresh_normals(mesh);
        energy = model.energies(shell);
        model.gradient(shell, &mut grad, &mut scratch);
        max_force = max_norm(&grad);
    }
    let criterion = if max_force <= opts.force_tolerance {
        StopCriterion::Force
    } else if stalled {
        StopCriterion::Energy
    } else {
        StopCriterion::Cap
    };
    Some(QuenchReport {
        energy_before,
        energy_after: energy,
        max_force,
        max_subgradient: max_force,
        iterations,
        stages: 1,
        criterion,
        converged: criterion != StopCriterion::Cap,
    })
}
