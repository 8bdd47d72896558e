//! The static/dynamic boundary. A replica is one vesicle chain with the Hamiltonians of
//! the ladder's slots; it is the only part of a run monomorphised for the scene's energy
//! terms (the move loop, the energies, the quench's gradient). Everything above it, the
//! engines (tempering, population annealing) and the driver, compiles once and reaches
//! a replica through `dyn Replica`: one dynamic call per sweep of N moves, or per
//! measurement, never per move.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;

use crate::format::reader::Configuration;
use crate::mc::{ChainState, MoveStats, VesicleChain};
use crate::mesh::Vec3;
use crate::minimize::{self, QuenchOptions, QuenchReport};
use crate::model::{Energies, Material, Model, Term};
use crate::sampler::{Chain, Respawn};
use crate::spec::{make_chains, RunSpec, WithModel};
use crate::state::Shell;

/// What the engines and the ensemble need of one replica, whatever the energy terms.
pub trait Replica: Chain + Sync {
    /// A copy of the whole replica continuing on stream `rng` (population annealing).
    fn respawn_boxed(&self, rng: ChaCha8Rng) -> Box<dyn Replica>;
    fn n_vertices(&self) -> usize;
    fn term_names(&self) -> Vec<&'static str>;
    /// The total energy of this replica's configuration under slot `slot`'s Hamiltonian.
    fn energy_in_slot(&self, slot: usize) -> f64;
    /// Takes slot `slot`'s Hamiltonian (its running energy recomputed under it) unless
    /// it already runs it.
    fn follow_slot(&mut self, slot: usize);
    /// Recomputes the energy, returning it and the running value's drift from it.
    fn resync(&mut self) -> (Energies, f64);
    fn stats(&self) -> MoveStats;
    /// Ends a stage of `[sampler.step_adapt]` (`VesicleChain::adapt_step`).
    fn adapt_step(&mut self, target: f64);
    /// The displacement step zeta.
    fn step(&self) -> f64;
    fn shell(&self) -> &Shell;
    fn set_shell(&mut self, shell: Shell);
    /// The fresh energy of the configuration under the replica's own Hamiltonian.
    fn fresh_energies(&self) -> Energies;
    /// The term and vertex that make the energy non-finite.
    fn diagnose_non_finite(&self) -> Option<(&'static str, usize)>;
    fn state(&self) -> ChainState;
    /// A copy of the configuration relaxed under the replica's own Hamiltonian (None if
    /// `watch` stopped it).
    fn quenched(
        &self,
        opts: &QuenchOptions,
        watch: &mut dyn FnMut(u64, f64) -> bool,
    ) -> Option<(QuenchReport, Shell)>;
    /// Relaxes the configuration `x`, `types` under slot `slot`'s Hamiltonian.
    fn quench_in_slot(
        &self,
        slot: usize,
        x: &[[f64; 3]],
        types: Vec<u8>,
        opts: &QuenchOptions,
        watch: &mut dyn FnMut(u64, f64) -> bool,
    ) -> Option<(QuenchReport, Shell)>;
}

impl Chain for Box<dyn Replica> {
    fn energy(&self) -> f64 {
        (**self).energy()
    }

    fn sweep(&mut self, t: f64) {
        (**self).sweep(t)
    }
}

impl Respawn for Box<dyn Replica> {
    fn respawn(&self, rng: ChaCha8Rng) -> Self {
        self.respawn_boxed(rng)
    }
}

/// The Hamiltonian of every slot, slot 0 the scene's own.
type SlotModels<M, B, L, P> = Arc<[Arc<Model<M, B, L, P>>]>;

/// A vesicle chain and the Hamiltonian of every slot (all one model unless the scene
/// has a parameter ladder).
struct LadderChain<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> {
    chain: VesicleChain<M, B, L, P>,
    models: SlotModels<M, B, L, P>,
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Chain for LadderChain<M, B, L, P> {
    fn energy(&self) -> f64 {
        self.chain.energy()
    }

    fn sweep(&mut self, t: f64) {
        self.chain.sweep(t)
    }
}

impl<M: Material, B: Term<M>, L: Term<M>, P: Term<M>> Replica for LadderChain<M, B, L, P> {
    fn respawn_boxed(&self, rng: ChaCha8Rng) -> Box<dyn Replica> {
        Box::new(LadderChain {
            chain: self.chain.respawn(rng),
            models: self.models.clone(),
        })
    }

    fn n_vertices(&self) -> usize {
        self.chain.model.mesh.n_vertices()
    }

    fn term_names(&self) -> Vec<&'static str> {
        self.chain.model.term_names()
    }

    fn energy_in_slot(&self, slot: usize) -> f64 {
        self.models[slot].energies(&self.chain.shell).total()
    }

    fn follow_slot(&mut self, slot: usize) {
        let m = &self.models[slot];
        if !Arc::ptr_eq(&self.chain.model, m) {
            self.chain.model = m.clone();
            self.chain.energy = m.energies(&self.chain.shell);
        }
    }

    fn resync(&mut self) -> (Energies, f64) {
        self.chain.resync()
    }

    fn stats(&self) -> MoveStats {
        self.chain.stats
    }

    fn adapt_step(&mut self, target: f64) {
        self.chain.adapt_step(target)
    }

    fn step(&self) -> f64 {
        self.chain.step
    }

    fn shell(&self) -> &Shell {
        &self.chain.shell
    }

    fn set_shell(&mut self, shell: Shell) {
        self.chain.shell = shell;
    }

    fn fresh_energies(&self) -> Energies {
        self.chain.model.energies(&self.chain.shell)
    }

    fn diagnose_non_finite(&self) -> Option<(&'static str, usize)> {
        self.chain.model.diagnose_non_finite(&self.chain.shell)
    }

    fn state(&self) -> ChainState {
        self.chain.state()
    }

    fn quenched(
        &self,
        opts: &QuenchOptions,
        watch: &mut dyn FnMut(u64, f64) -> bool,
    ) -> Option<(QuenchReport, Shell)> {
        let mut shell = self.chain.shell.clone();
        let report = minimize::quench_watched(&self.chain.model, &mut shell, opts, watch)?;
        Some((report, shell))
    }

    fn quench_in_slot(
        &self,
        slot: usize,
        x: &[[f64; 3]],
        types: Vec<u8>,
        opts: &QuenchOptions,
        watch: &mut dyn FnMut(u64, f64) -> bool,
    ) -> Option<(QuenchReport, Shell)> {
        let model = &self.models[slot];
        let x = x.iter().map(|a| Vec3::new(a[0], a[1], a[2])).collect();
        let mut shell = Shell::new(&model.mesh, x, types);
        let report = minimize::quench_watched(model, &mut shell, opts, watch)?;
        Some((report, shell))
    }
}

/// Where the replicas' configurations come from.
pub enum Configurations<'a> {
    /// `slots` replicas on the sphere with randomly placed types, or every one from
    /// `initial`; replica s runs slot s's Hamiltonian.
    Fresh {
        slots: usize,
        initial: Option<&'a Configuration>,
    },
    /// Exactly where a checkpoint left them; replica r runs the Hamiltonian of slot
    /// `slot_of_replica[r]`.
    Resume {
        chains: Vec<ChainState>,
        slot_of_replica: Vec<usize>,
    },
}

/// Builds the replicas of a scene: the one monomorphised step of building a run.
pub struct MakeReplicas<'a> {
    pub spec: &'a RunSpec,
    pub from: Configurations<'a>,
}

impl WithModel for MakeReplicas<'_> {
    type Output = Vec<Box<dyn Replica>>;

    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Vec<Box<dyn Replica>> {
        let spec = self.spec;
        let model = Arc::new(model);
        // Slot 0 runs the scene's own model; a parameter ladder gives each further slot
        // the model with its value.
        let models: SlotModels<M, B, L, P> = match &spec.parameter_ladder {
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
                            .with_parameter(l.parameter, v)
                            .expect("validated: the ladder's term is present"),
                    )
                })
                .collect(),
            None => vec![model.clone(); spec.replicas].into(),
        };
        // The thread split: R replicas on P threads. With P > R a chain's colour phases
        // go to the pool, where the threads the replicas leave idle take part (one
        // chain gets all P); with R >= P each replica keeps to the thread that sweeps
        // it. Timings only: a chain's trajectory does not depend on it.
        let chains = match &self.from {
            Configurations::Fresh { slots, .. } => *slots,
            Configurations::Resume { chains, .. } => chains.len(),
        };
        let parallel = rayon::current_num_threads() > chains;
        let boxed = |mut chain: VesicleChain<M, B, L, P>| -> Box<dyn Replica> {
            chain.set_parallel(parallel);
            Box::new(LadderChain {
                chain,
                models: models.clone(),
            })
        };
        match self.from {
            Configurations::Fresh { slots, initial } => {
                make_chains(&spec.chains, &model, &spec.types, slots, initial)
                    .into_iter()
                    .enumerate()
                    .map(|(s, chain)| {
                        let mut r = boxed(chain);
                        r.follow_slot(s);
                        r
                    })
                    .collect()
            }
            Configurations::Resume {
                chains,
                slot_of_replica,
            } => chains
                .into_iter()
                .zip(slot_of_replica)
                .map(|(c, slot)| boxed(VesicleChain::from_state(models[slot].clone(), c)))
                .collect(),
        }
    }
}
