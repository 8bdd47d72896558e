//! The final records (/final, /quench, /exchange, /best, /population), written by the
//! finish stage ([`crate::format::writer::finish`]) into its copy of the run's file. One group per
//! call in [`write_final_records`]: a new group of final records is one more call there
//! (and its size in [`final_bytes`]).

use super::records::Final;
use crate::minimize::StopCriterion;
use crate::model::Energies;
use crate::os::h5::{attr, attr_str, write_array};

/// What the final records' datasets are shaped by: the energy terms present, the
/// temperature slots and the vertices.
#[derive(Debug, Clone)]
pub struct FinalLayout {
    pub terms: Vec<&'static str>,
    pub slots: usize,
    pub n: usize,
}

impl FinalLayout {
    /// One row per term (in `terms` order) plus the total.
    fn term_values(&self, e: &[Energies]) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> = self
            .terms
            .iter()
            .map(|t| {
                let k = crate::model::TERM_NAMES
                    .iter()
                    .position(|n| n == t)
                    .unwrap_or(0);
                e.iter().map(|x| x.values()[k]).collect()
            })
            .collect();
        rows.push(e.iter().map(|x| x.total()).collect());
        rows
    }

    /// The disk the final records can take, with a margin per object.
    pub fn final_bytes(&self, f: &Final) -> u64 {
        let (r, n) = (self.slots as u64, self.n as u64);
        let terms = self.terms.len() as u64 + 1;
        let mut b = r * n * 25 + r * 8 * (terms + 3);
        let mut objects = 8 + terms;
        if f.quench.is_some() {
            b += r * 8 * (terms + 5) + r + 64;
            objects += 9 + terms;
        }
        if let Some(x) = &f.exchange {
            b += (3 * x.attempts.len() as u64 + 3 * r) * 8;
            objects += 10;
        }
        if let Some(best) = &f.best {
            b += best.best.x.len() as u64 * 49;
            objects += 14;
        }
        if let Some(p) = &f.population {
            b += p.history.len() as u64 * 80 + p.ancestors.len() as u64 * 16;
            objects += 16;
        }
        b + objects * 16 * 1024
    }
}

/// Every group of final records, into `file` (the finish stage's copy). Add a group
/// here, and its size to [`FinalLayout::final_bytes`].
pub fn write_final_records(file: &hdf5::File, layout: &FinalLayout, f: &Final) -> hdf5::Result<()> {
    if let Some(b) = &f.best {
        crate::format::best::write_best(file, b)?;
    }
    if let Some(p) = &f.population {
        crate::format::best::write_population(file, p)?;
    }
    write_final_group(file, layout, f)?;
    if let Some(q) = &f.quench {
        write_quench(file, layout, q)?;
    }
    if let Some(x) = &f.exchange {
        write_exchange(file, layout, f, x)?;
    }
    Ok(())
}

fn write_final_group(file: &hdf5::File, layout: &FinalLayout, f: &Final) -> hdf5::Result<()> {
    let (r, n) = (layout.slots, layout.n);
    let g = file.create_group("final")?;
    write_array(&g, "positions", &[r, n, 3], &f.positions)?;
    write_array(&g, "types", &[r, n], &f.types)?;
    write_array(&g, "temperature", &[r], &f.temperature)?;
    write_array(&g, "replica", &[r], &f.replica)?;
    attr(&g, "step", f.step as i64)?;
    let ge = g.create_group("energy")?;
    let rows = layout.term_values(&f.energies);
    for (name, row) in layout
        .terms
        .iter()
        .chain(std::iter::once(&"total"))
        .zip(&rows)
    {
        write_array(&ge, name, &[r], row)?;
    }
    Ok(())
}

fn write_quench(
    file: &hdf5::File,
    layout: &FinalLayout,
    q: &[crate::minimize::QuenchReport],
) -> hdf5::Result<()> {
    let r = layout.slots;
    let gq = file.create_group("quench")?;
    let before: Vec<Energies> = q.iter().map(|x| x.energy_before).collect();
    let gb = gq.create_group("energy_before")?;
    for (name, row) in layout
        .terms
        .iter()
        .chain(std::iter::once(&"total"))
        .zip(&layout.term_values(&before))
    {
        write_array(&gb, name, &[r], row)?;
    }
    write_array(
        &gq,
        "max_force",
        &[r],
        &q.iter().map(|x| x.max_force).collect::<Vec<_>>(),
    )?;
    write_array(
        &gq,
        "iterations",
        &[r],
        &q.iter().map(|x| x.iterations as i64).collect::<Vec<_>>(),
    )?;
    write_array(
        &gq,
        "converged",
        &[r],
        &q.iter().map(|x| x.converged as u8).collect::<Vec<_>>(),
    )?;
    // What stopped each quench, and the measure its rule read.
    write_array(
        &gq,
        "criterion",
        &[r],
        &q.iter().map(|x| x.criterion.code()).collect::<Vec<_>>(),
    )?;
    let names: Vec<&str> = StopCriterion::ALL.iter().map(|c| c.name()).collect();
    attr_str(&gq, "criterion_names", &names.join(" "))?;
    write_array(
        &gq,
        "max_subgradient",
        &[r],
        &q.iter().map(|x| x.max_subgradient).collect::<Vec<_>>(),
    )?;
    write_array(
        &gq,
        "stages",
        &[r],
        &q.iter().map(|x| x.stages as i64).collect::<Vec<_>>(),
    )?;
    Ok(())
}

fn write_exchange(
    file: &hdf5::File,
    layout: &FinalLayout,
    f: &Final,
    x: &crate::sampler::ExchangeStats,
) -> hdf5::Result<()> {
    let r = layout.slots;
    let gx = file.create_group("exchange")?;
    let to_i64 = |v: &[u64]| v.iter().map(|&a| a as i64).collect::<Vec<_>>();
    let pairs = x.attempts.len();
    write_array(&gx, "attempts", &[pairs], &to_i64(&x.attempts))?;
    write_array(&gx, "accepts", &[pairs], &to_i64(&x.accepts))?;
    write_array(&gx, "acceptance", &[pairs], &x.acceptance())?;
    write_array(&gx, "round_trips", &[r], &to_i64(&x.round_trips))?;
    write_array(&gx, "up_fraction", &[r], &x.up_fraction())?;
    write_array(&gx, "ladder", &[r], &f.ladder)?;
    attr(&gx, "rounds", x.rounds as i64)?;
    attr(&gx, "exchange_every", f.exchange_every as i64)?;
    attr(
        &gx,
        "mean_round_trip_sweeps",
        x.mean_round_trip_rounds() * f.exchange_every as f64,
    )?;
    Ok(())
}
