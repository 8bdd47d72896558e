//! A vesicle chain's clone (`Respawn for VesicleChain`) copies the whole chain and
//! continues on the stream it is given.

use vesica::rng::stream;
use vesica::sampler::{Chain, Respawn, CLONE_BASE};

#[test]
fn vesicle_clone_copies_the_whole_chain_and_continues_on_its_own_stream() {
    use std::sync::Arc;
    use vesica::mc::VesicleChain;
    use vesica::mesh::Mesh;
    use vesica::model::{Absent, Bend, Critical, LineTension, Model, Typed};
    use vesica::spec::{place_types, TypeInfo};
    use vesica::state::Shell;

    let mesh = Arc::new(Mesh::icosadeltahedron(3, 1));
    let n = mesh.n_vertices();
    let types = [
        TypeInfo {
            name: "hard".into(),
            eps: 2.0,
            kappa: 0.5,
            count: n - n / 3,
        },
        TypeInfo {
            name: "soft".into(),
            eps: 0.5,
            kappa: 0.05,
            count: n / 3,
        },
    ];
    let model = Arc::new(Model::new(
        mesh.clone(),
        Typed::new(&[(2.0, 0.5), (0.5, 0.05)]),
        Bend(Critical::from_degrees(10.0)),
        LineTension { gamma: 0.1 },
        Absent,
    ));
    let mut rng = stream(1, 1);
    let shell = Shell::new(&mesh, mesh.positions.clone(), place_types(&types, &mut rng));
    let mut chain = VesicleChain::new(model, shell, 2, rng, 0.05);
    let t = 2e-3;
    for _ in 0..20 {
        chain.sweep(t);
    }
    assert!(chain.stats.displacement.accepted > 0 && chain.stats.swap.accepted > 0);

    // On the original's own stream position, a clone is indistinguishable from it: same
    // trajectory bit for bit, so positions, types, energies, caches and swap lists were
    // all copied.
    let mut twin = chain.respawn(chain.rng.clone());
    // On a fresh stream: the same configuration, then its own path.
    let fresh = stream(1, CLONE_BASE + 3);
    let mut other = chain.respawn(fresh.clone());
    assert_eq!(other.rng, fresh);
    let mut st = other.state();
    st.rng = chain.rng.clone();
    assert_eq!(st, chain.state());
    for _ in 0..20 {
        chain.sweep(t);
        twin.sweep(t);
        other.sweep(t);
    }
    assert_eq!(twin.state(), chain.state());
    assert_ne!(other.state().x, chain.state().x);
    // The clone's running energy stays that of its configuration.
    let (e, drift) = other.resync();
    assert!(
        drift.abs() <= 1e-9 * e.total().abs().max(1e-300),
        "drift {drift}"
    );
}
