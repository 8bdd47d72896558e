//! Hybrid (Hamiltonian) Monte Carlo of all vertex positions at once (Duane et al. 1987).
//!
//! One trajectory: momenta p ~ N(0, T) per component (unit masses), `steps` leapfrog
//! steps of `dt` down the analytic gradient of the model, then Metropolis on
//! dH = dE + dK at temperature T. Leapfrog is reversible and volume preserving, also
//! with the kink of critical-angle bending (each half-step is a shear whose gradient is a
//! function of the positions alone), so the chain samples exp(-E/T) exactly whatever
//! the integration error. At T = 0 the momenta are zero and only dE <= 0 is accepted.
//!
//! The step dt may be adapted during a burn-in (dual averaging of log dt towards a
//! target acceptance probability, Hoffman & Gelman 2014, algorithm 5); afterwards it is
//! frozen at the averaged value and the chain is exact.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::mesh::Vec3;
use crate::model::{Material, Model, Term};
use crate::state::Shell;

/// Each trajectory uses dt (1 + DT_JITTER u), u uniform in [-1, 1).
pub const DT_JITTER: f64 = 0.2;

/// What a scene's `[sampler.hmc]` table says.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HmcParams {
    /// One trajectory after every `every`-th sweep of the chain (>= 1).
    pub every: u64,
    /// Leapfrog steps per trajectory (>= 1).
    pub steps: u32,
    /// Leapfrog time step (the starting value when adapting); finite, > 0.
    pub dt: f64,
    /// Acceptance probability the burn-in adaptation aims at, in (0, 1).
    pub target_acceptance: f64,
    /// Sweeps of the chain during which dt is adapted (0: never).
    pub adapt_sweeps: u64,
}

impl HmcParams {
    /// The first key (relative to `[sampler.hmc]`) with a value out of range, with the
    /// value and the allowed range, for a one-line input error.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.every == 0 {
            return Err(("every", "0: must be an integer >= 1".into()));
        }
        if self.steps == 0 {
            return Err(("steps", "0: must be an integer >= 1".into()));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(("dt", format!("{}: must be finite and > 0", self.dt)));
        }
        if !(self.target_acceptance > 0.0 && self.target_acceptance < 1.0) {
            return Err((
                "target_acceptance",
                format!("{}: must be in (0, 1)", self.target_acceptance),
            ));
        }
        Ok(())
    }
}

/// Dual averaging of log dt (Hoffman & Gelman 2014, algorithm 5, their constants).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepAdaptation {
    /// Trajectories adapted so far.
    pub count: u64,
    /// Running mean of (target - acceptance probability).
    pub h_bar: f64,
    /// log dt is shrunk towards mu = log of the starting dt.
    pub mu: f64,
    /// Weighted average of log dt: the value frozen after the burn-in.
    pub log_dt_bar: f64,
}

const DA_GAMMA: f64 = 0.05;
const DA_T0: f64 = 10.0;
const DA_KAPPA: f64 = 0.75;
/// No adapted dt leaves [dt0 / LIMIT, dt0 * LIMIT]: one freak trajectory early in the
/// burn-in cannot send the step to zero or to infinity.
const DA_LIMIT: f64 = 1e3;

impl StepAdaptation {
    pub fn new(dt0: f64) -> StepAdaptation {
        StepAdaptation {
            count: 0,
            h_bar: 0.0,
            mu: dt0.ln(),
            log_dt_bar: dt0.ln(),
        }
    }

    /// Takes one trajectory's acceptance probability; returns the next dt to try.
    pub fn update(&mut self, acceptance: f64, target: f64) -> f64 {
        self.count += 1;
        let m = self.count as f64;
        let w = 1.0 / (m + DA_T0);
        self.h_bar = (1.0 - w) * self.h_bar + w * (target - acceptance);
        let lim = DA_LIMIT.ln();
        let log_dt =
            (self.mu - m.sqrt() / DA_GAMMA * self.h_bar).clamp(self.mu - lim, self.mu + lim);
        let eta = m.powf(-DA_KAPPA);
        self.log_dt_bar = eta * log_dt + (1.0 - eta) * self.log_dt_bar;
        log_dt.exp()
    }

    /// The step to keep once the burn-in is over.
    pub fn final_dt(&self) -> f64 {
        self.log_dt_bar.exp()
    }
}

/// The checkpointable HMC state of a chain.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HmcState {
    pub params: HmcParams,
    /// The step in use (the adaptation's current iterate during the burn-in).
    pub dt: f64,
    pub adaptation: StepAdaptation,
    /// Set when the burn-in is over and dt has been fixed at the averaged value.
    pub frozen: bool,
}

impl HmcState {
    pub fn new(params: HmcParams) -> HmcState {
        HmcState {
            params,
            dt: params.dt,
            adaptation: StepAdaptation::new(params.dt),
            frozen: params.adapt_sweeps == 0,
        }
    }
}

/// Scratch of a trajectory, allocated once when HMC is enabled.
#[derive(Debug, Clone)]
pub struct HmcBuffers {
    pub x0: Vec<Vec3>,
    pub normals0: Vec<Vec3>,
    pub p: Vec<Vec3>,
    pub grad: Vec<Vec3>,
    /// One entry per triangle (the gradient's scratch).
    pub scratch: Vec<Vec3>,
}

impl HmcBuffers {
    pub fn new(n_vertices: usize, n_triangles: usize) -> HmcBuffers {
        HmcBuffers {
            x0: vec![Vec3::zeros(); n_vertices],
            normals0: vec![Vec3::zeros(); n_triangles],
            p: vec![Vec3::zeros(); n_vertices],
            grad: vec![Vec3::zeros(); n_vertices],
            scratch: vec![Vec3::zeros(); n_triangles],
        }
    }
}

/// HMC attached to a chain: its state and its buffers.
#[derive(Debug, Clone)]
pub struct Hmc {
    pub state: HmcState,
    pub buf: HmcBuffers,
}

/// What one trajectory did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trajectory {
    /// E(end) - E(start), both freshly computed.
    pub delta_e: f64,
    /// delta_e plus the change of the kinetic energy (NaN if the trajectory broke down).
    pub delta_h: f64,
    /// min(1, exp(-dH/T)) (0 for a NaN dH; at T = 0, 1 if dE <= 0 else 0).
    pub acceptance: f64,
    pub accepted: bool,
    /// The step used (the chain's dt with this trajectory's jitter).
    pub dt: f64,
}

/// Fills `p` with independent N(0, t) components (Marsaglia's polar method on `rng`).
/// At t <= 0 the momenta are zero and nothing is drawn.
pub fn draw_momenta(rng: &mut ChaCha8Rng, p: &mut [Vec3], t: f64) {
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(t > 0.0) {
        p.iter_mut().for_each(|v| *v = Vec3::zeros());
        return;
    }
    let sd = t.sqrt();
    let mut spare: Option<f64> = None;
    let mut next = |rng: &mut ChaCha8Rng| -> f64 {
        if let Some(z) = spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * rng.random::<f64>() - 1.0;
            let v = 2.0 * rng.random::<f64>() - 1.0;
            let s = u * u + v * v;
            if s < 1.0 && s > 0.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                spare = Some(v * f);
                return u * f;
            }
        }
    };
    for v in p.iter_mut() {
        let (a, b, c) = (next(rng), next(rng), next(rng));
        *v = Vec3::new(sd * a, sd * b, sd * c);
    }
}

/// Kinetic energy sum |p|^2 / 2 (unit masses).
pub fn kinetic(p: &[Vec3]) -> f64 {
    0.5 * p.iter().map(|v| v.norm_squared()).sum::<f64>()
}

/// `steps` leapfrog (velocity Verlet) steps of `dt` from the shell's positions with
/// momenta `p`. Positions, cached normals and `p` are advanced in place; on return `grad`
/// holds the gradient at the final positions. `steps + 1` gradient evaluations.
#[allow(clippy::too_many_arguments)]
pub fn leapfrog<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    p: &mut [Vec3],
    grad: &mut [Vec3],
    scratch: &mut Vec<Vec3>,
    steps: u32,
    dt: f64,
) {
    leapfrog_on(model, shell, p, grad, scratch, steps, dt, false)
}

/// [`leapfrog`], with the normals and the gradients evaluated on the rayon pool when
/// `pool` (`Shell::refresh_normals_par`, `Model::energy_gradient_smoothed_par`): the
/// same trajectory to the bit, since the pool's gradient is the sequential one's bit for
/// bit (tests/physics/gradient_paths.rs).
#[allow(clippy::too_many_arguments)]
pub fn leapfrog_on<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
    p: &mut [Vec3],
    grad: &mut [Vec3],
    scratch: &mut Vec<Vec3>,
    steps: u32,
    dt: f64,
    pool: bool,
) {
    let mesh = &*model.mesh;
    let half = 0.5 * dt;
    let gradient = |shell: &Shell, grad: &mut [Vec3], scratch: &mut Vec<Vec3>| {
        if pool {
            model.energy_gradient_smoothed_par(shell, 0.0, grad, scratch);
        } else {
            model.gradient(shell, grad, scratch);
        }
    };
    gradient(shell, grad, scratch);
    for s in 0..steps {
        let kick = if s == 0 { half } else { dt };
        for ((x, pv), g) in shell.x.iter_mut().zip(p.iter_mut()).zip(grad.iter()) {
            *pv -= kick * g;
            *x += dt * *pv;
        }
        if pool {
            shell.refresh_normals_par(mesh);
        } else {
            shell.refresh_normals(mesh);
        }
        gradient(shell, grad, scratch);
    }
    if steps > 0 {
        for (pv, g) in p.iter_mut().zip(grad.iter()) {
            *pv -= half * g;
        }
    }
}

/// Metropolis on the trajectory: (accept, acceptance probability). Draws one uniform
/// only when the outcome is uncertain.
pub fn accept(delta_e: f64, delta_h: f64, t: f64, rng: &mut ChaCha8Rng) -> (bool, f64) {
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(t > 0.0) {
        // T = 0 (or a NaN temperature): exact downhill acceptance on the energy alone.
        let ok = delta_e <= 0.0 && delta_e.is_finite();
        return (ok, if ok { 1.0 } else { 0.0 });
    }
    // NaN (a broken-down trajectory) and infinities are never accepted.
    if !delta_h.is_finite() {
        return (false, 0.0);
    }
    if delta_h <= 0.0 {
        return (true, 1.0);
    }
    let a = (-delta_h / t).exp();
    (rng.random::<f64>() < a, a)
}
