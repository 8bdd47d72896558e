//! Thermal physics of the vesicle chain: at low temperature the shell is harmonic about
//! its minimum, so <E - E_min> = (3N - 6) T / 2 (six rigid-body zero modes).

use std::sync::Arc;

use vesica::mc::VesicleChain;
use vesica::mesh::Mesh;
use vesica::model::{Absent, Bend, Model, SeungNelson, Uniform};
use vesica::rng::stream;
use vesica::sampler::Chain;
use vesica::state::Shell;

use crate::support::quench_to_minimum;

#[test]
fn low_temperature_energy_follows_equipartition() {
    let mesh = Arc::new(Mesh::icosadeltahedron(3, 0));
    let n = mesh.n_vertices();
    let model = Arc::new(Model::new(
        mesh.clone(),
        Uniform::new(2.0, 1.0),
        Bend(SeungNelson),
        Absent,
        Absent,
    ));
    let mut shell = Shell::new(&mesh, mesh.positions.clone(), vec![0; n]);
    let e_min = quench_to_minimum(&model, &mut shell);
    for (t, seed) in [(1e-7f64, 1u64), (1e-6, 2)] {
        // A step with acceptance of about 40-50%: zeta ~ sqrt(T / k).
        let step = 1.2 * t.sqrt();
        let mut chain = VesicleChain::new(model.clone(), shell.clone(), 1, stream(seed, 1), step);
        for _ in 0..3000 {
            chain.sweep(t);
        }
        let (mut sum, mut count) = (0.0, 0u64);
        for _ in 0..30_000 {
            chain.sweep(t);
            sum += chain.energy.total() - e_min;
            count += 1;
        }
        let mean = sum / count as f64;
        let expected = (3 * n - 6) as f64 * t / 2.0;
        let acc = chain.stats.displacement.rate();
        println!("T = {t:e}: <E - E_min> = {mean:.6e}, (3N-6)T/2 = {expected:.6e}, ratio {:.4}, acceptance {acc:.3}", mean / expected);
        assert!(
            (mean / expected - 1.0).abs() < 0.015,
            "T = {t}: ratio {}",
            mean / expected
        );
        let (_, drift) = chain.resync();
        assert!(drift.abs() < 1e-12);
    }
}
