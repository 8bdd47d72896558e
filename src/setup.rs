//! From a scene to what a run is made of: the resolved material (FvK number to kappa~,
//! type counts), the temperature plan, the initial configurations and chains, the run's
//! metadata, and the one-time choice of the monomorphised `Model` for the terms the
//! scene names.

use std::sync::Arc;

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::error::InputError;
use crate::format::reader::Configuration;
use crate::format::writer::RunInfo;
use crate::mc::{HmcParams, VesicleChain};
use crate::mesh::Mesh;
use crate::model::material::series;
use crate::model::{
    Absent, Bend, Critical, LineTension, Material, Model, Pressure, SeungNelson, Term, Typed,
    Uniform,
};
use crate::sampler::{Schedule, TemperaturePlan};
use crate::scene::{BendKind, LadderKey, LoadedScene, SamplerKind, Scene};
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

/// Builds the model the scene names (only its terms) and hands it to `action`.
pub fn with_model<A: WithModel>(
    scene: &Scene,
    mesh: Arc<Mesh>,
    types: &[TypeInfo],
    action: A,
) -> A::Output {
    if types.len() > 1 {
        let m = Typed::new(&types.iter().map(|t| (t.eps, t.kappa)).collect::<Vec<_>>());
        // A line-tension ladder needs the term in every slot, even where the scene's own
        // value is 0, so that all slots share one monomorphised model.
        let ladder_needs_it = scene
            .sampler
            .parameter_ladder
            .as_ref()
            .is_some_and(|l| l.key == LadderKey::LineTension);
        if scene.material.line_tension != 0.0 || ladder_needs_it {
            let l = LineTension {
                gamma: scene.material.line_tension,
            };
            pick_bend(scene, mesh, m, l, action)
        } else {
            pick_bend(scene, mesh, m, Absent, action)
        }
    } else {
        pick_bend(
            scene,
            mesh,
            Uniform::new(types[0].eps, types[0].kappa),
            Absent,
            action,
        )
    }
}

fn pick_bend<M: Material, L: Term<M>, A: WithModel>(
    scene: &Scene,
    mesh: Arc<Mesh>,
    m: M,
    l: L,
    action: A,
) -> A::Output {
    match scene.energy.bend {
        BendKind::SeungNelson => pick_pressure(scene, mesh, m, Bend(SeungNelson), l, action),
        BendKind::Critical => {
            let b = Bend(Critical::from_degrees(scene.energy.theta_c_deg));
            pick_pressure(scene, mesh, m, b, l, action)
        }
    }
}

fn pick_pressure<M: Material, B: Term<M>, L: Term<M>, A: WithModel>(
    scene: &Scene,
    mesh: Arc<Mesh>,
    m: M,
    b: B,
    l: L,
    action: A,
) -> A::Output {
    if scene.energy.pressure != 0.0 {
        let p = Pressure {
            p: scene.energy.pressure,
        };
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

/// A starting configuration taken from an earlier run (`[initial] from = "old.h5"`):
/// the stored configuration of its slot, checked against this scene.
pub type Initial = Configuration;

/// Reads `[initial]`: the final state of a slot of an earlier, complete run, which must
/// have the same mesh and the same number of vertices of each type.
pub fn load_initial(
    loaded: &LoadedScene,
    mesh: &Mesh,
    types: &[TypeInfo],
) -> Result<Option<Initial>, InputError> {
    let Some(spec) = &loaded.scene.initial else {
        return Ok(None);
    };
    let here = |m: String| InputError::at(&loaded.path, "initial.from", m);
    // stat first: HDF5 would wait for ever on a FIFO.
    if !std::fs::metadata(&spec.from).is_ok_and(|m| m.is_file())
        && std::path::Path::new(&spec.from).exists()
    {
        return Err(here(format!("{}: not a regular file", spec.from)));
    }
    let stored = crate::format::reader::read_slot(std::path::Path::new(&spec.from), spec.slot)
        .map_err(|e| here(e.0))?;
    let (x, t) = (&stored.x, &stored.types);
    if x.len() != mesh.n_vertices() {
        return Err(here(format!(
            "{} has {} vertices; this scene's mesh has {}",
            spec.from,
            x.len(),
            mesh.n_vertices()
        )));
    }
    for (k, info) in types.iter().enumerate() {
        let have = t.iter().filter(|&&v| v as usize == k).count();
        if have != info.count {
            return Err(here(format!(
                "{} has {have} vertices of type {k}; this scene needs {} (`{}`)",
                spec.from, info.count, info.name
            )));
        }
    }
    if t.iter().any(|&v| v as usize >= types.len()) {
        return Err(here(format!(
            "{} has more vertex types than this scene",
            spec.from
        )));
    }
    Ok(Some(stored))
}

/// The chains of a fresh run: replica r draws its type placement and its moves from
/// stream r + 1 of the seed. With `initial`, every replica starts from that
/// configuration instead of the sphere with randomly placed types.
pub fn make_chains<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    scene: &Scene,
    model: &Arc<Model<M, B, L, P>>,
    types: &[TypeInfo],
    slots: usize,
    initial: Option<&Initial>,
) -> Vec<VesicleChain<M, B, L, P>> {
    let hmc = hmc_params(scene);
    (0..slots)
        .map(|r| {
            let mut rng = crate::rng::replica(scene.seed, r);
            let shell = match initial {
                Some(i) => Shell::new(&model.mesh, i.x.clone(), i.types.clone()),
                None => {
                    let t = place_types(types, &mut rng);
                    Shell::new(&model.mesh, model.mesh.positions.clone(), t)
                }
            };
            let chain =
                VesicleChain::new(model.clone(), shell, types.len(), rng, scene.sampler.step)
                    .with_order(scene.sampler.order);
            match hmc {
                Some(p) => chain.with_hmc(p),
                None => chain,
            }
        })
        .collect()
}

/// What the output file records about the run before its first sweep.
pub fn run_info(
    scene: &Scene,
    mesh: &Arc<Mesh>,
    terms: Vec<&'static str>,
    types: &[TypeInfo],
    slots: usize,
) -> RunInfo {
    let c0 = Continuum::of(types[0].eps, types[0].kappa, mesh.radius);
    let tempering = scene.sampler.kind == SamplerKind::Tempering;
    RunInfo {
        seed: scene.seed,
        scene_toml: scene.to_toml(),
        mesh: mesh.clone(),
        slots,
        terms,
        gamma: c0.gamma,
        young_modulus: c0.young_modulus,
        bending_rigidity: c0.bending_rigidity,
        type_names: types.iter().map(|t| t.name.clone()).collect(),
        type_eps: types.iter().map(|t| t.eps).collect(),
        type_kappa: types.iter().map(|t| t.kappa).collect(),
        type_count: types.iter().map(|t| t.count as i64).collect(),
        line_tension: scene.material.line_tension,
        bend: match scene.energy.bend {
            BendKind::SeungNelson => "seung-nelson".into(),
            BendKind::Critical => "critical".into(),
        },
        theta_c_deg: if scene.energy.bend == BendKind::Critical {
            scene.energy.theta_c_deg
        } else {
            f64::NAN
        },
        pressure: scene.energy.pressure,
        sampler: match scene.sampler.kind {
            SamplerKind::Anneal => "anneal",
            SamplerKind::Tempering => "tempering",
            SamplerKind::Population => "population",
        }
        .into(),
        tempering,
        hmc: scene.sampler.hmc.is_some(),
        step_adapt: scene.sampler.step_adapt.is_some(),
    }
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
