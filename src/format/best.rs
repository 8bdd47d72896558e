//! The lowest-energy configuration a run's target slots have seen (`/best`), and the
//! population-annealing record (`/population`): written once, with the final records.

use serde::{Deserialize, Serialize};

use crate::minimize::QuenchReport;
use crate::model::{Energies, TERM_NAMES};
use crate::os::h5::{attr, attr_str};
use crate::sampler::StepRecord;

/// The best configuration seen at a sample (energies are fresh recomputations). Its own
/// type, not a [`crate::format::reader::Configuration`]: it is serialised into the
/// checkpoint, with positions as `[f64; 3]` as in `mc::ChainState` (nalgebra's vectors
/// have no serde form in this build), and carries where and when it was seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// The sweep at which it was seen.
    pub step: u64,
    /// The slot (and replica) that held it.
    pub slot: usize,
    pub replica: usize,
    pub energy: Energies,
    pub x: Vec<[f64; 3]>,
    pub types: Vec<u8>,
}

/// `/best` as written: the configuration, and its quench when the scene asks for one.
pub struct BestRecord {
    pub best: Best,
    pub quench: Option<(QuenchReport, Vec<[f64; 3]>)>,
    /// Names of the energy terms present.
    pub terms: Vec<&'static str>,
    /// The lowest total energy among the quenched best and the quenched final target
    /// slots (or the unquenched ones without a quench): the run's ground-state estimate.
    pub lowest_total: f64,
}

/// A whole dataset from data and shape.
fn write_array<T: hdf5::H5Type>(
    g: &hdf5::Group,
    name: &str,
    data: &[T],
    shape: &[usize],
) -> hdf5::Result<()> {
    crate::os::h5::write_array(g, name, shape, data)
}

fn write_energies(g: &hdf5::Group, name: &str, e: &Energies, terms: &[&str]) -> hdf5::Result<()> {
    let eg = g.create_group(name)?;
    for (k, t) in TERM_NAMES.iter().enumerate() {
        if terms.contains(t) {
            write_array(&eg, t, &[e.values()[k]], &[1])?;
        }
    }
    write_array(&eg, "total", &[e.total()], &[1])
}

fn flat(x: &[[f64; 3]]) -> Vec<f64> {
    x.iter().flatten().copied().collect()
}

pub fn write_best(file: &hdf5::File, r: &BestRecord) -> hdf5::Result<()> {
    let g = file.create_group("best")?;
    let n = r.best.x.len();
    write_array(&g, "positions", &flat(&r.best.x), &[n, 3])?;
    write_array(&g, "types", &r.best.types, &[n])?;
    write_energies(&g, "energy", &r.best.energy, &r.terms)?;
    attr(&g, "step", r.best.step as i64)?;
    attr(&g, "slot", r.best.slot as i64)?;
    attr(&g, "replica", r.best.replica as i64)?;
    attr(&g, "lowest_total", r.lowest_total)?;
    if let Some((q, x)) = &r.quench {
        write_array(&g, "quenched_positions", &flat(x), &[n, 3])?;
        write_energies(&g, "quenched_energy", &q.energy_after, &r.terms)?;
        attr(&g, "quench_max_force", q.max_force)?;
        attr(&g, "quench_iterations", q.iterations as i64)?;
        attr(&g, "quench_converged", q.converged as u8)?;
        attr_str(&g, "quench_criterion", q.criterion.name())?;
        attr(&g, "quench_max_subgradient", q.max_subgradient)?;
    }
    Ok(())
}

/// What population annealing leaves: its steps and its final weights and families.
pub struct PopulationRecord {
    pub history: Vec<StepRecord>,
    pub ancestors: Vec<usize>,
    pub log_weights: Vec<f64>,
    pub ln_z: f64,
    pub clones: u64,
    pub ess_fraction: f64,
    pub resampling: &'static str,
    pub every: u64,
}

pub fn write_population(file: &hdf5::File, p: &PopulationRecord) -> hdf5::Result<()> {
    let g = file.create_group("population")?;
    let h = &p.history;
    let s = h.len();
    let col = |f: &dyn Fn(&StepRecord) -> f64| h.iter().map(f).collect::<Vec<f64>>();
    write_array(
        &g,
        "step",
        &h.iter().map(|r| r.sweep as i64).collect::<Vec<_>>(),
        &[s],
    )?;
    write_array(&g, "temperature", &col(&|r| r.t), &[s])?;
    write_array(
        &g,
        "reweighted",
        &h.iter().map(|r| r.reweighted as u8).collect::<Vec<_>>(),
        &[s],
    )?;
    write_array(&g, "ess", &col(&|r| r.ess), &[s])?;
    write_array(&g, "mean_energy", &col(&|r| r.mean_energy), &[s])?;
    write_array(
        &g,
        "resampled",
        &h.iter().map(|r| r.resampled as u8).collect::<Vec<_>>(),
        &[s],
    )?;
    write_array(
        &g,
        "survivors",
        &h.iter().map(|r| r.survivors as i64).collect::<Vec<_>>(),
        &[s],
    )?;
    write_array(&g, "ln_z", &col(&|r| r.ln_z), &[s])?;
    write_array(
        &g,
        "families",
        &h.iter().map(|r| r.families as i64).collect::<Vec<_>>(),
        &[s],
    )?;
    write_array(&g, "family_entropy", &col(&|r| r.family_entropy), &[s])?;
    let r = p.ancestors.len();
    write_array(
        &g,
        "ancestors",
        &p.ancestors.iter().map(|&a| a as i64).collect::<Vec<_>>(),
        &[r],
    )?;
    write_array(&g, "log_weights", &p.log_weights, &[r])?;
    attr(&g, "ln_z", p.ln_z)?;
    attr(&g, "clones", p.clones as i64)?;
    attr(&g, "ess_fraction", p.ess_fraction)?;
    attr_str(&g, "resampling", p.resampling)?;
    attr(&g, "sweeps_per_step", p.every as i64)?;
    Ok(())
}
