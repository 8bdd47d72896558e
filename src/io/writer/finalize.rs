//! The final records (/final, /quench, /exchange, /best, /population) and the status
//! "complete": all their disk reserved at once, so a full disk stops them before the
//! first is written.

use super::layout::{Fail, FileState};
use super::records::Final;
use crate::io::h5::{attr, attr_str, write_array};
use crate::minimize::StopCriterion;
use crate::model::Energies;

impl FileState {
    /// The disk the final records can take, with a margin per object.
    pub(super) fn final_bytes(&self, f: &Final) -> u64 {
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

    pub(super) fn write_final(&mut self, f: &Final) -> Result<(), Fail> {
        // The last consistent state on disk first; then all the final records' space at
        // once, so that a full disk stops them before the first is written.
        self.flush()?;
        let need = self.final_bytes(f);
        self.ensure(need, "writing the final records")?;
        self.leave_swmr()?;
        let (r, n) = (self.slots, self.n);
        let e = self.h5("the final records");
        let file = self.file()?;
        if let Some(b) = &f.best {
            crate::io::best::write_best(file, b).map_err(&e)?;
        }
        if let Some(p) = &f.population {
            crate::io::best::write_population(file, p).map_err(&e)?;
        }
        let g = file.create_group("final").map_err(&e)?;
        write_array(&g, "positions", &[r, n, 3], &f.positions).map_err(&e)?;
        write_array(&g, "types", &[r, n], &f.types).map_err(&e)?;
        write_array(&g, "temperature", &[r], &f.temperature).map_err(&e)?;
        write_array(&g, "replica", &[r], &f.replica).map_err(&e)?;
        attr(&g, "step", f.step as i64).map_err(&e)?;
        let ge = g.create_group("energy").map_err(&e)?;
        let rows = self.term_values(&f.energies);
        for (name, row) in self
            .terms
            .iter()
            .chain(std::iter::once(&"total"))
            .zip(&rows)
        {
            write_array(&ge, name, &[r], row).map_err(&e)?;
        }
        if let Some(q) = &f.quench {
            let gq = file.create_group("quench").map_err(&e)?;
            let before: Vec<Energies> = q.iter().map(|x| x.energy_before).collect();
            let gb = gq.create_group("energy_before").map_err(&e)?;
            for (name, row) in self
                .terms
                .iter()
                .chain(std::iter::once(&"total"))
                .zip(&self.term_values(&before))
            {
                write_array(&gb, name, &[r], row).map_err(&e)?;
            }
            write_array(
                &gq,
                "max_force",
                &[r],
                &q.iter().map(|x| x.max_force).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            write_array(
                &gq,
                "iterations",
                &[r],
                &q.iter().map(|x| x.iterations as i64).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            write_array(
                &gq,
                "converged",
                &[r],
                &q.iter().map(|x| x.converged as u8).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            // What stopped each quench, and the measure its rule read.
            write_array(
                &gq,
                "criterion",
                &[r],
                &q.iter().map(|x| x.criterion.code()).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            let names: Vec<&str> = StopCriterion::ALL.iter().map(|c| c.name()).collect();
            attr_str(&gq, "criterion_names", &names.join(" ")).map_err(&e)?;
            write_array(
                &gq,
                "max_subgradient",
                &[r],
                &q.iter().map(|x| x.max_subgradient).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
            write_array(
                &gq,
                "stages",
                &[r],
                &q.iter().map(|x| x.stages as i64).collect::<Vec<_>>(),
            )
            .map_err(&e)?;
        }
        if let Some(x) = &f.exchange {
            let gx = file.create_group("exchange").map_err(&e)?;
            let to_i64 = |v: &[u64]| v.iter().map(|&a| a as i64).collect::<Vec<_>>();
            let pairs = x.attempts.len();
            write_array(&gx, "attempts", &[pairs], &to_i64(&x.attempts)).map_err(&e)?;
            write_array(&gx, "accepts", &[pairs], &to_i64(&x.accepts)).map_err(&e)?;
            write_array(&gx, "acceptance", &[pairs], &x.acceptance()).map_err(&e)?;
            write_array(&gx, "round_trips", &[r], &to_i64(&x.round_trips)).map_err(&e)?;
            write_array(&gx, "up_fraction", &[r], &x.up_fraction()).map_err(&e)?;
            write_array(&gx, "ladder", &[r], &f.ladder).map_err(&e)?;
            attr(&gx, "rounds", x.rounds as i64).map_err(&e)?;
            attr(&gx, "exchange_every", f.exchange_every as i64).map_err(&e)?;
            attr(
                &gx,
                "mean_round_trip_sweeps",
                x.mean_round_trip_rounds() * f.exchange_every as f64,
            )
            .map_err(&e)?;
        }
        drop(e);
        // The records on disk before the status says so.
        self.flush()?;
        let e = self.h5("the final status");
        let file = self.file()?;
        attr(file, "wall_seconds", f.wall_seconds).map_err(&e)?;
        attr(file, "threads", f.threads as i64).map_err(&e)?;
        crate::io::provenance::end(file, "complete").map_err(&e)?;
        attr_str(file, "status", "complete").map_err(&e)?;
        drop(e);
        self.flush()
    }
}
