//! `vesica energy`: recomputes the final energies of a file from its positions and types
//! and compares them with the stored ones and the run's own drift record.

use std::path::Path;
use std::process::ExitCode;

use crate::error::{InputError, RunError};
use crate::format::reader::{Configuration, Stored, VesicaFile};
use crate::model::{Material, Model, Term, TERM_NAMES};
use crate::spec::{resolve_types, with_model, ModelSpec, WithModel};
use crate::state::Shell;

struct Recompute<'a>(&'a [Configuration]);

impl WithModel for Recompute<'_> {
    type Output = Vec<[f64; 5]>;
    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Self::Output {
        self.0
            .iter()
            .map(|c| {
                let e = model.energies(&Shell::new(&model.mesh, c.x.clone(), c.types.clone()));
                let v = e.values();
                [v[0], v[1], v[2], v[3], e.total()]
            })
            .collect()
    }
}

/// Every slot's final energy per term (stretch, bend, line tension, pressure, total),
/// recomputed from the stored configuration; with a parameter ladder, slot s under its
/// own Hamiltonian (the ladder's key set to values[s]).
pub fn recompute(stored: &Stored, file: &Path) -> Result<Vec<[f64; 5]>, InputError> {
    let types = resolve_types(&stored.scene, &stored.mesh, file)?;
    let Some(ladder) = &stored.scene.sampler.parameter_ladder else {
        return Ok(with_model(
            &ModelSpec::of(&stored.scene),
            stored.mesh.clone(),
            &types,
            Recompute(&stored.shells),
        ));
    };
    let mut rows = Vec::with_capacity(stored.shells.len());
    for (slot, shell) in stored.shells.iter().enumerate() {
        let mut scene = stored.scene.clone();
        if let Some(&v) = ladder.values.get(slot) {
            ladder.key.set(&mut scene, v);
        }
        let one = std::slice::from_ref(shell);
        rows.extend(with_model(
            &ModelSpec::of(&scene),
            stored.mesh.clone(),
            &types,
            Recompute(one),
        ));
    }
    Ok(rows)
}

/// Prints stored against recomputed energies; exit 1 on a mismatch beyond 1e-9.
pub fn check_energy(file: &Path) -> Result<ExitCode, RunError> {
    // A live run opens read-only; it has no final state yet (the reader says so).
    let f = VesicaFile::open(file)?;
    let stored = f.read_final()?;
    let fresh = recompute(&stored, file)?;
    let n = stored.mesh.n_vertices() as f64;
    let mut worst = 0.0f64;
    println!(
        "{}: N = {}, {} slot(s)",
        file.display(),
        stored.mesh.n_vertices(),
        fresh.len()
    );
    for (slot, row) in fresh.iter().enumerate() {
        println!("slot {slot}:");
        for (name, values) in &stored.energy {
            let k = if name == "total" {
                4
            } else {
                TERM_NAMES.iter().position(|t| t == name).unwrap_or(4)
            };
            let Some(&a) = values.get(slot) else {
                return Err(InputError(format!(
                    "{}: final/energy/{name} has no slot {slot}",
                    file.display()
                ))
                .into());
            };
            let b = row[k];
            let rel = (a - b).abs() / b.abs().max(1.0);
            worst = worst.max(rel);
            println!("  {name:<13} stored {a:>20.12}  recomputed {b:>20.12}  per vertex {:>14.9}  rel diff {rel:.1e}", b / n);
        }
    }
    // The run's own check: running (incremental) against fresh energies at every sample.
    let drift: Vec<f64> = f.read_vec("samples/drift")?;
    let total: Vec<f64> = f.read_vec("samples/energy/total")?;
    let max_drift = drift
        .iter()
        .zip(&total)
        .map(|(d, e)| d.abs() / e.abs().max(1.0))
        .fold(0.0, f64::max);
    println!(
        "largest relative drift of the running energy over {} samples: {max_drift:.1e}",
        drift.len()
    );
    if worst > 1e-9 || max_drift > 1e-9 {
        println!("MISMATCH: stored vs recomputed {worst:.2e}, running-energy drift {max_drift:.2e} (limit 1e-9)");
        return Ok(ExitCode::from(1));
    }
    println!("ok: stored and recomputed energies agree (largest relative difference {worst:.1e})");
    Ok(ExitCode::SUCCESS)
}
