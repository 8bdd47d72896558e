//! A scene turned into a run's typed specification ([`RunSpec`], by
//! [`RunSpec::resolve`]): the one place below the command line that reads a `Scene`
//! for a run. It holds the resolved material (FvK number to kappa~, type counts), the
//! model's terms ([`ModelSpec`], and the one-time choice of the monomorphised `Model`
//! in [`with_model`]), the temperature plan, the sampler's and the quench's settings,
//! and what the output records and when. The driver builds and runs everything from it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::error::InputError;
use crate::format::reader::Configuration;
use crate::format::writer::RunInfo;
use crate::mc::{HmcParams, SweepOrder, VesicleChain};
use crate::mesh::Mesh;
use crate::minimize::QuenchOptions;
use crate::model::material::series;
use crate::model::{
    Absent, Bend, Critical, LineTension, Material, Model, Parameter, Pressure, SeungNelson, Term,
    Typed, Uniform,
};
use crate::sampler::population::{PopulationOptions, Resampling};
use crate::sampler::schedule::ScheduleKind;
use crate::sampler::{Schedule, TemperaturePlan};
use crate::scene::{BendKind, Ladder, LadderKey, LoadedScene, SamplerKind, Scene};
use crate::state::Shell;

/// One vertex type as used by the run.
#[derive(Debug, Clone, PartialEq)]
pub struct TypeInfo {
    pub name: String,
    pub eps: f64,
    pub kappa: f64,
    pub count: usize,
}

/// Continuum figures of a type (Seung & Nelson 1988) on a shell of mean radius r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Continuum {
    pub young_modulus: f64,
    pub bending_rigidity: f64,
    pub gamma: f64,
}

impl Continuum {
    /// Y = 2 eps_edge / sqrt(3) with eps_edge = eps/2 for a like pair; kappa = sqrt(3) kappa~ / 2.
    pub fn of(eps: f64, kappa_tilde: f64, radius: f64) -> Continuum {
        let young_modulus = 2.0 * series(eps, eps) / 3f64.sqrt();
        let bending_rigidity = 3f64.sqrt() * kappa_tilde / 2.0;
        Continuum {
            young_modulus,
            bending_rigidity,
            gamma: young_modulus * radius * radius / bending_rigidity,
        }
    }

    /// The kappa~ that gives FvK number gamma.
    pub fn kappa_for_gamma(eps: f64, gamma: f64, radius: f64) -> f64 {
        let young_modulus = 2.0 * series(eps, eps) / 3f64.sqrt();
        let bending_rigidity = young_modulus * radius * radius / gamma;
        2.0 * bending_rigidity / 3f64.sqrt()
    }
}

/// Types with counts round(fraction x N), the first type taking the remainder.
pub fn resolve_types(
    scene: &Scene,
    mesh: &Mesh,
    file: &std::path::Path,
) -> Result<Vec<TypeInfo>, InputError> {
    let n = mesh.n_vertices();
    let m = &scene.material;
    match &m.types {
        None => {
            let eps = m.eps.expect("validated");
            let kappa = match (m.kappa, m.fvk) {
                (Some(k), _) => k,
                (None, Some(g)) => {
                    let k = Continuum::kappa_for_gamma(eps, g, mesh.radius);
                    // Derived, so checked like a given value: finite and > 0 (an fvk near
                    // 0 or near the largest float gives inf or 0, and no run).
                    if !(k.is_finite() && k > 0.0 && (eps / k).is_finite()) {
                        return Err(InputError::at(
                            file,
                            "material.fvk",
                            format!(
                                "{} is out of range: on this mesh (R = {:.3}) it gives a \
                                 bending rigidity kappa~ = {}, which must be a finite number \
                                 > 0 (kappa~ falls as fvk grows)",
                                crate::scene::message::Num(g),
                                mesh.radius,
                                crate::scene::message::Num(k)
                            ),
                        ));
                    }
                    k
                }
                (None, None) => unreachable!("validated"),
            };
            Ok(vec![TypeInfo {
                name: "shell".into(),
                eps,
                kappa,
                count: n,
            }])
        }
        Some(types) => {
            let mut out: Vec<TypeInfo> = types
                .iter()
                .map(|t| TypeInfo {
                    name: t.name.clone(),
                    eps: t.eps,
                    kappa: t.kappa,
                    count: (t.fraction * n as f64).round() as usize,
                })
                .collect();
            let rest: usize = out[1..].iter().map(|t| t.count).sum();
            if rest > n {
                return Err(InputError::at(
                    file,
                    "material.types",
                    format!("the rounded counts of types 2.. add up to {rest} > N = {n}"),
                ));
            }
            out[0].count = n - rest;
            Ok(out)
        }
    }
}

/// Vertex types placed at random from the given stream, with the exact counts.
pub fn place_types(types: &[TypeInfo], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let n: usize = types.iter().map(|t| t.count).sum();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut out = vec![0u8; n];
    if types.len() > 1 {
        order.shuffle(rng);
        let mut k = 0;
        for (t, info) in types.iter().enumerate() {
            for _ in 0..info.count {
                out[order[k] as usize] = t as u8;
                k += 1;
            }
        }
    }
    out
}

/// Something to do with a model, whatever its monomorphisation.
pub trait WithModel {
    type Output;
    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Self::Output;
}

/// The energy terms of a run and their constants (the material is in the types).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    pub bend: BendKind,
    /// The critical angle, in degrees (used by critical-angle bending only).
    pub theta_c_deg: f64,
    /// `material.line_tension` as written (0 without the key).
    pub line_tension: f64,
    /// Whether the line-tension term is in the model: a two-type scene with a non-zero
    /// value, or a line-tension ladder (which needs it in every slot, even where the
    /// scene's own value is 0, so that all slots share one monomorphised model).
    pub line_tension_term: bool,
    /// `energy.pressure` (0: the term is absent).
    pub pressure: f64,
}

impl ModelSpec {
    /// The terms `scene` names.
    pub fn of(scene: &Scene) -> ModelSpec {
        let ladder_needs_it = scene
            .sampler
            .parameter_ladder
            .as_ref()
            .is_some_and(|l| l.key == LadderKey::LineTension);
        let two_types = scene.material.types.as_ref().is_some_and(|t| t.len() > 1);
        ModelSpec {
            bend: scene.energy.bend,
            theta_c_deg: scene.energy.theta_c_deg,
            line_tension: scene.material.line_tension,
            line_tension_term: two_types && (scene.material.line_tension != 0.0 || ladder_needs_it),
            pressure: scene.energy.pressure,
        }
    }
}

/// Builds the model `spec` names (only its terms) over `types` and hands it to `action`.
pub fn with_model<A: WithModel>(
    spec: &ModelSpec,
    mesh: Arc<Mesh>,
    types: &[TypeInfo],
    action: A,
) -> A::Output {
    if types.len() > 1 {
        let m = Typed::new(&types.iter().map(|t| (t.eps, t.kappa)).collect::<Vec<_>>());
        if spec.line_tension_term {
            let l = LineTension {
                gamma: spec.line_tension,
            };
            pick_bend(spec, mesh, m, l, action)
        } else {
            pick_bend(spec, mesh, m, Absent, action)
        }
    } else {
        pick_bend(
            spec,
            mesh,
            Uniform::new(types[0].eps, types[0].kappa),
            Absent,
            action,
        )
    }
}

fn pick_bend<M: Material, L: Term<M>, A: WithModel>(
    spec: &ModelSpec,
    mesh: Arc<Mesh>,
    m: M,
    l: L,
    action: A,
) -> A::Output {
    match spec.bend {
        BendKind::SeungNelson => pick_pressure(spec, mesh, m, Bend(SeungNelson), l, action),
        BendKind::Critical => {
            let b = Bend(Critical::from_degrees(spec.theta_c_deg));
            pick_pressure(spec, mesh, m, b, l, action)
        }
    }
}

fn pick_pressure<M: Material, B: Term<M>, L: Term<M>, A: WithModel>(
    spec: &ModelSpec,
    mesh: Arc<Mesh>,
    m: M,
    b: B,
    l: L,
    action: A,
) -> A::Output {
    if spec.pressure != 0.0 {
        let p = Pressure { p: spec.pressure };
        action.call(Model::new(mesh, m, b, l, p))
    } else {
        action.call(Model::new(mesh, m, b, l, Absent))
    }
}

/// The temperature of every slot at every sweep, as the scene asks: anneal and
/// population, R slots that all follow the schedule; tempering, the ladder (optionally
/// scaled by the schedule).
pub fn temperature_plan(s: &Scene) -> TemperaturePlan {
    let sp = &s.sampler;
    let schedule = |sc: crate::scene::ScheduleSpec| Schedule {
        kind: sc.kind,
        t_start: sc.t_start,
        t_end: sc.t_end,
        exponent: sc.exponent,
        sweeps: sp.sweeps,
    };
    match sp.kind {
        SamplerKind::Anneal | SamplerKind::Population => {
            TemperaturePlan::annealing(schedule(sp.schedule_or_default()), sp.replicas)
        }
        SamplerKind::Tempering => {
            TemperaturePlan::ladder(sp.base_ladder(), sp.schedule.clone().map(schedule))
        }
    }
}

/// The HMC move of a scene's chains, if it asks for one.
pub fn hmc_params(scene: &Scene) -> Option<HmcParams> {
    scene.sampler.hmc.as_ref().map(|h| HmcParams {
        every: h.every,
        steps: h.steps as u32,
        dt: h.dt,
        target_acceptance: h.target_acceptance,
        adapt_sweeps: if h.adapt { scene.sampler.burnin } else { 0 },
    })
}

/// Reads `[initial]`: the final state of a slot of an earlier, complete run, which must
/// have the same mesh and the same number of vertices of each type.
pub fn load_initial(
    loaded: &LoadedScene,
    mesh: &Mesh,
    types: &[TypeInfo],
) -> Result<Option<Configuration>, InputError> {
    match &loaded.scene.initial {
        None => Ok(None),
        Some(i) => {
            load_initial_from(&loaded.path, Path::new(&i.from), i.slot, mesh, types).map(Some)
        }
    }
}

/// Slot `slot` of the complete run `from`, checked against `mesh` and `types`; errors
/// name `initial.from` of the scene file `source`.
fn load_initial_from(
    source: &Path,
    from: &Path,
    slot: usize,
    mesh: &Mesh,
    types: &[TypeInfo],
) -> Result<Configuration, InputError> {
    let here = |m: String| InputError::at(source, "initial.from", m);
    let name = from.display();
    // stat first: HDF5 would wait for ever on a FIFO.
    if !std::fs::metadata(from).is_ok_and(|m| m.is_file()) && from.exists() {
        return Err(here(format!("{name}: not a regular file")));
    }
    let stored = crate::format::reader::read_slot(from, slot).map_err(|e| here(e.0))?;
    let (x, t) = (&stored.x, &stored.types);
    if x.len() != mesh.n_vertices() {
        return Err(here(format!(
            "{name} has {} vertices; this scene's mesh has {}",
            x.len(),
            mesh.n_vertices()
        )));
    }
    for (k, info) in types.iter().enumerate() {
        let have = t.iter().filter(|&&v| v as usize == k).count();
        if have != info.count {
            return Err(here(format!(
                "{name} has {have} vertices of type {k}; this scene needs {} (`{}`)",
                info.count, info.name
            )));
        }
    }
    if t.iter().any(|&v| v as usize >= types.len()) {
        return Err(here(format!(
            "{name} has more vertex types than this scene"
        )));
    }
    Ok(stored)
}

/// What every chain of a run is made with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainSpec {
    pub seed: u64,
    /// The displacement step (the first stage's, with `[sampler.step_adapt]`).
    pub step: f64,
    pub order: SweepOrder,
    pub hmc: Option<HmcParams>,
}

impl ChainSpec {
    pub fn of(scene: &Scene) -> ChainSpec {
        ChainSpec {
            seed: scene.seed,
            step: scene.sampler.step,
            order: scene.sampler.order,
            hmc: hmc_params(scene),
        }
    }
}

/// The chains of a fresh run: replica r draws its type placement and its moves from
/// stream r + 1 of the seed. With `initial`, every replica starts from that
/// configuration instead of the sphere with randomly placed types.
pub fn make_chains<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    spec: &ChainSpec,
    model: &Arc<Model<M, B, L, P>>,
    types: &[TypeInfo],
    slots: usize,
    initial: Option<&Configuration>,
) -> Vec<VesicleChain<M, B, L, P>> {
    let hmc = spec.hmc;
    (0..slots)
        .map(|r| {
            let mut rng = crate::rng::replica(spec.seed, r);
            let shell = match initial {
                Some(i) => Shell::new(&model.mesh, i.x.clone(), i.types.clone()),
                None => {
                    let t = place_types(types, &mut rng);
                    Shell::new(&model.mesh, model.mesh.positions.clone(), t)
                }
            };
            let chain = VesicleChain::new(model.clone(), shell, types.len(), rng, spec.step)
                .with_order(spec.order);
            match hmc {
                Some(p) => chain.with_hmc(p),
                None => chain,
            }
        })
        .collect()
}

/// Vertices of the (p,q) icosadeltahedron: 10 T + 2 with T = p^2 + pq + q^2.
pub fn vertex_count(p: u32, q: u32) -> u64 {
    let (p, q) = (u64::from(p), u64::from(q));
    10 * (p * p + p * q + q * q) + 2
}

/// Bytes a run holds at its peak for each vertex of each replica: the chain
/// (positions, types, triangle normals, swap tables), a frame and a checkpoint in flight
/// (its JSON text twice), the quench's buffers. Measured peak resident memory grows by
/// 300-450 B per replica and vertex ((10,5) with 1, 128 and 512 restarts; (30,30) with
/// 1 and 16); this rounds up.
pub const BYTES_PER_REPLICA_VERTEX: u64 = 600;
/// Bytes per vertex whatever the replicas (the mesh and the first chain: about 600
/// measured at (30,30)), rounded up.
pub const BYTES_PER_VERTEX: u64 = 1000;
/// What a run holds whatever its size (the program and HDF5: about 17 MB measured).
pub const BYTES_BASE: u64 = 32 << 20;

/// The memory a run of `scene` on `n` vertices needs at its peak (an upper estimate;
/// see the constants).
pub fn memory_estimate(scene: &Scene, n: u64) -> u64 {
    let r = scene.sampler.replicas as u64;
    BYTES_BASE
        .saturating_add(n.saturating_mul(BYTES_PER_VERTEX))
        .saturating_add(r.saturating_mul(n).saturating_mul(BYTES_PER_REPLICA_VERTEX))
}

/// The memory this process may still take: the smaller of the machine's available
/// memory (`MemAvailable` of /proc/meminfo) and what its cgroup allows beyond what it
/// uses. None where neither can be read.
pub fn available_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map(|kb| kb * 1024)
    });
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| t.trim().parse::<u64>().ok())
    };
    let cgroup = match (
        read("/sys/fs/cgroup/memory.max"),
        read("/sys/fs/cgroup/memory.current"),
    ) {
        (Some(max), Some(cur)) => Some(max.saturating_sub(cur)),
        _ => None,
    };
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Refuses (exit 2, before anything is allocated or written) a run whose memory
/// estimate exceeds the memory available, naming `sampler.replicas` and both figures.
pub fn check_memory(file: &std::path::Path, scene: &Scene, n: usize) -> Result<(), InputError> {
    let need = memory_estimate(scene, n as u64);
    let Some(have) = available_memory() else {
        return Ok(());
    };
    if need <= have {
        return Ok(());
    }
    Err(InputError::at(
        file,
        "sampler.replicas",
        format!(
            "{} replicas of N = {n} vertices need about {} of memory, more than the {} \
             available here (about {} per replica)",
            scene.sampler.replicas,
            crate::os::fault::human_bytes(need),
            crate::os::fault::human_bytes(have),
            crate::os::fault::human_bytes((n as u64).saturating_mul(BYTES_PER_REPLICA_VERTEX)),
        ),
    ))
}

/// How the ensemble moves its replicas.
#[derive(Debug, Clone, PartialEq)]
pub enum EngineSpec {
    /// R independent anneals (restarts) along the schedule.
    Anneal,
    /// R chains on a ladder exchanging configurations every `exchange_every` sweeps
    /// (of the [`RunSpec`]); with `adapt_until`, the ladder adapts at each exchange up
    /// to that sweep (the burn-in) and is frozen from there on.
    Tempering { adapt_until: Option<u64> },
    /// R replicas annealed together, reweighted and resampled every `every` sweeps.
    Population {
        options: PopulationOptions,
        every: u64,
    },
}

/// A parameter ladder: slot s runs the scene's model with `parameter` = `values[s]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterLadder {
    pub parameter: Parameter,
    pub values: Vec<f64>,
}

/// `[sampler.step_adapt]`: stages of `every` sweeps steering the acceptance to `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepAdapt {
    pub target: f64,
    pub every: u64,
}

/// What the output records, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub sample_every: u64,
    pub frame_every: u64,
    pub checkpoint_every: u64,
    pub checkpoint_seconds: Option<f64>,
    pub swmr: bool,
    /// The checkpoint's path (beside the output unless the scene names one).
    pub checkpoint: PathBuf,
}

/// Everything a run is made from, resolved and checked once: the driver builds the
/// ensemble and runs the loop from this alone.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The scene file (or `OUT.h5:/scene`), which messages name.
    pub source: PathBuf,
    pub seed: u64,
    /// The resolved scene as TOML: stored in the file and sealed in every checkpoint.
    pub scene_toml: String,
    pub mesh: Arc<Mesh>,
    pub types: Vec<TypeInfo>,
    pub model: ModelSpec,
    pub chains: ChainSpec,
    /// Replicas (chains) of the run.
    pub replicas: usize,
    pub sweeps: u64,
    pub burnin: u64,
    pub plan: TemperaturePlan,
    pub engine: EngineSpec,
    /// `sampler.exchange_every` (used by tempering; recorded with the final records).
    pub exchange_every: u64,
    pub parameter_ladder: Option<ParameterLadder>,
    pub step_adapt: Option<StepAdapt>,
    /// The final quench, if the scene asks for one.
    pub quench: Option<QuenchOptions>,
    pub recording: Recording,
    /// `[initial]`: the file and slot of an earlier run a fresh run starts from.
    pub initial: Option<(PathBuf, usize)>,
    /// Whether `vesica resume --extend` can continue the run (a constant temperature).
    pub extendable: bool,
    /// The scene's `sampler.kind`, for the run's metadata.
    pub kind: SamplerKind,
}

impl RunSpec {
    /// The run `scene` (validated, read from `source`) describes, writing to `output`:
    /// builds the mesh and resolves the types (the errors name `source` and the key).
    pub fn resolve(source: &Path, scene: &Scene, output: &Path) -> Result<RunSpec, InputError> {
        let sp = &scene.sampler;
        let out = &scene.output;
        let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
        let types = resolve_types(scene, &mesh, source)?;
        let engine = match sp.kind {
            SamplerKind::Anneal => EngineSpec::Anneal,
            SamplerKind::Tempering => EngineSpec::Tempering {
                adapt_until: (sp.ladder == Ladder::Adaptive).then_some(sp.burnin),
            },
            SamplerKind::Population => {
                let p = sp.population.clone().unwrap_or_default();
                EngineSpec::Population {
                    options: PopulationOptions {
                        ess_fraction: p.ess_fraction,
                        resampling: match p.resampling {
                            crate::scene::Resampling::Systematic => Resampling::Systematic,
                            crate::scene::Resampling::Nearest => Resampling::Nearest,
                        },
                    },
                    every: p.every,
                }
            }
        };
        Ok(RunSpec {
            source: source.to_path_buf(),
            seed: scene.seed,
            scene_toml: scene.to_toml(),
            mesh,
            types,
            model: ModelSpec::of(scene),
            chains: ChainSpec::of(scene),
            replicas: sp.replicas,
            sweeps: sp.sweeps,
            burnin: sp.burnin,
            plan: temperature_plan(scene),
            engine,
            exchange_every: sp.exchange_every,
            parameter_ladder: sp.parameter_ladder.as_ref().map(|l| ParameterLadder {
                parameter: match l.key {
                    LadderKey::LineTension => Parameter::LineTension,
                    LadderKey::ThetaC => Parameter::CriticalAngleDeg,
                },
                values: l.values.clone(),
            }),
            step_adapt: sp.step_adapt.as_ref().map(|a| StepAdapt {
                target: a.target,
                every: a.every,
            }),
            quench: sp.quench.then(|| QuenchOptions {
                method: sp.quench_method,
                smoothing: sp
                    .quench_smoothing
                    .clone()
                    .unwrap_or_else(|| crate::minimize::SMOOTHING.to_vec()),
                stage_evaluations: sp
                    .quench_stage_evaluations
                    .unwrap_or(crate::minimize::STAGE_EVALUATIONS),
                force_tolerance: sp.quench_tolerance,
                energy_tolerance: sp.quench_energy_tolerance.unwrap_or(0.0),
                max_iterations: sp.quench_max_iterations,
            }),
            recording: Recording {
                sample_every: out.sample_every,
                frame_every: out.frame_every,
                checkpoint_every: out.checkpoint_every,
                checkpoint_seconds: out.checkpoint_seconds,
                swmr: out.swmr,
                checkpoint: crate::format::checkpoint::path_for(output, out.checkpoint.as_deref()),
            },
            initial: scene
                .initial
                .as_ref()
                .map(|i| (PathBuf::from(&i.from), i.slot)),
            extendable: extendable(scene).is_ok(),
            kind: sp.kind,
        })
    }

    /// Slots of the temperature plan (one per replica).
    pub fn slots(&self) -> usize {
        self.plan.slots()
    }

    /// Whether replicas exchange configurations (tempering).
    pub fn tempering(&self) -> bool {
        matches!(self.engine, EngineSpec::Tempering { .. })
    }

    /// The slots whose best configuration and lowest energy the run reports: slot 0 of
    /// a ladder, every replica of an anneal or a population.
    pub fn target_slots(&self) -> usize {
        if self.tempering() {
            1
        } else {
            self.replicas
        }
    }

    /// What the output file records about the run before its first sweep.
    pub fn run_info(&self, terms: Vec<&'static str>) -> RunInfo {
        let types = &self.types;
        let c0 = Continuum::of(types[0].eps, types[0].kappa, self.mesh.radius);
        RunInfo {
            seed: self.seed,
            scene_toml: self.scene_toml.clone(),
            mesh: self.mesh.clone(),
            slots: self.slots(),
            terms,
            gamma: c0.gamma,
            young_modulus: c0.young_modulus,
            bending_rigidity: c0.bending_rigidity,
            type_names: types.iter().map(|t| t.name.clone()).collect(),
            type_eps: types.iter().map(|t| t.eps).collect(),
            type_kappa: types.iter().map(|t| t.kappa).collect(),
            type_count: types.iter().map(|t| t.count as i64).collect(),
            line_tension: self.model.line_tension,
            bend: match self.model.bend {
                BendKind::SeungNelson => "seung-nelson".into(),
                BendKind::Critical => "critical".into(),
            },
            theta_c_deg: if self.model.bend == BendKind::Critical {
                self.model.theta_c_deg
            } else {
                f64::NAN
            },
            pressure: self.model.pressure,
            sampler: match self.kind {
                SamplerKind::Anneal => "anneal",
                SamplerKind::Tempering => "tempering",
                SamplerKind::Population => "population",
            }
            .into(),
            tempering: self.tempering(),
            hmc: self.chains.hmc.is_some(),
            step_adapt: self.step_adapt.is_some(),
        }
    }

    /// The configuration `[initial]` names, checked against this run's mesh and types.
    pub fn load_initial(&self) -> Result<Option<Configuration>, InputError> {
        match &self.initial {
            None => Ok(None),
            Some((from, slot)) => {
                load_initial_from(&self.source, from, *slot, &self.mesh, &self.types).map(Some)
            }
        }
    }
}

/// Whether `vesica resume --extend` can continue a run of this scene past its end: Err
/// says why not. Only a run at constant temperature can: an annealing schedule has
/// ended, and population annealing's resampling steps are fixed by its sweeps.
pub fn extendable(scene: &Scene) -> Result<(), String> {
    let sp = &scene.sampler;
    if sp.kind == SamplerKind::Population {
        return Err("population annealing cannot be extended: its schedule and \
                    resampling steps are fixed by sampler.sweeps"
            .into());
    }
    let schedule = match sp.kind {
        SamplerKind::Tempering => sp.schedule.clone(),
        _ => Some(sp.schedule_or_default()),
    };
    match schedule {
        Some(s) if s.kind != ScheduleKind::Constant => Err(format!(
            "its {} schedule (from {:e} to {:e} over the run's sweeps) has ended; only a run \
             at constant temperature (sampler.schedule.kind = \"constant\", or tempering \
             without a schedule) can be extended",
            format!("{:?}", s.kind).to_lowercase(),
            s.t_start,
            s.t_end
        )),
        _ => Ok(()),
    }
}
