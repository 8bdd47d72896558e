//! What the scaling benches share: the meshes of the table, the three model families
//! built through the scene path a user's run takes (`--set sampler.order=...` included),
//! a chain behind a small object-safe trait, and the thread's CPU clock.
#![allow(dead_code)]

use std::path::Path;
use std::sync::Arc;

use vesica::mc::{SweepOrder, VesicleChain};
use vesica::mesh::Mesh;
use vesica::model::{Material, Model, Term};
use vesica::sampler::Chain;
use vesica::scene::parse;
use vesica::spec::{
    make_chains, resolve_types, with_model, ChainSpec, Continuum, ModelSpec, WithModel,
};

/// The meshes of lab/performance.md: N = 752 .. 400 002.
pub const SIZES: [(u32, u32); 6] = [(5, 5), (12, 3), (18, 10), (30, 30), (100, 0), (200, 0)];

/// Temperature and step of every measurement: the start of the bundled anneals.
pub const T: f64 = 1e-3;

/// FvK number of every shell: below the buckling threshold, so a shell at T stays a
/// fluctuating sphere and its energy is stationary (needed for autocorrelation times).
pub const GAMMA: f64 = 170.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// One type, stretching + Seung-Nelson bending.
    SeungNelson,
    /// One type, critical-angle bending with theta_c 1.5 times the sphere's mean
    /// dihedral angle (1/R): thermal fluctuations reach the kink on some edges.
    Critical,
    /// 5% soft vertices (kappa / 20) with a line tension of 0.2 T (weak enough for the
    /// mixed state to be stationary): a displacement and a swap per move.
    TwoComponent,
}

impl Family {
    pub const ALL: [Family; 3] = [Family::SeungNelson, Family::Critical, Family::TwoComponent];

    pub fn name(self) -> &'static str {
        match self {
            Family::SeungNelson => "seung-nelson",
            Family::Critical => "critical",
            Family::TwoComponent => "two-component",
        }
    }

    /// The scene text on mesh (p, q), at FvK number GAMMA for the hard type.
    pub fn scene(self, mesh: &Mesh) -> String {
        let (p, q) = (mesh.p, mesh.q);
        let head = format!("[mesh]\np = {p}\nq = {q}\n[sampler]\nsweeps = 1\nstep = 0.05\n");
        match self {
            Family::SeungNelson => format!("{head}[material]\neps = 2.0\nfvk = {GAMMA}\n"),
            Family::Critical => format!(
                "{head}[material]\neps = 2.0\nfvk = {GAMMA}\n[energy]\nbend = \"critical\"\ntheta_c_deg = {}\n",
                1.5 * (1.0 / mesh.radius).to_degrees()
            ),
            Family::TwoComponent => {
                let k = Continuum::kappa_for_gamma(2.0, GAMMA, mesh.radius);
                format!(
                    "{head}[material]\nline_tension = {}\n\
                     [[material.types]]\nname = \"hard\"\neps = 2.0\nkappa = {k:e}\nfraction = 0.95\n\
                     [[material.types]]\nname = \"soft\"\neps = 2.0\nkappa = {:e}\nfraction = 0.05\n",
                    0.2 * T,
                    k / 20.0
                )
            }
        }
    }
}

/// A chain of any model, as the benches drive it.
pub trait Probe: Send {
    fn sweep(&mut self, t: f64);
    fn energy(&self) -> f64;
    fn n(&self) -> usize;
    /// Accepted / attempted displacements so far.
    fn acceptance(&self) -> f64;
    /// Attempted and accepted displacements so far.
    fn counts(&self) -> (u64, u64);
    /// Heap bytes of the mesh (shared by all chains of a run) and of this chain.
    fn bytes(&self) -> (usize, usize);
    fn boxed_clone(&self) -> Box<dyn Probe>;
    fn step(&mut self) -> &mut f64;
    fn set_lookahead(&mut self, on: bool);
    /// The colour order's phases on the rayon pool (true) or on the calling thread.
    fn set_parallel(&mut self, on: bool);
    /// Colours of the mesh and the colour order's swap rounds per sweep (0 without).
    fn colour_phases(&self) -> (usize, usize);
    /// Positions, types and energies of `other` (a chain of the same model), with their
    /// caches and swap lists; this chain keeps its own stream, order and counters.
    fn take_configuration(&mut self, other: &dyn Probe);
    fn state_json(&self) -> String;
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Probe for VesicleChain<M, B, L, P> {
    fn sweep(&mut self, t: f64) {
        Chain::sweep(self, t)
    }
    fn energy(&self) -> f64 {
        self.energy.total()
    }
    fn n(&self) -> usize {
        self.shell.x.len()
    }
    fn acceptance(&self) -> f64 {
        self.stats.displacement.rate()
    }
    fn counts(&self) -> (u64, u64) {
        (
            self.stats.displacement.tried,
            self.stats.displacement.accepted,
        )
    }
    fn bytes(&self) -> (usize, usize) {
        (self.model.mesh.heap_bytes(), self.heap_bytes())
    }
    fn boxed_clone(&self) -> Box<dyn Probe> {
        Box::new(self.clone())
    }
    fn step(&mut self) -> &mut f64 {
        &mut self.step
    }
    fn set_lookahead(&mut self, on: bool) {
        VesicleChain::set_lookahead(self, on)
    }
    fn set_parallel(&mut self, on: bool) {
        VesicleChain::set_parallel(self, on)
    }
    fn colour_phases(&self) -> (usize, usize) {
        (
            self.model.mesh.colouring().n_colours(),
            self.colour_swap_rounds().map_or(0, |r| r.0),
        )
    }
    fn take_configuration(&mut self, other: &dyn Probe) {
        let mut st: vesica::mc::ChainState =
            serde_json::from_str(&other.state_json()).expect("a chain state");
        let mine = self.state();
        st.rng = mine.rng;
        st.order = mine.order;
        st.stats = mine.stats;
        st.step = mine.step;
        *self = VesicleChain::from_state(self.model.clone(), st);
    }
    fn state_json(&self) -> String {
        serde_json::to_string(&self.state()).expect("serialisable")
    }
}

/// Target displacement acceptance of `tune_step`.
pub const ACCEPTANCE: f64 = 0.4;

/// Burn-in with step tuning (allowed there, never while measuring): `sweeps` sweeps at
/// T, the step scaled every 10 sweeps towards displacement acceptance ACCEPTANCE.
/// Returns the tuned step.
pub fn tune_step(c: &mut dyn Probe, sweeps: usize) -> f64 {
    let mut last = (0u64, 0u64);
    for k in 1..=sweeps {
        c.sweep(T);
        if k % 10 == 0 {
            let (tried, acc) = c.counts();
            let rate = (acc - last.1) as f64 / (tried - last.0).max(1) as f64;
            last = (tried, acc);
            let s = c.step();
            *s *= (rate / ACCEPTANCE).clamp(0.5, 2.0).powf(0.5);
        }
    }
    *c.step()
}

struct Build<'a> {
    scene: &'a vesica::scene::Scene,
    types: &'a [vesica::spec::TypeInfo],
}

impl WithModel for Build<'_> {
    type Output = Box<dyn Probe>;
    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Box<dyn Probe> {
        let model = Arc::new(model);
        Box::new(
            make_chains(&ChainSpec::of(self.scene), &model, self.types, 1, None)
                .pop()
                .unwrap(),
        )
    }
}

/// A fresh chain (seed 1) of `family` on `mesh` with sweep order `order`.
pub fn chain(mesh: &Arc<Mesh>, family: Family, order: SweepOrder) -> Box<dyn Probe> {
    let text = family.scene(mesh);
    let set = [format!("sampler.order={}", order.name())];
    let loaded = parse(Path::new("bench.toml"), &text, &set).expect("bench scene");
    let scene = loaded.scene;
    let types = resolve_types(&scene, mesh, Path::new("bench.toml")).expect("types");
    with_model(
        &ModelSpec::of(&scene),
        mesh.clone(),
        &types,
        Build {
            scene: &scene,
            types: &types,
        },
    )
}

/// CPU seconds used by the calling thread (not wall time: the machine may be shared).
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Criterion measured in the bench thread's CPU time instead of wall time: on a shared
/// machine the wall clock also counts the time other processes hold the core.
pub struct ThreadCpu;

static WALL: criterion::measurement::WallTime = criterion::measurement::WallTime;

impl criterion::measurement::Measurement for ThreadCpu {
    type Intermediate = f64;
    type Value = std::time::Duration;
    fn start(&self) -> f64 {
        thread_cpu_seconds()
    }
    fn end(&self, t0: f64) -> std::time::Duration {
        std::time::Duration::from_secs_f64((thread_cpu_seconds() - t0).max(0.0))
    }
    fn add(&self, a: &std::time::Duration, b: &std::time::Duration) -> std::time::Duration {
        *a + *b
    }
    fn zero(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }
    fn to_f64(&self, v: &std::time::Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn criterion::measurement::ValueFormatter {
        criterion::measurement::Measurement::formatter(&WALL)
    }
}
