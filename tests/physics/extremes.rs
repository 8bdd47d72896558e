//! The corners users reach: FvK numbers from 1 to 1e7, critical angles from 1 to 180
//! degrees, T = 0 and T = 10 (crumpling), soft fractions 0 and 1, a soft modulus 1e-6
//! of the hard one, kappa~ = 0. For each: 1e6 moves through the scene dispatch, no NaN,
//! and the running energy agrees with a fresh recomputation to 1e-9 relative.
//! `cargo test --release --test physics extremes:: -- --nocapture` prints the drift table that
//! docs/extremes.md quotes.

use std::path::Path;
use std::sync::Arc;

use vesica::mesh::Mesh;
use vesica::model::{Material, Model, Term};
use vesica::sampler::Chain;
use vesica::scene::{parse, Scene};

use crate::common;
use vesica::spec::{make_chains, ChainSpec, ModelSpec};
use vesica::spec::{resolve_types, with_model, TypeInfo, WithModel};

const MOVES: u64 = 1_000_000;

struct Stress<'a> {
    scene: &'a Scene,
    types: &'a [TypeInfo],
    t: f64,
}

/// (relative drift, final E/N, displacement acceptance, swap acceptance)
impl WithModel for Stress<'_> {
    type Output = (f64, f64, f64, f64);
    fn call<M: Material, B: Term<M>, L: Term<M>, P: Term<M>>(
        self,
        model: Model<M, B, L, P>,
    ) -> Self::Output {
        let model = Arc::new(model);
        let mut chain = make_chains(&ChainSpec::of(self.scene), &model, self.types, 1, None)
            .pop()
            .unwrap();
        let n = model.mesh.n_vertices() as u64;
        for _ in 0..MOVES / n {
            chain.sweep(self.t);
        }
        let running = chain.energy;
        assert!(running.total().is_finite(), "running energy {running:?}");
        assert!(
            chain
                .shell
                .x
                .iter()
                .all(|v| v.iter().all(|c| c.is_finite())),
            "positions stay finite"
        );
        let fresh = model.energies(&chain.shell);
        assert!(fresh.total().is_finite(), "fresh energy {fresh:?}");
        // Relative to the sum of the terms' magnitudes (the total can cancel to ~0).
        let scale: f64 = fresh
            .values()
            .iter()
            .map(|v| v.abs())
            .sum::<f64>()
            .max(1e-300);
        let drift = (running.total() - fresh.total()).abs() / scale;
        (
            drift,
            fresh.total() / n as f64,
            chain.stats.displacement.rate(),
            chain.stats.swap.rate(),
        )
    }
}

fn case(name: &str, text: &str, t: f64) -> f64 {
    let scene = parse(Path::new(name), text, &[])
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .scene;
    let mesh = Arc::new(Mesh::icosadeltahedron(scene.mesh.p, scene.mesh.q));
    let types = resolve_types(&scene, &mesh, Path::new(name)).unwrap();
    let (drift, e, acc, swap) = with_model(
        &ModelSpec::of(&scene),
        mesh,
        &types,
        Stress {
            scene: &scene,
            types: &types,
            t,
        },
    );
    println!("| {name:<28} | {t:>6} | {e:>12.5e} | {acc:>6.3} | {swap:>6.3} | {drift:>8.1e} |");
    assert!(drift <= 1e-9, "{name}: relative drift {drift:e}");
    drift
}

fn one_type(fvk: f64) -> common::Scene {
    common::Scene::new().mesh(4, 2).material(2.0, fvk)
}

fn critical(s: common::Scene, theta_c_deg: f64) -> common::Scene {
    s.set("energy.bend", "critical")
        .set("energy.theta_c_deg", theta_c_deg)
}

fn two_type(soft_fraction: f64, soft_eps: f64, gamma: f64) -> common::Scene {
    let hard = common::Type::new("hard", 2.0, 0.5);
    let soft = common::Type::new("soft", soft_eps, 0.005);
    common::Scene::new()
        .mesh(4, 2)
        .line_tension(gamma)
        .types(&[hard, soft], &[1.0 - soft_fraction, soft_fraction])
}

#[test]
fn extreme_parameters_stay_finite_and_consistent() {
    println!("| case | T | E/N | acc | swap acc | drift |");
    println!("|---|---|---|---|---|---|");
    for fvk in [1.0, 1e3, 1e7] {
        case(&format!("fvk = {fvk:e}"), &one_type(fvk).text(), 1e-4);
    }
    for theta in [1.0, 14.0, 180.0] {
        case(
            &format!("critical, theta_c = {theta}"),
            &critical(one_type(3500.0), theta).text(),
            1e-4,
        );
    }
    case("T = 0", &one_type(3500.0).text(), 0.0);
    case("T = 10 (crumpling)", &one_type(3500.0).text(), 10.0);
    case(
        "T = 10, critical 5 deg",
        &critical(one_type(3500.0), 5.0).text(),
        10.0,
    );
    case("soft fraction 0", &two_type(0.0, 2.0, 0.01).text(), 1e-4);
    case("soft fraction 1", &two_type(1.0, 2.0, 0.01).text(), 1e-4);
    case(
        "soft eps 1e-6 of hard",
        &two_type(0.05, 2e-6, 0.0).text(),
        1e-4,
    );
    case(
        "soft eps 1e-6, T = 10",
        &two_type(0.05, 2e-6, 0.01).text(),
        10.0,
    );
    case(
        "kappa~ = 0",
        &common::Scene::new()
            .mesh(4, 2)
            .set("material.eps", 2.0)
            .set("material.kappa", 0.0)
            .text(),
        1e-4,
    );
    case(
        "pressure 0.1, T = 1e-3",
        &one_type(100.0).set("energy.pressure", 0.1).text(),
        1e-3,
    );
}
