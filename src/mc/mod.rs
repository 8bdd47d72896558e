//! Monte Carlo moves on one shell: the displacement of a vertex (in the sweep order of
//! `order`) and the swap of the types of a random unlike pair, each accepted by Metropolis (T = 0: downhill or
//! level only), and optionally a hybrid Monte Carlo trajectory of all vertices after
//! every few sweeps (`hmc`). One `VesicleChain` owns its RNG stream, so chains are
//! independent of the thread that runs them.

mod colour;
pub mod hmc;
mod lookahead;
pub mod order;

use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::mesh::Vec3;
use crate::model::{Displacement, Energies, Material, Model, Term};
use crate::sampler::Chain;
use crate::state::Shell;

pub use colour::{CHUNK as COLOUR_CHUNK, MAX_ROUNDS as COLOUR_MAX_ROUNDS};
pub use hmc::{HmcParams, HmcState, StepAdaptation, Trajectory};
pub use lookahead::LOOKAHEAD_MIN_VERTICES;
pub use order::{SweepOrder, BLOCK};

/// Metropolis acceptance of an energy change at temperature t. A NaN change is never
/// accepted; at t = 0 only dE <= 0 is.
#[inline(always)]
pub fn metropolis(de: f64, t: f64, rng: &mut ChaCha8Rng) -> bool {
    if de <= 0.0 {
        return true;
    }
    // Written so that a NaN temperature also rejects.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(t > 0.0) {
        return false;
    }
    rng.random::<f64>() < (-de / t).exp()
}

/// Metropolis with the uniform u in [0, 1) given (the colour order's counter-based
/// draws): the same rule as `metropolis`.
#[inline(always)]
pub fn metropolis_with(de: f64, t: f64, u: f64) -> bool {
    if de <= 0.0 {
        return true;
    }
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(t > 0.0) {
        return false;
    }
    u < (-de / t).exp()
}

/// The smallest step the stage adaptation sets (in edge lengths): a floor, so that the
/// zero-temperature stages at an anneal's end, which reject nearly every move, cannot
/// halve the step towards underflow.
pub const MIN_STEP: f64 = 1e-7;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Counter {
    pub tried: u64,
    pub accepted: u64,
}

impl Counter {
    /// The moves counted since an earlier reading of this counter (none, rate NaN, when
    /// the reading is not earlier: a population clone inherits its parent's counters).
    pub fn since(&self, earlier: &Counter) -> Counter {
        match (
            self.tried.checked_sub(earlier.tried),
            self.accepted.checked_sub(earlier.accepted),
        ) {
            (Some(tried), Some(accepted)) => Counter { tried, accepted },
            _ => Counter::default(),
        }
    }

    pub fn rate(&self) -> f64 {
        if self.tried == 0 {
            f64::NAN
        } else {
            self.accepted as f64 / self.tried as f64
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MoveStats {
    pub displacement: Counter,
    pub swap: Counter,
    /// Hybrid Monte Carlo trajectories (absent from checkpoints written before HMC).
    #[serde(default)]
    pub hmc: Counter,
}

/// Picks unlike pairs uniformly: a type pair with probability n_a n_b / sum, then a
/// member of each. The proposal is symmetric because swaps conserve the counts.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TypeSwapper {
    members: Vec<Vec<u32>>,
    /// Each vertex's index in its type's member list.
    index_in_type: Vec<u32>,
    /// (type a, type b, cumulative weight) for every pair a < b with n_a n_b > 0.
    pairs: Vec<(u8, u8, u64)>,
}

impl TypeSwapper {
    pub fn new(types: &[u8], n_types: usize) -> TypeSwapper {
        let mut members = vec![Vec::new(); n_types];
        let mut index_in_type = vec![0u32; types.len()];
        for (v, &t) in types.iter().enumerate() {
            index_in_type[v] = members[t as usize].len() as u32;
            members[t as usize].push(v as u32);
        }
        let mut pairs = Vec::new();
        let mut cum = 0u64;
        for a in 0..n_types {
            for b in a + 1..n_types {
                let w = members[a].len() as u64 * members[b].len() as u64;
                if w > 0 {
                    cum += w;
                    pairs.push((a as u8, b as u8, cum));
                }
            }
        }
        TypeSwapper {
            members,
            index_in_type,
            pairs,
        }
    }

    pub fn heap_bytes(&self) -> usize {
        let lists: usize = self.members.iter().map(|m| 4 * m.capacity()).sum();
        lists
            + self.members.capacity() * std::mem::size_of::<Vec<u32>>()
            + 4 * self.index_in_type.capacity()
            + self.pairs.capacity() * std::mem::size_of::<(u8, u8, u64)>()
    }

    pub fn has_pairs(&self) -> bool {
        !self.pairs.is_empty()
    }

    #[inline(always)]
    fn pick(&self, rng: &mut ChaCha8Rng) -> (usize, usize) {
        let (a, b) = if self.pairs.len() == 1 {
            (self.pairs[0].0, self.pairs[0].1)
        } else {
            let w = rng.random_range(0..self.pairs.last().unwrap().2);
            let k = self.pairs.partition_point(|p| p.2 <= w);
            (self.pairs[k].0, self.pairs[k].1)
        };
        let (ma, mb) = (&self.members[a as usize], &self.members[b as usize]);
        let i = ma[rng.random_range(0..ma.len())] as usize;
        let j = mb[rng.random_range(0..mb.len())] as usize;
        (i, j)
    }

    #[inline(always)]
    fn commit(&mut self, types: &mut [u8], i: usize, j: usize) {
        let (a, b) = (types[i], types[j]);
        let (si, sj) = (self.index_in_type[i], self.index_in_type[j]);
        self.members[a as usize][si as usize] = j as u32;
        self.members[b as usize][sj as usize] = i as u32;
        self.index_in_type.swap(i, j);
        types.swap(i, j);
    }
}

#[derive(Clone)]
pub struct VesicleChain<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    pub model: Arc<Model<M, B, L, P>>,
    pub shell: Shell,
    /// Running energy, updated incrementally by every accepted move.
    pub energy: Energies,
    pub rng: ChaCha8Rng,
    /// Half-width zeta of the displacement box.
    pub step: f64,
    pub stats: MoveStats,
    /// The displacement counter when the current step-adaptation stage began (None: no
    /// stage ended yet, or the step is fixed).
    stage_mark: Option<Counter>,
    swapper: TypeSwapper,
    /// Scratch for the proposed move (new star normals), reused by every move.
    scratch: Displacement,
    /// Sweeps this chain has done (decides when an HMC trajectory is due).
    pub sweeps: u64,
    /// Hybrid Monte Carlo, when enabled: its state and its buffers (allocated once).
    hmc: Option<Box<hmc::Hmc>>,
    /// Which vertices a sweep displaces, in which order (`SweepOrder::Random` by default:
    /// the order every run used before the choice existed).
    order: SweepOrder,
    /// Scratch of the blocked order (block permutation, visits inside a block), sized
    /// once when the order is set, so a sweep allocates nothing.
    visits: order::Visits,
    /// Prefetch the next move's vertex (random order on meshes too large for L2;
    /// changes timings only, never results).
    lookahead: bool,
    /// The colour order's buffers (None for the other orders).
    colour: Option<Box<colour::ColourScratch>>,
    /// Whether the colour order's phases run on the rayon pool (true) or on the calling
    /// thread: a chain that has a thread of its own gains nothing from the pool. Timings
    /// only: the trajectory is the same either way.
    parallel: bool,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> VesicleChain<M, B, L, P> {
    pub fn new(
        model: Arc<Model<M, B, L, P>>,
        shell: Shell,
        n_types: usize,
        rng: ChaCha8Rng,
        step: f64,
    ) -> Self {
        let energy = model.energies(&shell);
        let swapper = TypeSwapper::new(&shell.types, n_types);
        VesicleChain {
            model,
            shell,
            energy,
            rng,
            step,
            stats: MoveStats::default(),
            stage_mark: None,
            swapper,
            scratch: Displacement::default(),
            sweeps: 0,
            hmc: None,
            order: SweepOrder::Random,
            visits: order::Visits::default(),
            lookahead: false,
            colour: None,
            parallel: true,
        }
        .with_lookahead_for_size()
    }

    /// The same chain with another sweep order (for a fresh chain; a chain rebuilt by
    /// `from_state` carries its order).
    pub fn with_order(mut self, order: SweepOrder) -> Self {
        self.set_order(order);
        self
    }

    fn with_lookahead_for_size(mut self) -> Self {
        self.lookahead = self.shell.x.len() >= LOOKAHEAD_MIN_VERTICES && !self.swaps();
        self
    }

    /// Whether each move attempts a type swap (several types, both present).
    fn swaps(&self) -> bool {
        M::TYPED && self.swapper.has_pairs()
    }

    /// Ends a step-adaptation stage: the next stage's step is this one's times the
    /// ratio of the stage's displacement acceptance to `target`, the factor held to
    /// [1/2, 2] and the step to [`MIN_STEP`, 1]. Called between sweeps only, so within a
    /// stage the proposal is fixed and the stage an exact Metropolis chain. A stage
    /// without a tried displacement leaves the step as it is.
    pub fn adapt_step(&mut self, target: f64) {
        let now = self.stats.displacement;
        let stage = now.since(&self.stage_mark.unwrap_or_default());
        if stage.tried > 0 {
            let factor = (stage.rate() / target).clamp(0.5, 2.0);
            self.step = (self.step * factor).clamp(MIN_STEP, 1.0);
        }
        self.stage_mark = Some(now);
    }

    /// Turns the random order's prefetch of the next moves' vertices on or off (it is on
    /// from `LOOKAHEAD_MIN_VERTICES` vertices, for chains without type swaps: with them,
    /// the swap's own random pair costs as much again and the lookahead measured slower).
    /// Timings only: the trajectory is the same. Ignored for chains with swaps.
    pub fn set_lookahead(&mut self, on: bool) {
        self.lookahead = on && !self.swaps();
    }

    fn set_order(&mut self, order: SweepOrder) {
        self.order = order;
        self.visits = order::Visits::new(order, self.shell.x.len());
        self.colour = (order == SweepOrder::Colour).then(|| {
            Box::new(colour::ColourScratch::new(
                &self.model.mesh,
                &self.shell.types,
                self.swaps(),
            ))
        });
    }

    /// Runs the colour order's phases on the rayon pool (`true`, the default) or on the
    /// calling thread. Timings only: the trajectory is bitwise the same.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
    }

    /// The colour order's swap rounds per sweep and candidate pairs per round (None for
    /// the other orders).
    pub fn colour_swap_rounds(&self) -> Option<(usize, usize)> {
        self.colour.as_deref().map(|c| (c.rounds, c.candidates))
    }

    pub fn order(&self) -> SweepOrder {
        self.order
    }

    /// Bytes this chain holds on the heap besides the shared model: its shell, the swap
    /// lists, the order's scratch and the HMC buffers.
    pub fn heap_bytes(&self) -> usize {
        let hmc = self.hmc.as_deref().map_or(0, |h| {
            let b = &h.buf;
            std::mem::size_of::<hmc::Hmc>()
                + std::mem::size_of::<Vec3>()
                    * [&b.x0, &b.normals0, &b.p, &b.grad, &b.scratch]
                        .iter()
                        .map(|v| v.capacity())
                        .sum::<usize>()
        });
        self.shell.heap_bytes()
            + self.swapper.heap_bytes()
            + 4 * (self.visits.blocks.capacity() + self.visits.inner.capacity())
            + self.colour.as_deref().map_or(0, |c| c.heap_bytes())
            + hmc
    }

    /// Enables HMC trajectories (`params` must pass `HmcParams::check`). For a fresh
    /// chain: a chain rebuilt by `from_state` already carries its HMC state.
    pub fn with_hmc(mut self, params: HmcParams) -> Self {
        self.set_hmc(Some(hmc::HmcState::new(params)));
        self
    }

    fn set_hmc(&mut self, state: Option<HmcState>) {
        if let Some(p) = state.as_ref().map(|s| s.params) {
            assert!(
                p.check().is_ok(),
                "invalid HMC parameters {p:?}: {:?}",
                p.check()
            );
        }
        self.hmc = state.map(|state| {
            Box::new(hmc::Hmc {
                state,
                buf: hmc::HmcBuffers::new(self.shell.x.len(), self.model.mesh.triangles.len()),
            })
        });
    }

    /// The HMC state (parameters, the step in use, the adaptation), if enabled.
    pub fn hmc(&self) -> Option<&HmcState> {
        self.hmc.as_ref().map(|h| &h.state)
    }

    /// The leapfrog step in use, if HMC is enabled.
    pub fn hmc_dt(&self) -> Option<f64> {
        self.hmc().map(|h| h.dt)
    }

    /// One HMC trajectory at temperature t with the current step (no adaptation; a
    /// sweep calls this when a trajectory is due). On rejection positions and cached
    /// normals are restored bit for bit; on acceptance the running energy is the fresh
    /// energy of the new configuration. Panics if HMC is not enabled.
    pub fn hmc_trajectory(&mut self, t: f64) -> Trajectory {
        let h = self
            .hmc
            .as_deref_mut()
            .expect("hmc_trajectory on a chain without HMC (use with_hmc)");
        let steps = h.state.params.steps;
        // The step is jittered per trajectory (independently of the state, so detailed
        // balance holds): with a fixed trajectory time, modes whose period divides it
        // would come back to where they started and never equilibrate.
        let dt = h.state.dt * (1.0 + hmc::DT_JITTER * (2.0 * self.rng.random::<f64>() - 1.0));
        let b = &mut h.buf;
        b.x0.copy_from_slice(&self.shell.x);
        b.normals0.copy_from_slice(&self.shell.normals);
        let e0 = self.model.energies(&self.shell);
        hmc::draw_momenta(&mut self.rng, &mut b.p, t);
        let k0 = hmc::kinetic(&b.p);
        // On the pool when this chain has it and the shell is large enough: the same
        // trajectory to the bit.
        let pool = self.parallel
            && rayon::current_num_threads() > 1
            && self.shell.x.len() >= crate::model::PAR_MIN_VERTICES;
        hmc::leapfrog_on(
            &self.model,
            &mut self.shell,
            &mut b.p,
            &mut b.grad,
            &mut b.scratch,
            steps,
            dt,
            pool,
        );
        let e1 = self.model.energies(&self.shell);
        let delta_e = e1.total() - e0.total();
        let delta_h = delta_e + (hmc::kinetic(&b.p) - k0);
        let (accepted, acceptance) = hmc::accept(delta_e, delta_h, t, &mut self.rng);
        self.stats.hmc.tried += 1;
        if accepted {
            self.energy = e1;
            self.stats.hmc.accepted += 1;
        } else {
            self.shell.x.copy_from_slice(&b.x0);
            self.shell.normals.copy_from_slice(&b.normals0);
        }
        Trajectory {
            delta_e,
            delta_h,
            acceptance,
            accepted,
            dt,
        }
    }

    /// The trajectory due after a sweep, with the burn-in adaptation of dt.
    #[inline(never)]
    fn scheduled_trajectory(&mut self, t: f64) {
        let sweeps = self.sweeps;
        let h = self.hmc.as_deref().expect("called only with HMC");
        let adapting = !h.state.frozen && sweeps <= h.state.params.adapt_sweeps;
        let tr = self.hmc_trajectory(t);
        let h = self.hmc.as_deref_mut().expect("called only with HMC");
        if adapting {
            let target = h.state.params.target_acceptance;
            h.state.dt = h.state.adaptation.update(tr.acceptance, target);
        }
    }

    /// Ends the burn-in: dt is fixed at the adaptation's average from here on.
    #[inline(never)]
    fn freeze_hmc(&mut self) {
        if let Some(h) = self.hmc.as_deref_mut() {
            if h.state.adaptation.count > 0 {
                h.state.dt = h.state.adaptation.final_dt();
            }
            h.state.frozen = true;
        }
    }

    /// One displacement attempt of a random vertex at temperature t.
    #[inline(always)]
    pub fn displacement_move(&mut self, t: f64) {
        let n = self.shell.x.len();
        let v = self.rng.random_range(0..n as u32) as usize;
        let d = self.draw_box();
        if self.lookahead {
            self.prefetch_next(n);
        }
        self.attempt(v, d, t);
    }

    /// One displacement attempt of vertex v at temperature t (the box, the proposal and
    /// Metropolis; the choice of v is the sweep order's).
    #[inline(always)]
    pub fn displace(&mut self, v: usize, t: f64) {
        let d = self.draw_box();
        self.attempt(v, d, t);
    }

    /// A displacement uniform in the box [-zeta, zeta]^3 (x, y, z drawn in that order).
    #[inline(always)]
    fn draw_box(&mut self) -> Vec3 {
        let z = self.step;
        Vec3::new(
            z * (2.0 * self.rng.random::<f64>() - 1.0),
            z * (2.0 * self.rng.random::<f64>() - 1.0),
            z * (2.0 * self.rng.random::<f64>() - 1.0),
        )
    }

    #[inline(always)]
    fn attempt(&mut self, v: usize, d: Vec3, t: f64) {
        let de = self
            .model
            .propose(&self.shell, v, self.shell.x[v] + d, &mut self.scratch);
        self.stats.displacement.tried += 1;
        if metropolis(de.total(), t, &mut self.rng) {
            self.model.apply(&mut self.shell, &self.scratch);
            self.energy += de;
            self.stats.displacement.accepted += 1;
        }
    }

    /// The blocked order's sweep (see `order`): blocks in a random order, the vertices of
    /// each block in a random order, a swap attempt after each displacement as always.
    #[inline(never)]
    fn blocked_sweep(&mut self, t: f64) {
        let n = self.shell.x.len();
        self.visits.shuffle_blocks(&mut self.rng);
        for k in 0..self.visits.blocks.len() {
            let b = self.visits.blocks[k] as usize;
            self.visits.shuffle_block(b, n, &mut self.rng);
            for i in 0..self.visits.inner.len() {
                let v = self.visits.inner[i] as usize;
                self.displace(v, t);
                self.swap_move(t);
            }
        }
    }

    /// One type-swap attempt at temperature t (a no-op for one-type shells).
    #[inline(always)]
    pub fn swap_move(&mut self, t: f64) {
        if !M::TYPED || !self.swapper.has_pairs() {
            return;
        }
        let (i, j) = self.swapper.pick(&mut self.rng);
        let de = self.model.swap_delta(&self.shell, i, j);
        self.stats.swap.tried += 1;
        if metropolis(de.total(), t, &mut self.rng) {
            self.swapper.commit(&mut self.shell.types, i, j);
            self.energy += de;
            self.stats.swap.accepted += 1;
        }
    }

    /// Recomputes the energy from scratch; returns (fresh, running - fresh) and
    /// re-synchronises the running value.
    pub fn resync(&mut self) -> (Energies, f64) {
        let fresh = self.model.energies(&self.shell);
        let drift = self.energy.total() - fresh.total();
        debug_assert!(
            drift.abs() <= 1e-8 * fresh.total().abs().max(1.0),
            "running energy drifted by {drift} from {}",
            fresh.total()
        );
        self.energy = fresh;
        (fresh, drift)
    }
}

/// Everything of a chain that a checkpoint must keep to continue it exactly (the member
/// lists of the swapper included: their order decides which pair a draw picks). Its
/// own type, not a `Shell`: it is the serialised form (flat positions, no cached
/// normals, which `from_state` recomputes bit for bit), with the chain's RNG, energies
/// and counters beside the configuration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChainState {
    pub x: Vec<[f64; 3]>,
    pub types: Vec<u8>,
    pub energy: Energies,
    pub rng: ChaCha8Rng,
    pub step: f64,
    pub stats: MoveStats,
    pub swapper: TypeSwapper,
    /// Sweeps done by the chain (absent from checkpoints written before HMC: 0).
    #[serde(default)]
    pub sweeps: u64,
    /// HMC state when enabled (absent from older checkpoints: disabled).
    #[serde(default)]
    pub hmc: Option<HmcState>,
    /// The sweep order (absent from checkpoints of random-order chains, which is every
    /// checkpoint written before the choice existed). Sweeps are whole between
    /// checkpoints and every later choice is drawn from `rng`, so this is all the order
    /// needs to continue bit for bit.
    #[serde(default, skip_serializing_if = "SweepOrder::is_random")]
    pub order: SweepOrder,
    /// The displacement counter at the start of the current step-adaptation stage
    /// (absent unless `[sampler.step_adapt]` ended a stage).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage_mark: Option<Counter>,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> VesicleChain<M, B, L, P> {
    pub fn state(&self) -> ChainState {
        ChainState {
            x: self.shell.x.iter().map(|v| [v.x, v.y, v.z]).collect(),
            types: self.shell.types.clone(),
            energy: self.energy,
            rng: self.rng.clone(),
            step: self.step,
            stats: self.stats,
            // The colour order draws its pairs without the member lists and does not
            // keep them: a checkpoint gets them rebuilt from the types (what a resumed
            // colour chain never reads, but what the checkpoint's checks verify).
            swapper: if self.order == SweepOrder::Colour {
                TypeSwapper::new(&self.shell.types, self.swapper.members.len())
            } else {
                self.swapper.clone()
            },
            sweeps: self.sweeps,
            hmc: self.hmc().cloned(),
            order: self.order,
            stage_mark: self.stage_mark,
        }
    }

    /// Rebuilds a chain; the cached normals are recomputed, bit for bit as they were.
    pub fn from_state(model: Arc<Model<M, B, L, P>>, st: ChainState) -> Self {
        let x = st.x.iter().map(|a| Vec3::new(a[0], a[1], a[2])).collect();
        let shell = Shell::new(&model.mesh, x, st.types);
        let mut chain = VesicleChain {
            model,
            shell,
            energy: st.energy,
            rng: st.rng,
            step: st.step,
            stats: st.stats,
            stage_mark: st.stage_mark,
            swapper: st.swapper,
            scratch: Displacement::default(),
            sweeps: st.sweeps,
            hmc: None,
            order: SweepOrder::Random,
            visits: order::Visits::default(),
            lookahead: false,
            colour: None,
            parallel: true,
        }
        .with_lookahead_for_size();
        chain.set_hmc(st.hmc);
        chain.set_order(st.order);
        chain
    }
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Chain for VesicleChain<M, B, L, P> {
    fn energy(&self) -> f64 {
        self.energy.total()
    }

    fn sweep(&mut self, t: f64) {
        match self.order {
            SweepOrder::Random => {
                for _ in 0..self.shell.x.len() {
                    self.displacement_move(t);
                    self.swap_move(t);
                }
            }
            SweepOrder::Sequential => {
                for v in 0..self.shell.x.len() {
                    self.displace(v, t);
                    self.swap_move(t);
                }
            }
            SweepOrder::Blocked => self.blocked_sweep(t),
            SweepOrder::Colour => self.colour_sweep(t),
        }
        self.sweeps += 1;
        // One branch per sweep when HMC is off.
        if let Some(h) = self.hmc.as_deref() {
            let (due, freeze) = (
                self.sweeps.is_multiple_of(h.state.params.every),
                !h.state.frozen && self.sweeps >= h.state.params.adapt_sweeps,
            );
            if due {
                self.scheduled_trajectory(t);
            }
            if freeze {
                self.freeze_hmc();
            }
        }
    }
}

/// A vesicle chain's clone: the whole chain (positions, types, energies, caches, swap
/// lists, step size, move counters) on a new stream.
impl<M, B, L, P> crate::sampler::Respawn for VesicleChain<M, B, L, P>
where
    M: Material,
    B: Term<M>,
    L: Term<M>,
    P: Term<M>,
{
    fn respawn(&self, rng: ChaCha8Rng) -> Self {
        let mut c = self.clone();
        c.rng = rng;
        c
    }
}
