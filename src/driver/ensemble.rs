//! A run's replicas under their engine, as the driver sees them (`dyn Ensemble`, called
//! once per block of sweeps). Compiled once: the replicas below it are the only part
//! monomorphised for the scene's energy terms (src/driver/replica.rs).
//!
//! Engines: `Tempering` (a ladder of slots with exchanges; with a parameter ladder each
//! slot also has its own Hamiltonian; independent restarts are the same engine without
//! exchanges) and `Population` (population annealing).

use rayon::prelude::*;

use super::quench::{QuenchWatch, Quenched};
use super::replica::{Configurations, MakeReplicas, Replica};
use crate::format::best::{Best, PopulationRecord};
use crate::format::reader::Configuration;
use crate::format::writer::Frame;
use crate::mc::{ChainState, MoveStats};
use crate::minimize::{QuenchOptions, QuenchReport};
use crate::model::Energies;
use crate::rng::stream;
use crate::sampler::{
    EngineState, ExchangeStats, Population, PopulationState, Resampling, TemperaturePlan, Tempering,
};
use crate::spec::{with_model, EngineSpec, RunSpec};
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
    /// One exchange round between neighbouring slots at the plan's temperatures of
    /// sweep `sweep`; then the ladder steps as `ladder` says.
    fn exchange(&mut self, plan: &TemperaturePlan, sweep: u64, ladder: LadderStep);
    /// Ends a stage of `[sampler.step_adapt]` in every chain.
    fn adapt_steps(&mut self, target: f64);
    /// Every chain's displacement step, in slot order.
    fn steps(&self) -> Vec<f64>;
    /// Every slot's temperature at sweep `sweep`: the plan's, except that a population
    /// holds each temperature step at the schedule's value at the step's last sweep.
    fn temperatures(&self, plan: &TemperaturePlan, sweep: u64) -> Vec<f64>;
    /// Recomputes every replica's energy (re-synchronising the running value), in slot order.
    fn read_slots(&mut self) -> Vec<SlotReading>;
    /// The configurations of every slot, slot 0 first.
    fn frame(&self, step: u64) -> Frame;
    /// One slot's configuration, with its fresh energy.
    fn snapshot(&self, step: u64, slot: usize) -> Best;
    /// The term and vertex that make a slot's energy non-finite.
    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)>;
    fn state(&self) -> EnsembleState;
    /// Relaxes every slot's configuration to its local minimum and, with `best`, a copy
    /// of that configuration under slot 0's Hamiltonian, all in parallel: slot k reports
    /// to job k of `watch`, the copy to job `slots()`. None if the watch stopped it: then
    /// no slot changed.
    fn quench(
        &mut self,
        opts: &QuenchOptions,
        watch: &QuenchWatch,
        best: Option<&Best>,
    ) -> Option<Quenched>;
    /// What the final records and the run's summary read of the ensemble.
    fn ending(&self) -> Ending;
    /// After a population's resampling: the slot each slot's replica descends from, since
    /// the last call (None: no slot changed hands).
    fn take_lineage(&mut self) -> Option<Vec<usize>>;
}

/// What the ladder does after an exchange round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LadderStep {
    /// Stays as it is.
    Keep,
    /// Adapts to the exchange statistics (an adaptive ladder in the burn-in).
    Adapt,
    /// Adapts for the last time, and its statistics restart: from here on they
    /// describe the final ladder.
    AdaptAndFreeze,
}

/// The ensemble at the end of a run, for the final records and the summary.
pub struct Ending {
    /// Fresh energies of every slot.
    pub energies: Vec<Energies>,
    pub ladder: Vec<f64>,
    pub replica_in_slot: Vec<usize>,
    /// The exchange statistics (None for a population).
    pub exchange: Option<ExchangeStats>,
    /// Population annealing's record.
    pub population: Option<PopulationRecord>,
    /// Displacement moves attempted by all replicas.
    pub moves: u64,
    /// Displacement acceptance of each replica over the whole run.
    pub acceptance: Vec<f64>,
}

enum Engine {
    Tempering(Tempering<Box<dyn Replica>>),
    Population {
        pop: Population<Box<dyn Replica>>,
        /// Sweeps per temperature step.
        every: u64,
        /// The slot structure of a population: identity, every base temperature 1.
        identity: Vec<usize>,
        ones: Vec<f64>,
    },
}

struct VesicleEnsemble {
    n_vertices: usize,
    term_names: Vec<&'static str>,
    /// Each slot has its own Hamiltonian (a parameter ladder).
    hamiltonian_ladder: bool,
    engine: Engine,
}

impl VesicleEnsemble {
    fn chains(&self) -> &[Box<dyn Replica>] {
        match &self.engine {
            Engine::Tempering(t) => &t.chains,
            Engine::Population { pop, .. } => &pop.chains,
        }
    }

    fn chains_mut(&mut self) -> &mut [Box<dyn Replica>] {
        match &mut self.engine {
            Engine::Tempering(t) => &mut t.chains,
            Engine::Population { pop, .. } => &mut pop.chains,
        }
    }

    fn chain_in(&self, slot: usize) -> &dyn Replica {
        &*self.chains()[self.replica_in_slot()[slot]]
    }

    /// After an exchange of a Hamiltonian ladder: every replica runs its new slot's model
    /// (its running energy recomputed under it).
    fn follow_slots(&mut self) {
        let Engine::Tempering(t) = &mut self.engine else {
            return;
        };
        for (r, chain) in t.chains.iter_mut().enumerate() {
            chain.follow_slot(t.slot_of_replica[r]);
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

impl Ensemble for VesicleEnsemble {
    fn slots(&self) -> usize {
        self.chains().len()
    }

    fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    fn term_names(&self) -> Vec<&'static str> {
        self.term_names.clone()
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

    fn exchange(&mut self, plan: &TemperaturePlan, sweep: u64, ladder: LadderStep) {
        let temperatures = plan.slot_temperatures(self.ladder(), sweep);
        self.exchange_at(&temperatures);
        if let Engine::Tempering(t) = &mut self.engine {
            if ladder != LadderStep::Keep {
                t.adapt_ladder();
            }
            if ladder == LadderStep::AdaptAndFreeze {
                t.reset_stats();
            }
        }
    }

    fn temperatures(&self, plan: &TemperaturePlan, sweep: u64) -> Vec<f64> {
        plan.slot_temperatures(self.ladder(), self.plan_sweep(sweep))
    }

    fn ending(&self) -> Ending {
        Ending {
            energies: (0..self.slots())
                .map(|slot| self.chain_in(slot).fresh_energies())
                .collect(),
            ladder: self.ladder().to_vec(),
            replica_in_slot: self.replica_in_slot().to_vec(),
            exchange: match &self.engine {
                Engine::Tempering(t) => Some(t.stats.clone()),
                Engine::Population { .. } => None,
            },
            population: self.population(),
            moves: self
                .chains()
                .iter()
                .map(|c| c.stats().displacement.tried)
                .sum(),
            acceptance: self
                .chains()
                .iter()
                .map(|c| c.stats().displacement.rate())
                .collect(),
        }
    }

    fn adapt_steps(&mut self, target: f64) {
        for c in self.chains_mut() {
            c.adapt_step(target);
        }
    }

    fn steps(&self) -> Vec<f64> {
        (0..self.slots()).map(|s| self.chain_in(s).step()).collect()
    }

    fn read_slots(&mut self) -> Vec<SlotReading> {
        let order = self.replica_in_slot().to_vec();
        let chains = self.chains_mut();
        order
            .into_iter()
            .map(|replica| {
                let chain = &mut chains[replica];
                let (energy, drift) = chain.resync();
                SlotReading {
                    replica,
                    energy,
                    drift,
                    stats: chain.stats(),
                }
            })
            .collect()
    }

    fn frame(&self, step: u64) -> Frame {
        let (r, n) = (self.slots(), self.n_vertices());
        let mut positions = Vec::with_capacity(r * n * 3);
        let mut types = Vec::with_capacity(r * n);
        for slot in 0..r {
            let sh = self.chain_in(slot).shell();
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
            energy: c.fresh_energies(),
            x: c.shell().x.iter().map(|v| [v.x, v.y, v.z]).collect(),
            types: c.shell().types.clone(),
        }
    }

    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)> {
        self.chain_in(slot).diagnose_non_finite()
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

    fn quench(
        &mut self,
        opts: &QuenchOptions,
        watch: &QuenchWatch,
        best: Option<&Best>,
    ) -> Option<Quenched> {
        let order = self.replica_in_slot().to_vec();
        let chains = self.chains();
        // A best configuration that is slot 0's own (an anneal ending at its lowest
        // energy) would quench to bitwise the same result: quenched once.
        let same_as_slot0 = best.is_some_and(|b| {
            let sh = chains[order[0]].shell();
            b.types == sh.types
                && b.x.iter().zip(&sh.x).all(|(a, v)| {
                    a[0].to_bits() == v.x.to_bits()
                        && a[1].to_bits() == v.y.to_bits()
                        && a[2].to_bits() == v.z.to_bits()
                })
        });
        let best_to_quench = best.filter(|_| !same_as_slot0);
        // Each quench is deterministic on its own: the order they run in, and the thread
        // count, change nothing. The best copy runs beside the slots (a one-chain run's
        // two quenches take one quench's wall time on two threads).
        let (quenched, copy) = rayon::join(
            || -> Option<Vec<(QuenchReport, Shell)>> {
                order
                    .par_iter()
                    .enumerate()
                    .map(|(job, &rep)| {
                        let r = chains[rep].quenched(opts, &mut |k, f| watch.observe(job, k, f));
                        watch.finished(job, r.as_ref().map(|(report, _)| report));
                        r
                    })
                    .collect()
            },
            || {
                best_to_quench.map(|b| {
                    let job = order.len();
                    let r =
                        chains[0].quench_in_slot(0, &b.x, b.types.clone(), opts, &mut |k, f| {
                            watch.observe(job, k, f)
                        });
                    watch.finished(job, r.as_ref().map(|(report, _)| report));
                    r.map(|(report, shell)| {
                        (report, shell.x.iter().map(|v| [v.x, v.y, v.z]).collect())
                    })
                })
            },
        );
        let (quenched, mut copy) = (quenched?, copy.map_or(Some(None), |c| c.map(Some))?);
        if same_as_slot0 {
            let (report, shell) = &quenched[0];
            watch.finished(order.len(), Some(report));
            copy = Some((*report, shell.x.iter().map(|v| [v.x, v.y, v.z]).collect()));
        }
        let chains = self.chains_mut();
        let mut reports = Vec::with_capacity(order.len());
        for (&rep, (report, sh)) in order.iter().zip(quenched) {
            chains[rep].set_shell(sh);
            reports.push(report);
        }
        Some((reports, copy))
    }

    fn take_lineage(&mut self) -> Option<Vec<usize>> {
        match &mut self.engine {
            Engine::Population { pop, .. } => pop.take_lineage(),
            Engine::Tempering(_) => None,
        }
    }
}

impl VesicleEnsemble {
    /// The exchange round itself, at these temperatures.
    fn exchange_at(&mut self, temperatures: &[f64]) {
        let Engine::Tempering(t) = &mut self.engine else {
            return;
        };
        if !self.hamiltonian_ladder {
            t.exchange(temperatures);
            return;
        }
        // Each replica's energy under its own slot's Hamiltonian is its running energy
        // (within rounding of a fresh one: computing it fresh too would double the cost
        // of an exchange round, about 0.24 sweeps per evaluation at N = 6042); the
        // cross terms are fresh.
        t.exchange_by(|chains, s, a, b| {
            let (ca, cb) = (&chains[a], &chains[b]);
            hamiltonian_log_ratio(
                (temperatures[s], temperatures[s + 1]),
                (ca.energy(), cb.energy_in_slot(s)),
                (ca.energy_in_slot(s + 1), cb.energy()),
            )
        });
        self.follow_slots();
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

    /// The sweep of the plan whose temperatures the slots had at `sweep`.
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
        initial: Option<&'a Configuration>,
    },
    /// Exactly where a checkpoint left them.
    Resume {
        chains: Vec<ChainState>,
        engine: Box<EngineState>,
        population: Option<Box<PopulationState>>,
    },
}

/// What the engine starts from, besides the replicas.
enum EngineStart {
    Fresh {
        ladder: Vec<f64>,
    },
    Resume {
        engine: Box<EngineState>,
        population: Option<Box<PopulationState>>,
    },
}

/// The ensemble of a scene: its replicas, monomorphised once for its energy terms, under
/// an engine compiled once.
pub fn build(spec: &RunSpec, start: Start<'_>) -> Box<dyn Ensemble> {
    let r = spec.replicas;
    let population_kind = matches!(spec.engine, EngineSpec::Population { .. });
    let (from, engine_start) = match start {
        Start::Fresh { ladder, initial } => (
            Configurations::Fresh {
                slots: if population_kind { r } else { ladder.len() },
                initial,
            },
            EngineStart::Fresh { ladder },
        ),
        Start::Resume {
            chains,
            engine,
            population,
        } => {
            // A population runs one Hamiltonian (slot 0's).
            let slot_of_replica = match population {
                Some(_) => vec![0; chains.len()],
                None => engine.slot_of_replica.clone(),
            };
            (
                Configurations::Resume {
                    chains,
                    slot_of_replica,
                },
                EngineStart::Resume { engine, population },
            )
        }
    };
    let replicas = with_model(
        &spec.model,
        spec.mesh.clone(),
        &spec.types,
        MakeReplicas { spec, from },
    );
    let (opts, every) = match spec.engine {
        EngineSpec::Population { options, every } => (Some(options), every),
        // Not a population: the closure below is never called.
        _ => (None, 0),
    };
    let population = |pop: Population<Box<dyn Replica>>| Engine::Population {
        pop,
        every,
        identity: (0..r).collect(),
        ones: vec![1.0; r],
    };
    let (n_vertices, term_names) = (replicas[0].n_vertices(), replicas[0].term_names());
    let engine = match engine_start {
        EngineStart::Fresh { .. } if population_kind => {
            let rng = stream(spec.seed, crate::rng::EXCHANGE);
            let opts = opts.expect("a population's options");
            population(Population::new(replicas, rng, opts, spec.seed))
        }
        EngineStart::Fresh { ladder } => Engine::Tempering(Tempering::new(
            replicas,
            ladder,
            stream(spec.seed, crate::rng::EXCHANGE),
        )),
        EngineStart::Resume {
            population: Some(st),
            ..
        } => population(Population::from_state(replicas, *st)),
        EngineStart::Resume {
            engine,
            population: None,
        } => Engine::Tempering(Tempering::from_state(replicas, *engine)),
    };
    Box::new(VesicleEnsemble {
        n_vertices,
        term_names,
        hamiltonian_ladder: spec.parameter_ladder.is_some(),
        engine,
    })
}
