//! The static/dynamic boundary. Below it, the engine and its chains are monomorphised
//! for the scene's energy terms (the move loop dispatches statically); above it, the
//! driver is compiled once and calls the ensemble through `dyn Ensemble`, once per block
//! of sweeps, never per move.

use std::sync::Arc;

use rayon::prelude::*;

use crate::io::writer::Frame;
use crate::mc::{ChainState, MoveStats, VesicleChain};
use crate::mesh::Mesh;
use crate::minimize::{self, QuenchOptions, QuenchReport};
use crate::model::{Energies, Material, Model, Term};
use crate::sampler::{EngineState, ExchangeStats, TemperaturePlan, Tempering};
use crate::scene::Scene;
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

/// What the driver needs of a run's chains, whatever the energy terms.
pub trait Ensemble: Send {
    fn slots(&self) -> usize;
    fn n_vertices(&self) -> usize;
    fn term_names(&self) -> Vec<&'static str>;
    /// Sweeps `first .. first + count` of every replica, in parallel, each slot at the
    /// plan's temperature for each sweep.
    fn run_block(&mut self, first: u64, count: u64, plan: &TemperaturePlan);
    /// One exchange round between neighbouring slots at these temperatures.
    fn exchange(&mut self, temperatures: &[f64]);
    fn adapt_ladder(&mut self);
    fn reset_exchange_stats(&mut self);
    fn ladder(&self) -> &[f64];
    fn replica_in_slot(&self) -> &[usize];
    fn exchange_stats(&self) -> &ExchangeStats;
    /// Recomputes every replica's energy (re-synchronising the running value), in slot order.
    fn read_slots(&mut self) -> Vec<SlotReading>;
    /// The configurations of every slot, slot 0 first.
    fn frame(&self, step: u64) -> Frame;
    /// The term and vertex that make a slot's energy non-finite.
    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)>;
    /// Everything a checkpoint needs of the chains and the engine.
    fn state(&self) -> (Vec<ChainState>, EngineState);
    /// Relaxes every slot's configuration to its local minimum, in parallel.
    fn quench(&mut self, opts: &QuenchOptions) -> Vec<QuenchReport>;
    /// Fresh energies of every slot.
    fn energies(&self) -> Vec<Energies>;
    /// Displacement moves attempted by all replicas.
    fn moves(&self) -> u64;
    /// Displacement acceptance of each replica over the whole run.
    fn acceptance(&self) -> Vec<f64>;
}

struct VesicleEnsemble<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    model: Arc<Model<M, B, L, P>>,
    engine: Tempering<VesicleChain<M, B, L, P>>,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Ensemble for VesicleEnsemble<M, B, L, P> {
    fn slots(&self) -> usize {
        self.engine.slots()
    }

    fn n_vertices(&self) -> usize {
        self.model.mesh.n_vertices()
    }

    fn term_names(&self) -> Vec<&'static str> {
        self.model.term_names()
    }

    fn run_block(&mut self, first: u64, count: u64, plan: &TemperaturePlan) {
        let ladder = self.engine.ladder.clone();
        self.engine.run_sweeps(first, count, |slot, sweep| {
            ladder[slot] * plan.factor(sweep)
        });
    }

    fn exchange(&mut self, temperatures: &[f64]) {
        self.engine.exchange(temperatures);
    }

    fn adapt_ladder(&mut self) {
        self.engine.adapt_ladder();
    }

    fn reset_exchange_stats(&mut self) {
        self.engine.reset_stats();
    }

    fn ladder(&self) -> &[f64] {
        &self.engine.ladder
    }

    fn replica_in_slot(&self) -> &[usize] {
        &self.engine.replica_in_slot
    }

    fn exchange_stats(&self) -> &ExchangeStats {
        &self.engine.stats
    }

    fn read_slots(&mut self) -> Vec<SlotReading> {
        (0..self.slots())
            .map(|slot| {
                let replica = self.engine.replica_in_slot[slot];
                let chain = &mut self.engine.chains[replica];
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
        for &rep in &self.engine.replica_in_slot {
            let sh = &self.engine.chains[rep].shell;
            positions.extend(sh.x.iter().flat_map(|v| [v.x, v.y, v.z]));
            types.extend_from_slice(&sh.types);
        }
        Frame {
            step,
            positions,
            types,
        }
    }

    fn diagnose_non_finite(&self, slot: usize) -> Option<(&'static str, usize)> {
        let shell = &self.engine.chains[self.engine.replica_in_slot[slot]].shell;
        self.model.diagnose_non_finite(shell)
    }

    fn state(&self) -> (Vec<ChainState>, EngineState) {
        (
            self.engine.chains.iter().map(|c| c.state()).collect(),
            self.engine.state(),
        )
    }

    fn quench(&mut self, opts: &QuenchOptions) -> Vec<QuenchReport> {
        let order = self.engine.replica_in_slot.clone();
        let chains = &mut self.engine.chains;
        let mut shells: Vec<(usize, Shell)> = order
            .iter()
            .map(|&rep| (rep, chains[rep].shell.clone()))
            .collect();
        let model = &self.model;
        let reports: Vec<QuenchReport> = shells
            .par_iter_mut()
            .map(|(_, sh)| minimize::quench(model, sh, opts))
            .collect();
        for (rep, sh) in shells {
            chains[rep].shell = sh;
        }
        reports
    }

    fn energies(&self) -> Vec<Energies> {
        self.engine
            .replica_in_slot
            .iter()
            .map(|&rep| self.model.energies(&self.engine.chains[rep].shell))
            .collect()
    }

    fn moves(&self) -> u64 {
        self.engine
            .chains
            .iter()
            .map(|c| c.stats.displacement.tried)
            .sum()
    }

    fn acceptance(&self) -> Vec<f64> {
        self.engine
            .chains
            .iter()
            .map(|c| c.stats.displacement.rate())
            .collect()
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
    },
}

struct Build<'a> {
    scene: &'a Scene,
    types: &'a [TypeInfo],
    start: Start<'a>,
}

impl WithModel for Build<'_> {
    type Output = Box<dyn Ensemble>;

    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Box<dyn Ensemble> {
        let model = Arc::new(model);
        let engine = match self.start {
            Start::Fresh { ladder, initial } => Tempering::new(
                make_chains(self.scene, &model, self.types, ladder.len(), initial),
                ladder,
                stream(self.scene.seed, 0),
            ),
            Start::Resume { chains, engine } => Tempering::from_state(
                chains
                    .into_iter()
                    .map(|c| VesicleChain::from_state(model.clone(), c))
                    .collect(),
                *engine,
            ),
        };
        Box::new(VesicleEnsemble { model, engine })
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
