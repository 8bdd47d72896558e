//! The deterministic final quench: a sampled shape taken to the bottom of its basin.
//!
//! Two methods (`sampler.quench_method`):
//! - `lbfgs` (the default): limited-memory BFGS with a strong-Wolfe line search
//!   ([`lbfgs`]). On a kinked energy (critical-angle bending, whose penalty saturates at
//!   theta_c) it minimises a smoothed energy, the kink's width shrunk stage by stage
//!   ([`SMOOTHING`]), each stage started where the last stopped; the last stage's width is
//!   so small that its gradient is a subgradient of the exact energy (see [`StopCriterion`]).
//! - `fire`: FIRE on the exact energy ([`fire`]), the quench of every run before, kept
//!   bitwise for files written then (their stored scenes name no method).
//!
//! Both are single-threaded per configuration and RNG-free: bitwise reproducible.

mod fire;
pub mod lbfgs;

use crate::mesh::Vec3;
use crate::model::{Energies, Material, Model, Term};
use crate::state::Shell;

/// The smoothing widths (in c = n_I . n_J) of the stages of a kinked energy: the
/// saturation max(c, cos theta_c) is replaced by cos theta_c + w ln(1 + e^((c - cos theta_c)/w)),
/// at most w ln 2 above it. Each intermediate stage stops loosely ([`STAGE_EVALUATIONS`]);
/// the last one by the quench's own rule. The first width is far wider than any kink
/// (1 - cos theta_c is 1.5e-4 at 1 degree, 0.23 at 40): there the penalty is close to
/// Seung-Nelson bending at half the rigidity, so the continuation starts from the smooth
/// buckled shape and sharpens it. Chosen by measurement on four Fig. 6 points outside the
/// benchmark's subset (lab/quench.md): starting at 1e-1 rather than 3e-3 halved the
/// energy found, and the final width 1e-5 left nothing for 3e-6 and 1e-6 to gain.
pub const SMOOTHING: [f64; 9] = [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5];

/// Gradient evaluations allowed to each smoothing stage but the last (300, 500 and 1000
/// found the same minima on the training points; 150 found higher ones).
pub const STAGE_EVALUATIONS: u64 = 300;

/// The minimiser (`sampler.quench_method`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QuenchMethod {
    #[default]
    Lbfgs,
    Fire,
}

impl QuenchMethod {
    pub fn name(self) -> &'static str {
        match self {
            QuenchMethod::Lbfgs => "lbfgs",
            QuenchMethod::Fire => "fire",
        }
    }
    pub fn is_fire(&self) -> bool {
        *self == QuenchMethod::Fire
    }
}

/// How to quench and when to stop.
#[derive(Debug, Clone, PartialEq)]
pub struct QuenchOptions {
    pub method: QuenchMethod,
    /// L-BFGS on a kinked energy: the smoothing widths of the stages, decreasing.
    pub smoothing: Vec<f64>,
    /// L-BFGS on a kinked energy: gradient evaluations allowed to each stage but the last.
    pub stage_evaluations: u64,
    /// At a minimum once the largest per-vertex |dE/dx_i| (for a kinked energy, of the
    /// last smoothing stage: a subgradient) is at most this.
    pub force_tolerance: f64,
    /// L-BFGS: also at a minimum once the energy fell by at most this fraction of its
    /// magnitude over the last [`ENERGY_WINDOW`] iterations.
    pub energy_tolerance: f64,
    /// A safety cap, not the normal way to stop: FIRE steps, or L-BFGS gradient
    /// evaluations over all stages.
    pub max_iterations: u64,
}

impl Default for QuenchOptions {
    fn default() -> Self {
        QuenchOptions {
            method: QuenchMethod::Lbfgs,
            smoothing: SMOOTHING.to_vec(),
            stage_evaluations: STAGE_EVALUATIONS,
            force_tolerance: 1e-6,
            energy_tolerance: 1e-12,
            max_iterations: 100_000,
        }
    }
}

/// L-BFGS iterations over which the energy decrease is measured.
pub const ENERGY_WINDOW: u64 = 20;

/// Why a quench stopped. Every criterion but `Cap` means "at a minimum".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCriterion {
    /// The largest per-vertex force of a smooth energy is within the tolerance.
    Force,
    /// Kinked energy: the largest per-vertex gradient of the last smoothing stage is within
    /// the tolerance. Edges within ~25 widths of theta_c count as on the kink (their slope,
    /// the smoothing's, lies between the two one-sided slopes); beyond that the smoothed
    /// slope equals the exact one to e^-25, so this is a subgradient of the exact energy.
    Subgradient,
    /// The energy decrease over the last iterations is within the energy tolerance.
    Energy,
    /// No step along the search direction lowers the energy any more (steepest descent
    /// included): the minimum to floating-point precision.
    Precision,
    /// The iteration cap was reached first: not at a minimum.
    Cap,
}

impl StopCriterion {
    pub const ALL: [StopCriterion; 5] = [
        StopCriterion::Force,
        StopCriterion::Subgradient,
        StopCriterion::Energy,
        StopCriterion::Precision,
        StopCriterion::Cap,
    ];
    pub fn name(self) -> &'static str {
        match self {
            StopCriterion::Force => "force",
            StopCriterion::Subgradient => "subgradient",
            StopCriterion::Energy => "energy",
            StopCriterion::Precision => "precision",
            StopCriterion::Cap => "cap",
        }
    }
    /// The code stored in `/quench/criterion` (its index in [`StopCriterion::ALL`]).
    pub fn code(self) -> u8 {
        StopCriterion::ALL
            .iter()
            .position(|&c| c == self)
            .expect("listed") as u8
    }
}

/// What the quench did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuenchReport {
    pub energy_before: Energies,
    pub energy_after: Energies,
    /// Largest per-vertex |dE/dx_i| of the returned configuration, exact energy (at a
    /// kink, the one-sided slope of the stored law: not small at a kinked minimum).
    pub max_force: f64,
    /// The measure the stopping rule read: `max_force` for smooth energies and FIRE,
    /// the last smoothing stage's largest per-vertex gradient for a kinked one.
    pub max_subgradient: f64,
    /// FIRE steps, or L-BFGS gradient evaluations (all stages).
    pub iterations: u64,
    /// Smoothing stages run (1 for a smooth energy or FIRE; one more than the widths when
    /// the continuation ended above the start and the last stage was run from the start).
    pub stages: u32,
    pub criterion: StopCriterion,
    /// At a minimum: stopped by any criterion but the cap.
    pub converged: bool,
}

/// Largest per-vertex force norm.
pub(crate) fn max_norm(g: &[Vec3]) -> f64 {
    g.iter()
        .map(|v| v.norm_squared())
        .fold(0.0, f64::max)
        .sqrt()
}

/// Relaxes `shell` (positions only; types are kept) to a local minimum of `model`.
///
/// Never returns a configuration with a higher energy than it was given. All buffers
/// are allocated before the loop. On return the shell's normals are in sync with its
/// positions.
pub fn quench<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    opts: &QuenchOptions,
) -> QuenchReport {
    quench_watched(model, shell, opts, |_, _| true).expect("never stopped")
}

/// [`quench`], calling `watch(steps, force)` after every step (and once before the
/// first): returning false stops the quench at once and gives None, the shell left
/// part-way (callers quench a copy). The watcher only observes: a quench that is never
/// stopped gives bitwise the same result as [`quench`].
pub fn quench_watched<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    opts: &QuenchOptions,
    watch: impl FnMut(u64, f64) -> bool,
) -> Option<QuenchReport> {
    match opts.method {
        QuenchMethod::Fire => fire::fire(model, shell, opts, watch),
        QuenchMethod::Lbfgs => lbfgs::quench(model, shell, opts, watch),
    }
}
