//! The static/dynamic boundary. Below it, the engine and its chains are monomorphised
//! for the scene's energy terms (the move loop dispatches statically); above it, the
//! driver is compiled once and calls the ensemble through `dyn Ensemble`, once per block
//! of sweeps, never per move.
//!
//! Engines: `Tempering` (a ladder of slots with exchanges; with a parameter ladder each
//! slot also has its own Hamiltonian; independent restarts are the same engine without
//! exchanges) and `Population` (population annealing).

use std::sync::Arc;

use rayon::prelude::*;

use super::quench::QuenchWatch;
use crate::io::best::{Best, PopulationRecord};
use crate::io::writer::Frame;
use crate::mc::{ChainState, MoveStats, VesicleChain};
use crate::mesh::{Mesh, Vec3};
use crate::minimize::{self, QuenchOptions, QuenchReport};
use crate::model::{Energies, Material, Model, Parameter, Term};
use crate::sampler::{
    EngineState, ExchangeStats, Population, PopulationOptions, PopulationState, Resampling,
    TemperaturePlan, Tempering,
};
use crate::scene::{self, LadderKey, SamplerKind, Scene};
use crate::setup::{make_chains, stream, with_model, Initial, TypeInfo, WithModel};
use crate::state::Shell;

/// One slot's measurement at a sample: the fresh energy, the running energy's drift
/// from it, and the replica's move counters.
#[derive(Debug, Clone, Copy)]
pub struct SlotReading {
    pub replica: usize,
    pub energy: Energies,
    pub drift: f64,
    pub stats: MoveStats,
}

/// Everything a checkpoint needs of the chains and the engine.
pub struct EnsembleState {
    pub chains: Vec<ChainState>,
    pub engine: EngineState,
    pub population: Option<PopulationState>,
}

/// What the driver needs of a run's chains, whatever the energy terms.
pub trait Ensemble: Send {
    fn slots(&self) -> usize;
    fn n_vertices(&self) -> usize;
    fn term_names(&self) -> Vec<&'static str>;
    /// Sweeps `first .. first + count` of every replica, in parallel, each slot at the
    /// plan's temperature for each sweep (population: held per temperature step).
    fn run_block(&mut self, first: u64, count: u64, plan: &TemperaturePlan);
    /// One exchange round between neighbouring slots at these temperatures.
    fn exchange(&mut self, temperatures: &[f64]);
    fn adapt_ladder(&mut self);
    fn reset_exchange_stats(&mut self);
    fn ladder(&self) -> &[f64];
    fn replica_in_slot(&self) -> &[usize];
    fn exchange_stats(&self) -> Option<&ExchangeStats>;
    /// The slots whose configurations count for the ground state: slot 0 of a ladder,
    /// every slot of restarts and of a population.
    fn target_slots(&self) -> usize;
    /// Recomputes every replica's energy (re-synchronising the running value), in slot order.
    fn read_slots(&mut self) -> Vec<SlotReading>;
    /// The configurations of every slot, slot 0 first.
    fn frame(&self, step: u64) -> Frame;
    /// One slot's configuration, with its fresh energy.
    fn snapshot(&self, step: u64, slot: usize) -> Best;
    /// The term and vertex that make a slot's energy non-finite.
    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)>;
    fn state(&self) -> EnsembleState;
    /// Relaxes every slot's configuration to its local minimum, in parallel, slot k
    /// reporting to job k of `watch`. None if the watch stopped it: then no slot changed.
    fn quench(&mut self, opts: &QuenchOptions, watch: &QuenchWatch) -> Option<Vec<QuenchReport>>;
    /// Relaxes a copy of a configuration under slot 0's Hamiltonian, reporting to job
    /// `job` of `watch` (None if stopped).
    fn quench_copy(
        &self,
        best: &Best,
        opts: &QuenchOptions,
        watch: &QuenchWatch,
        job: usize,
    ) -> Option<(QuenchReport, Vec<[f64; 3]>)>;
    /// Fresh energies of every slot.
    fn energies(&self) -> Vec<Energies>;
    /// Displacement moves attempted by all replicas.
    fn moves(&self) -> u64;
    /// Displacement acceptance of each replica over the whole run.
    fn acceptance(&self) -> Vec<f64>;
    /// Population annealing's record.
    fn population(&self) -> Option<PopulationRecord>;
    /// The sweep of the plan whose temperatures the slots had at `sweep`: itself, except
    /// for a population, which holds each temperature step at the schedule's value at
    /// the step's last sweep.
    fn plan_sweep(&self, sweep: u64) -> u64;
}

type Chain<M, B, L, P> = VesicleChain<M, B, L, P>;
type SharedModel<M, B, L, P> = Arc<Model<M, B, L, P>>;

enum Engine<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    Tempering(Tempering<Chain<M, B, L, P>>),
    Population {
        pop: Population<Chain<M, B, L, P>>,
        /// Sweeps per temperature step.
        every: u64,
        /// The slot structure of a population: identity, every base temperature 1.
        identity: Vec<usize>,
        ones: Vec<f64>,
    },
}

struct VesicleEnsemble<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    /// The Hamiltonian of each slot (one shared model unless a parameter ladder).
    models: Vec<Arc<Model<M, B, L, P>>>,
    hamiltonian_ladder: bool,
    targets: usize,
    engine: Engine<M, B, L, P>,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> VesicleEnsemble<M, B, L, P> {
    fn chains(&self) -> &[Chain<M, B, L, P>] {
        match &self.engine {
            Engine::Tempering(t) => &t.chains,
            Engine::Population { pop, .. } => &pop.chains,
        }
    }

    fn chain_in(&self, slot: usize) -> &Chain<M, B, L, P> {
        &self.chains()[self.replica_in_slot()[slot]]
    }

    /// After an exchange of a Hamiltonian ladder: every replica runs its new slot's model
    /// (its running energy recomputed under it).
    fn follow_slots(&mut self) {
        let Engine::Tempering(t) = &mut self.engine else {
            return;
        };
        for (r, chain) in t.chains.iter_mut().enumerate() {
            let m = &self.models[t.slot_of_replica[r]];
            if !Arc::ptr_eq(&chain.model, m) {
                chain.model = m.clone();
                chain.energy = m.energies(&chain.shell);
            }
        }
    }
}

/// The log acceptance ratio of swapping replica a in slot s (temperature t_s,
/// Hamiltonian H_s) with replica b in slot t = s + 1 (t_t, H_t), given
/// `e_s = (H_s(a), H_s(b))` and `e_t = (H_t(a), H_t(b))`:
/// beta_s [H_s(a) - H_s(b)] + beta_t [H_t(b) - H_t(a)], the ratio of the joint Boltzmann
/// weights after and before the swap (a T = 0 slot contributes 0 for an unchanged
/// energy). Equal Hamiltonians and temperatures give exactly 0 for equal inputs.
pub fn hamiltonian_log_ratio(
    (t_s, t_t): (f64, f64),
    (e_s_a, e_s_b): (f64, f64),
    (e_t_a, e_t_b): (f64, f64),
) -> f64 {
    beta_times(1.0 / t_s, e_s_a - e_s_b) + beta_times(1.0 / t_t, e_t_b - e_t_a)
}

/// beta * dE with 0 * inf = 0 (a T = 0 slot and an unchanged energy).
fn beta_times(beta: f64, de: f64) -> f64 {
    if de == 0.0 {
        0.0
    } else {
        beta * de
    }
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Ensemble for VesicleEnsemble<M, B, L, P> {
    fn slots(&self) -> usize {
        self.chains().len()
    }

    fn n_vertices(&self) -> usize {
        self.models[0].mesh.n_vertices()
    }

    fn term_names(&self) -> Vec<&'static str> {
        self.models[0].term_names()
    }

    fn run_block(&mut self, first: u64, count: u64, plan: &TemperaturePlan) {
        match &mut self.engine {
            Engine::Tempering(t) => {
                let ladder = t.ladder.clone();
                t.run_sweeps(first, count, |slot, sweep| {
                    ladder[slot] * plan.factor(sweep)
                });
            }
            Engine::Population { pop, every, .. } => {
                pop.run_schedule(first, count, *every, |sweep| plan.factor(sweep));
            }
        }
    }

    fn exchange(&mut self, temperatures: &[f64]) {
        let Engine::Tempering(t) = &mut self.engine else {
            return;
        };
        if !self.hamiltonian_ladder {
            t.exchange(temperatures);
            return;
        }
        let models = &self.models;
        // Each replica's energy under its own slot's Hamiltonian is its running energy
        // (within rounding of a fresh one: computing it fresh too would double the cost
        // of an exchange round, about 0.24 sweeps per evaluation at N = 6042); the
        // cross terms are fresh.
        t.exchange_by(|chains, s, a, b| {
            let (ca, cb) = (&chains[a], &chains[b]);
            hamiltonian_log_ratio(
                (temperatures[s], temperatures[s + 1]),
                (ca.energy.total(), models[s].energies(&cb.shell).total()),
                (models[s + 1].energies(&ca.shell).total(), cb.energy.total()),
            )
        });
        self.follow_slots();
    }

    fn adapt_ladder(&mut self) {
        if let Engine::Tempering(t) = &mut self.engine {
            t.adapt_ladder();
        }
    }

    fn reset_exchange_stats(&mut self) {
        if let Engine::Tempering(t) = &mut self.engine {
            t.reset_stats();
        }
    }

    fn ladder(&self) -> &[f64] {
        match &self.engine {
            Engine::Tempering(t) => &t.ladder,
            Engine::Population { ones, .. } => ones,
        }
    }

    fn replica_in_slot(&self) -> &[usize] {
        match &self.engine {
            Engine::Tempering(t) => &t.replica_in_slot,
            Engine::Population { identity, .. } => identity,
        }
    }

    fn exchange_stats(&self) -> Option<&ExchangeStats> {
        match &self.engine {
            Engine::Tempering(t) => Some(&t.stats),
            Engine::Population { .. } => None,
        }
    }

    fn target_slots(&self) -> usize {
        self.targets
    }

    fn read_slots(&mut self) -> Vec<SlotReading> {
        let order = self.replica_in_slot().to_vec();
        let chains: &mut [Chain<M, B, L, P>] = match &mut self.engine {
            Engine::Tempering(t) => &mut t.chains,
            Engine::Population { pop, .. } => &mut pop.chains,
        };
        order
            .into_iter()
            .map(|replica| {
                let chain = &mut chains[replica];
                let (energy, drift) = chain.resync();
                SlotReading {
                    replica,
                    energy,
                    drift,
                    stats: chain.stats,
                }
            })
            .collect()
    }

    fn frame(&self, step: u64) -> Frame {
        let (r, n) = (self.slots(), self.n_vertices());
        let mut positions = Vec::with_capacity(r * n * 3);
        let mut types = Vec::with_capacity(r * n);
        for slot in 0..r {
            let sh = &self.chain_in(slot).shell;
            positions.extend(sh.x.iter().flat_map(|v| [v.x, v.y, v.z]));
            types.extend_from_slice(&sh.types);
        }
        Frame {
            step,
            positions,
            types,
        }
    }

    fn snapshot(&self, step: u64, slot: usize) -> Best {
        let c = self.chain_in(slot);
        Best {
            step,
            slot,
            replica: self.replica_in_slot()[slot],
            energy: c.model.energies(&c.shell),
            x: c.shell.x.iter().map(|v| [v.x, v.y, v.z]).collect(),
            types: c.shell.types.clone(),
        }
    }

    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)> {
        let c = self.chain_in(slot);
        c.model.diagnose_non_finite(&c.shell)
    }

    fn state(&self) -> EnsembleState {
        let chains = self.chains().iter().map(|c| c.state()).collect();
        match &self.engine {
            Engine::Tempering(t) => EnsembleState {
                chains,
                engine: t.state(),
                population: None,
            },
            Engine::Population { pop, ones, .. } => EnsembleState {
                chains,
                // The slot structure (identity) for the checkpoint's checks; the
                // population's own state carries its stream.
                engine: population_slots(ones.len()),
                population: Some(pop.state()),
            },
        }
    }

    fn quench(&mut self, opts: &QuenchOptions, watch: &QuenchWatch) -> Option<Vec<QuenchReport>> {
        let order = self.replica_in_slot().to_vec();
        let chains: &mut [Chain<M, B, L, P>] = match &mut self.engine {
            Engine::Tempering(t) => &mut t.chains,
            Engine::Population { pop, .. } => &mut pop.chains,
        };
        let mut work: Vec<(SharedModel<M, B, L, P>, Shell)> = order
            .iter()
            .map(|&rep| (chains[rep].model.clone(), chains[rep].shell.clone()))
            .collect();
        // Each slot's quench is deterministic on its own: the order they run in, and
        // the thread count, change nothing.
        let reports: Option<Vec<QuenchReport>> = work
            .par_iter_mut()
            .enumerate()
            .map(|(job, (model, sh))| {
                let r = minimize::quench_watched(model, sh, opts, |k, f| watch.observe(job, k, f));
                watch.finished(job, r.as_ref());
                r
            })
            .collect();
        let reports = reports?;
        for (&rep, (_, sh)) in order.iter().zip(work) {
            chains[rep].shell = sh;
        }
        Some(reports)
    }

    fn quench_copy(
        &self,
        best: &Best,
        opts: &QuenchOptions,
        watch: &QuenchWatch,
        job: usize,
    ) -> Option<(QuenchReport, Vec<[f64; 3]>)> {
        let model = &self.models[0];
        let x = best.x.iter().map(|a| Vec3::new(a[0], a[1], a[2])).collect();
        let mut shell = Shell::new(&model.mesh, x, best.types.clone());
        let report =
            minimize::quench_watched(model, &mut shell, opts, |k, f| watch.observe(job, k, f));
        watch.finished(job, report.as_ref());
        Some((report?, shell.x.iter().map(|v| [v.x, v.y, v.z]).collect()))
    }

    fn energies(&self) -> Vec<Energies> {
        (0..self.slots())
            .map(|slot| {
                let c = self.chain_in(slot);
                c.model.energies(&c.shell)
            })
            .collect()
    }

    fn moves(&self) -> u64 {
        self.chains()
            .iter()
            .map(|c| c.stats.displacement.tried)
            .sum()
    }

    fn acceptance(&self) -> Vec<f64> {
        self.chains()
            .iter()
            .map(|c| c.stats.displacement.rate())
            .collect()
    }

    fn plan_sweep(&self, sweep: u64) -> u64 {
        match &self.engine {
            Engine::Tempering(_) => sweep,
            Engine::Population { every, .. } => (sweep / every + 1) * every - 1,
        }
    }

    fn population(&self) -> Option<PopulationRecord> {
        let Engine::Population { pop, every, .. } = &self.engine else {
            return None;
        };
        let o = pop.options();
        Some(PopulationRecord {
            history: pop.history().to_vec(),
            ancestors: pop.ancestors().to_vec(),
            log_weights: pop.log_weights().to_vec(),
            ln_z: pop.ln_z(),
            clones: pop.clones(),
            ess_fraction: o.ess_fraction,
            resampling: match o.resampling {
                Resampling::Systematic => "systematic",
                Resampling::Nearest => "nearest",
            },
            every: *every,
        })
    }
}

/// A population's slots for the checkpoint: R slots in identity order (its stream is
/// never drawn from: the population's own state carries the resampling stream).
fn population_slots(r: usize) -> EngineState {
    EngineState {
        ladder: vec![1.0; r],
        replica_in_slot: (0..r).collect(),
        slot_of_replica: (0..r).collect(),
        rng: stream(0, 0),
        parity: 0,
        stats: ExchangeStats::new(r),
    }
}

/// Where the chains start.
pub enum Start<'a> {
    /// On the sphere with randomly placed types, or every replica from `initial`.
    Fresh {
        ladder: Vec<f64>,
        initial: Option<&'a Initial>,
    },
    /// Exactly where a checkpoint left them.
    Resume {
        chains: Vec<ChainState>,
        engine: Box<EngineState>,
        population: Option<Box<PopulationState>>,
    },
}

struct Build<'a> {
    scene: &'a Scene,
    types: &'a [TypeInfo],
    start: Start<'a>,
}

fn parameter_of(key: LadderKey) -> Parameter {
    match key {
        LadderKey::LineTension => Parameter::LineTension,
        LadderKey::ThetaC => Parameter::CriticalAngleDeg,
    }
}

impl WithModel for Build<'_> {
    type Output = Box<dyn Ensemble>;

    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Box<dyn Ensemble> {
        let sp = &self.scene.sampler;
        let model = Arc::new(model);
        let r = sp.replicas;
        let models: Vec<Arc<Model<M, B, L, P>>> = match &sp.parameter_ladder {
            Some(l) => l
                .values
                .iter()
                .enumerate()
                .map(|(s, &v)| {
                    if s == 0 {
                        return model.clone();
                    }
                    Arc::new(
                        model
                            .with_parameter(parameter_of(l.key), v)
                            .expect("validated: the ladder's term is present"),
                    )
                })
                .collect(),
            None => vec![model.clone(); r],
        };
        let targets = match sp.kind {
            SamplerKind::Tempering => 1,
            SamplerKind::Anneal | SamplerKind::Population => r,
        };
        let population = |pop: Population<Chain<M, B, L, P>>| Engine::Population {
            pop,
            every: sp.population.clone().unwrap_or_default().every,
            identity: (0..r).collect(),
            ones: vec![1.0; r],
        };
        let engine = match (self.start, sp.kind) {
            (Start::Fresh { initial, .. }, SamplerKind::Population) => {
                let chains = make_chains(self.scene, &model, self.types, r, initial);
                let spec = sp.population.clone().unwrap_or_default();
                let opts = PopulationOptions {
                    ess_fraction: spec.ess_fraction,
                    resampling: match spec.resampling {
                        scene::Resampling::Systematic => Resampling::Systematic,
                        scene::Resampling::Nearest => Resampling::Nearest,
                    },
                };
                let rng = stream(self.scene.seed, 0);
                population(Population::new(chains, rng, opts, self.scene.seed))
            }
            (Start::Fresh { ladder, initial }, _) => {
                let mut chains = make_chains(self.scene, &model, self.types, ladder.len(), initial);
                for (s, c) in chains.iter_mut().enumerate() {
                    if !Arc::ptr_eq(&c.model, &models[s]) {
                        c.model = models[s].clone();
                        c.energy = models[s].energies(&c.shell);
                    }
                }
                Engine::Tempering(Tempering::new(chains, ladder, stream(self.scene.seed, 0)))
            }
            (
                Start::Resume {
                    chains,
                    population: Some(st),
                    ..
                },
                _,
            ) => {
                let chains = chains
                    .into_iter()
                    .map(|c| VesicleChain::from_state(model.clone(), c))
                    .collect();
                population(Population::from_state(chains, *st))
            }
            (
                Start::Resume {
                    chains,
                    engine,
                    population: None,
                },
                _,
            ) => {
                let chains = chains
                    .into_iter()
                    .enumerate()
                    .map(|(rep, c)| {
                        let slot = engine.slot_of_replica[rep];
                        VesicleChain::from_state(models[slot].clone(), c)
                    })
                    .collect();
                Engine::Tempering(Tempering::from_state(chains, *engine))
            }
        };
        Box::new(VesicleEnsemble {
            models,
            hamiltonian_ladder: sp.parameter_ladder.is_some(),
            targets,
            engine,
        })
    }
}

/// The ensemble of a scene: the model of its terms, monomorphised once, and its chains.
pub fn build(
    scene: &Scene,
    mesh: Arc<Mesh>,
    types: &[TypeInfo],
    start: Start<'_>,
) -> Box<dyn Ensemble> {
    with_model(
        scene,
        mesh,
        types,
        Build {
            scene,
            types,
            start,
        },
    )
}
