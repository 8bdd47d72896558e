//! L-BFGS (Nocedal, Math. Comp. 35, 1980) with a strong-Wolfe line search (Nocedal &
//! Wright, Numerical Optimization, algorithms 3.5 and 3.6), and the smoothing continuation
//! for kinked energies: each stage minimises the energy with the kink smoothed over a
//! width w ([`super::SMOOTHING`]), started where the previous stage stopped.

use super::{max_norm, QuenchOptions, QuenchReport, StopCriterion, ENERGY_WINDOW};
use crate::mesh::Vec3;
use crate::model::{Material, Model, Term};
use crate::state::Shell;

pub use crate::model::PAR_MIN_VERTICES;

/// Correction pairs kept (scipy's and most codes' default).
const MEMORY: usize = 10;
/// Sufficient decrease and curvature constants of the strong Wolfe conditions.
const C1: f64 = 1e-4;
const C2: f64 = 0.9;
/// Trial steps per line search before it gives up.
const MAX_TRIALS: u32 = 30;
/// Largest displacement of any vertex in one step (a tenth of the rest length), so that
/// no triangle can flip in one step however long the search direction.
const MAX_STEP: f64 = 0.1;
/// Intermediate stages stop loosely: a force of 1e-5 or a relative decrease of 2.2e-9
/// in one iteration (scipy's L-BFGS-B defaults, those of the prototype measured in
/// lab/quench.md).
const STAGE_FORCE: f64 = 1e-5;
const STAGE_ENERGY: f64 = 2.2e-9;

/// How one stage stops.
#[derive(Clone, Copy)]
struct Rule {
    force: f64,
    energy: f64,
    window: u64,
    /// Relative decrease measured against max(|E|, floor).
    floor: f64,
    /// What a force within tolerance means.
    at_force: StopCriterion,
}

/// Buffers, allocated once per quench.
struct Work {
    g: Vec<Vec3>,
    d: Vec<Vec3>,
    x0: Vec<Vec3>,
    g0: Vec<Vec3>,
    scratch: Vec<Vec3>,
    s: Vec<Vec<Vec3>>,
    y: Vec<Vec<Vec3>>,
    rho: [f64; MEMORY],
    alpha: [f64; MEMORY],
    /// Pairs stored, and the slot of the newest.
    len: usize,
    head: usize,
    evaluations: u64,
}

fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(u, v)| u.dot(v)).sum()
}

/// Why a line search ended without a step.
enum Failed {
    /// The budget ran out mid-search (the shell is back at the search's start).
    Budget,
    /// No acceptable step: the start is the minimum along the direction, to precision.
    NoDecrease,
}

impl Work {
    fn new(n: usize, triangles: usize) -> Work {
        let z = || vec![Vec3::zeros(); n];
        Work {
            g: z(),
            d: z(),
            x0: z(),
            g0: z(),
            scratch: vec![Vec3::zeros(); triangles],
            s: (0..MEMORY).map(|_| z()).collect(),
            y: (0..MEMORY).map(|_| z()).collect(),
            rho: [0.0; MEMORY],
            alpha: [0.0; MEMORY],
            len: 0,
            head: 0,
            evaluations: 0,
        }
    }

    /// The smoothed energy at the shell's positions, its gradient into `g`.
    fn eval<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        &mut self,
        model: &Model<M, B, L, P>,
        shell: &mut Shell,
        w: f64,
    ) -> f64 {
        self.evaluations += 1;
        // On the pool when there is one and the shell is large enough: the same bits.
        let e = if rayon::current_num_threads() > 1 && shell.x.len() >= PAR_MIN_VERTICES {
            shell.refresh_normals_par(&model.mesh);
            model.energy_gradient_smoothed_par(shell, w, &mut self.g, &mut self.scratch)
        } else {
            shell.refresh_normals(&model.mesh);
            model.energy_gradient_smoothed(shell, w, &mut self.g, &mut self.scratch)
        }
        .total();
        if e.is_finite() {
            e
        } else {
            f64::INFINITY
        }
    }

    /// d = -H g by the two-loop recursion (H0 = gamma I, gamma = s.y / y.y of the newest
    /// pair); steepest descent without pairs.
    fn direction(&mut self) {
        self.d.copy_from_slice(&self.g);
        let k = self.len;
        for i in 0..k {
            let j = (self.head + MEMORY - i) % MEMORY;
            let a = self.rho[j] * dot(&self.s[j], &self.d);
            self.alpha[j] = a;
            for (q, y) in self.d.iter_mut().zip(&self.y[j]) {
                *q -= a * y;
            }
        }
        if k > 0 {
            let j = self.head;
            let gamma = 1.0 / (self.rho[j] * dot(&self.y[j], &self.y[j]));
            self.d.iter_mut().for_each(|q| *q *= gamma);
        }
        for i in (0..k).rev() {
            let j = (self.head + MEMORY - i) % MEMORY;
            let b = self.rho[j] * dot(&self.y[j], &self.d);
            let c = self.alpha[j] - b;
            for (r, s) in self.d.iter_mut().zip(&self.s[j]) {
                *r += c * s;
            }
        }
        self.d.iter_mut().for_each(|r| *r = -*r);
    }

    fn forget(&mut self) {
        self.len = 0;
    }

    /// Stores s = x - x0, y = g - g0 if the curvature s.y is safely positive.
    fn remember(&mut self, x: &[Vec3]) {
        let next = (self.head + 1) % MEMORY;
        let (s, y) = (&mut self.s[next], &mut self.y[next]);
        for i in 0..x.len() {
            s[i] = x[i] - self.x0[i];
            y[i] = self.g[i] - self.g0[i];
        }
        let (sy, ss, yy) = (dot(s, y), dot(s, s), dot(y, y));
        if sy > 1e-12 * (ss * yy).sqrt() && sy.is_finite() {
            self.rho[next] = 1.0 / sy;
            self.head = next;
            self.len = (self.len + 1).min(MEMORY);
        }
    }

    /// Moves the shell to x0 + a d and evaluates there: (energy, slope along d).
    fn trial<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        &mut self,
        model: &Model<M, B, L, P>,
        shell: &mut Shell,
        w: f64,
        a: f64,
    ) -> (f64, f64) {
        for ((x, x0), d) in shell.x.iter_mut().zip(&self.x0).zip(&self.d) {
            *x = x0 + a * d;
        }
        let f = self.eval(model, shell, w);
        let slope = if f.is_finite() {
            dot(&self.g, &self.d)
        } else {
            f64::NAN
        };
        (f, slope)
    }

    fn restore(&mut self, shell: &mut Shell, mesh: &crate::mesh::Mesh) {
        shell.x.copy_from_slice(&self.x0);
        shell.refresh_normals(mesh);
        self.g.copy_from_slice(&self.g0);
    }

    /// A step along d from x0 (energy f0, slope df0 < 0) satisfying the strong Wolfe
    /// conditions, or the lowest sufficient-decrease point found; the shell and g are
    /// left at the accepted point, and its energy returned.
    #[allow(clippy::too_many_arguments)]
    fn line_search<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        &mut self,
        model: &Model<M, B, L, P>,
        shell: &mut Shell,
        w: f64,
        f0: f64,
        df0: f64,
        a_start: f64,
        a_max: f64,
        budget: u64,
    ) -> Result<f64, Failed> {
        let armijo = |a: f64, f: f64| f <= f0 + C1 * a * df0;
        let curvature = |df: f64| df.abs() <= -C2 * df0;
        let spent = self.evaluations;
        // (a, f, slope) of the bracket's low end: the best sufficient-decrease point.
        let (mut lo, mut f_lo, mut df_lo) = (0.0, f0, df0);
        let mut hi: Option<(f64, f64, f64)> = None;
        let mut a = a_start;
        for _ in 0..MAX_TRIALS {
            if self.evaluations - spent >= budget {
                return self.fall_back(model, shell, w, lo, f_lo, Failed::Budget);
            }
            let (f, df) = self.trial(model, shell, w, a);
            if !f.is_finite() || !armijo(a, f) || f >= f_lo {
                hi = Some((a, f, df));
            } else if curvature(df) {
                return Ok(f);
            } else {
                // The minimum lies between a and the old low end if the slope has turned.
                let turned = match hi {
                    None => df >= 0.0,
                    Some((ah, _, _)) => df * (ah - lo) >= 0.0,
                };
                if turned {
                    hi = Some((lo, f_lo, df_lo));
                }
                (lo, f_lo, df_lo) = (a, f, df);
                if hi.is_none() && a >= a_max {
                    // Sufficient decrease at the longest step allowed: take it.
                    return Ok(f);
                }
            }
            a = match hi {
                // Still expanding: the minimum along d lies further out.
                None => (2.0 * a).min(a_max),
                Some((ah, fh, dfh)) => {
                    let (l, h) = (lo.min(ah), lo.max(ah));
                    if h - l <= 1e-14 * h {
                        return self.fall_back(model, shell, w, lo, f_lo, Failed::NoDecrease);
                    }
                    let guess = if fh.is_finite() && dfh.is_finite() {
                        cubic_min(lo, f_lo, df_lo, ah, fh, dfh)
                    } else {
                        f64::NAN
                    };
                    // Safeguard: well inside the bracket, else bisect.
                    let margin = 0.1 * (h - l);
                    if guess.is_finite() && guess > l + margin && guess < h - margin {
                        guess
                    } else {
                        0.5 * (l + h)
                    }
                }
            };
        }
        self.fall_back(model, shell, w, lo, f_lo, Failed::NoDecrease)
    }

    /// Ends a search that found no Wolfe point: at `lo` if it decreased the energy
    /// (re-evaluated there), else back at x0 with `why`.
    #[allow(clippy::too_many_arguments)]
    fn fall_back<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        &mut self,
        model: &Model<M, B, L, P>,
        shell: &mut Shell,
        w: f64,
        lo: f64,
        f_lo: f64,
        why: Failed,
    ) -> Result<f64, Failed> {
        if lo > 0.0 {
            let (f, _) = self.trial(model, shell, w, lo);
            debug_assert_eq!(f, f_lo);
            return Ok(f);
        }
        self.restore(shell, &model.mesh);
        Err(why)
    }

    /// One stage: L-BFGS on the energy smoothed over `w` from the shell's positions,
    /// until `rule` says stop or `budget` evaluations are spent. None if `watch` stopped it.
    #[allow(clippy::too_many_arguments)]
    fn stage<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        &mut self,
        model: &Model<M, B, L, P>,
        shell: &mut Shell,
        w: f64,
        rule: Rule,
        budget: u64,
        watch: &mut impl FnMut(u64, f64) -> bool,
    ) -> Option<(StopCriterion, f64)> {
        let start = self.evaluations;
        let left = |w: &Work| budget.saturating_sub(w.evaluations - start);
        self.forget();
        if budget == 0 {
            return Some((StopCriterion::Cap, f64::NAN));
        }
        let mut f = self.eval(model, shell, w);
        let mut force = max_norm(&self.g);
        if !watch(self.evaluations, force) {
            return None;
        }
        // The energy after each of the last `window` iterations (a ring).
        let mut history = [f64::NAN; ENERGY_WINDOW as usize + 1];
        let ring = history.len() as u64;
        history[0] = f;
        let mut iterations = 0u64;
        loop {
            if force <= rule.force {
                return Some((rule.at_force, force));
            }
            if iterations >= rule.window {
                let before = history[((iterations - rule.window) % ring) as usize];
                if before - f <= rule.energy * f.abs().max(rule.floor) {
                    return Some((StopCriterion::Energy, force));
                }
            }
            if left(self) == 0 {
                return Some((StopCriterion::Cap, force));
            }
            self.direction();
            let mut slope = dot(&self.g, &self.d);
            // Not a descent direction (or NaN): back to steepest descent.
            if slope >= 0.0 || slope.is_nan() {
                self.forget();
                self.direction();
                slope = dot(&self.g, &self.d);
            }
            let a_max = MAX_STEP / max_norm(&self.d);
            let a_start = if self.len == 0 {
                (1.0 / dot(&self.g, &self.g).sqrt()).min(a_max)
            } else {
                a_max.min(1.0)
            };
            self.x0.copy_from_slice(&shell.x);
            self.g0.copy_from_slice(&self.g);
            let had_memory = self.len > 0;
            match self.line_search(model, shell, w, f, slope, a_start, a_max, left(self)) {
                Ok(f_new) => {
                    self.remember(&shell.x);
                    f = f_new;
                }
                Err(Failed::Budget) => return Some((StopCriterion::Cap, force)),
                Err(Failed::NoDecrease) if had_memory => {
                    // A poor quasi-Newton direction: try steepest descent once.
                    self.forget();
                    continue;
                }
                Err(Failed::NoDecrease) => return Some((StopCriterion::Precision, force)),
            }
            force = max_norm(&self.g);
            iterations += 1;
            history[(iterations % ring) as usize] = f;
            if !watch(self.evaluations, force) {
                return None;
            }
        }
    }
}

/// The minimiser of the cubic through (a, fa, dfa) and (b, fb, dfb) (NaN if none).
fn cubic_min(a: f64, fa: f64, dfa: f64, b: f64, fb: f64, dfb: f64) -> f64 {
    let d1 = dfa + dfb - 3.0 * (fa - fb) / (a - b);
    let disc = d1 * d1 - dfa * dfb;
    if disc < 0.0 || disc.is_nan() {
        return f64::NAN;
    }
    let d2 = (b - a).signum() * disc.sqrt();
    b - (b - a) * (dfb + d2 - d1) / (dfb - dfa + 2.0 * d2)
}

/// The L-BFGS quench (see `super::quench_watched`): one stage for a smooth energy, the
/// smoothing continuation for a kinked one. Never returns a configuration with a higher
/// exact energy than it was given.
pub(super) fn quench<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    opts: &QuenchOptions,
    mut watch: impl FnMut(u64, f64) -> bool,
) -> Option<QuenchReport> {
    let mesh = &*model.mesh;
    shell.refresh_normals(mesh);
    let energy_before = model.energies(shell);
    let mut work = Work::new(shell.x.len(), mesh.triangles.len());
    let start = shell.x.clone();

    let kinked = model.kinked();
    let widths: &[f64] = if kinked && !opts.smoothing.is_empty() {
        &opts.smoothing
    } else {
        &[0.0]
    };
    let last = Rule {
        force: opts.force_tolerance,
        energy: opts.energy_tolerance,
        window: ENERGY_WINDOW,
        floor: f64::MIN_POSITIVE,
        at_force: if kinked {
            StopCriterion::Subgradient
        } else {
            StopCriterion::Force
        },
    };
    let loose = Rule {
        force: STAGE_FORCE.max(opts.force_tolerance),
        energy: STAGE_ENERGY,
        window: 1,
        floor: 1.0,
        at_force: StopCriterion::Force,
    };
    let (mut criterion, mut measure) = (StopCriterion::Cap, f64::NAN);
    let mut stages = 0;
    for (k, &w) in widths.iter().enumerate() {
        let final_stage = k + 1 == widths.len();
        let left = opts.max_iterations.saturating_sub(work.evaluations);
        let (rule, budget) = if final_stage {
            (last, left)
        } else {
            (loose, opts.stage_evaluations.min(left))
        };
        stages += 1;
        (criterion, measure) = work.stage(model, shell, w, rule, budget, &mut watch)?;
        if !final_stage && work.evaluations >= opts.max_iterations {
            criterion = StopCriterion::Cap;
            break;
        }
    }

    let mut energy_after = model.energies(shell);
    let worse = |e: f64| e > energy_before.total() || e.is_nan();
    if widths.len() > 1 && worse(energy_after.total()) {
        // The continuation left the basin for a higher one (it can, started near a
        // minimum): the last stage alone from the start instead, so that what is
        // returned is still a minimum by the rule.
        shell.x.copy_from_slice(&start);
        let w = widths[widths.len() - 1];
        let left = opts.max_iterations.saturating_sub(work.evaluations);
        stages += 1;
        (criterion, measure) = work.stage(model, shell, w, last, left, &mut watch)?;
        energy_after = model.energies(shell);
    }
    if worse(energy_after.total()) {
        // Higher than the start (or NaN): give the start back.
        shell.x.copy_from_slice(&start);
        shell.refresh_normals(mesh);
        energy_after = energy_before;
    }
    let mut grad = vec![Vec3::zeros(); shell.x.len()];
    model.gradient(shell, &mut grad, &mut work.scratch);
    let max_force = max_norm(&grad);
    if !kinked || !measure.is_finite() {
        measure = max_force;
    }
    Some(QuenchReport {
        energy_before,
        energy_after,
        max_force,
        max_subgradient: measure,
        iterations: work.evaluations,
        stages,
        criterion,
        converged: criterion != StopCriterion::Cap,
    })
}
