//! Constructions several physics tests share: a shell quenched to its minimum, and a
//! chain of several particle types placed at random with a line tension.

use std::sync::Arc;

use vesica::mc::{SweepOrder, VesicleChain};
use vesica::mesh::Mesh;
use vesica::minimize::{quench, QuenchOptions};
use vesica::model::{Absent, Bend, LineTension, Material, Model, SeungNelson, Term, Typed};
use vesica::rng::stream;
use vesica::spec::{place_types, TypeInfo};
use vesica::state::Shell;

/// Quenches `shell` in place to its minimum under `model` (force below 1e-11, at most
/// 200 000 iterations, converged asserted): the energy there.
pub fn quench_to_minimum<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
    model: &Model<M, B, L, P>,
    shell: &mut Shell,
) -> f64 {
    let q = quench(
        model,
        shell,
        &QuenchOptions {
            force_tolerance: 1e-11,
            max_iterations: 200_000,
            ..QuenchOptions::default()
        },
    );
    assert!(q.converged, "{q:?}");
    q.energy_after.total()
}

/// A chain with line tension.
pub type LtChain = VesicleChain<Typed, Bend<SeungNelson>, LineTension, Absent>;

/// A chain on `mesh` with the types `(eps, kappa, count)` placed at random from `seed`,
/// Seung-Nelson bending, line tension 2e-3, step 0.05, in `order`.
pub fn typed_chain(
    mesh: Arc<Mesh>,
    types: &[(f64, f64, usize)],
    seed: u64,
    order: SweepOrder,
) -> LtChain {
    let infos: Vec<TypeInfo> = types
        .iter()
        .enumerate()
        .map(|(k, &(eps, kappa, count))| TypeInfo {
            name: format!("t{k}"),
            eps,
            kappa,
            count,
        })
        .collect();
    let mut rng = stream(seed, 1);
    let placed = place_types(&infos, &mut rng);
    let constants: Vec<(f64, f64)> = types.iter().map(|&(e, k, _)| (e, k)).collect();
    let model = Arc::new(Model::new(
        mesh.clone(),
        Typed::new(&constants),
        Bend(SeungNelson),
        LineTension { gamma: 2e-3 },
        Absent,
    ));
    let shell = Shell::new(&mesh, mesh.positions.clone(), placed);
    VesicleChain::new(model, shell, types.len(), rng, 0.05).with_order(order)
}
