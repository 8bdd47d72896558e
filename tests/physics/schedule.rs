//! Cooling schedules against their formulas, and the slot temperatures of a scene.
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use vesica::sampler::schedule::ScheduleKind;
use vesica::sampler::Schedule;
use vesica::spec::temperature_plan;

fn sched(kind: ScheduleKind, a: f64, b: f64) -> Schedule {
    Schedule {
        kind,
        t_start: a,
        t_end: b,
        exponent: 3.0,
        sweeps: 101,
    }
}

#[test]
fn schedules_follow_their_formulas_and_end_exactly_at_t_end() {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-15 * y.abs().max(1e-300);
    for (kind, mid) in [
        (ScheduleKind::Constant, 1e-3),
        (ScheduleKind::Linear, 1e-3 + (1e-5 - 1e-3) * 0.5),
        (ScheduleKind::Exponential, 1e-3 * (1e-5f64 / 1e-3).powf(0.5)),
        (ScheduleKind::Power, 1e-5 + (1e-3 - 1e-5) * 0.5f64.powi(3)),
    ] {
        let s = sched(kind, 1e-3, 1e-5);
        assert!(close(s.at(0), 1e-3), "{kind:?} start");
        assert!(
            close(s.at(50), mid),
            "{kind:?} midpoint {} vs {mid}",
            s.at(50)
        );
        let end = if kind == ScheduleKind::Constant {
            1e-3
        } else {
            1e-5
        };
        assert!(close(s.at(100), end), "{kind:?} end");
        assert_eq!(
            s.at(100),
            s.at(5000),
            "beyond the last sweep the temperature stays"
        );
    }
    // Linear to exactly zero: the last sweep is at T = 0.
    assert_eq!(sched(ScheduleKind::Linear, 1e-3, 0.0).at(100), 0.0);
    // Monotone cooling.
    let s = sched(ScheduleKind::Power, 1e-3, 0.0);
    assert!((0..100).all(|n| s.at(n + 1) <= s.at(n)));
}

#[test]
fn tempering_slots_are_geometric_and_the_schedule_scales_them() {
    let text = crate::common::Scene::new()
        .mesh(2, 0)
        .set("material.eps", 1.0)
        .set("material.kappa", 1.0)
        .temper(11, 5, 1e-4, 1e-2)
        .schedule("linear", 2.0, 0.0)
        .text();
    let scene = vesica::scene::parse(Path::new("t.toml"), &text, &[])
        .unwrap()
        .scene;
    let t = temperature_plan(&scene);
    let ladder = t.initial_ladder().to_vec();
    for i in 0..5 {
        let exact = 1e-4 * 100f64.powf(i as f64 / 4.0);
        assert!(
            (ladder[i] - exact).abs() < 1e-15,
            "slot {i}: {} vs {exact}",
            ladder[i]
        );
    }
    // A schedule scales the ladder by T(n) / t_start: 1 at the start, 0.5 midway, 0 at the end.
    assert_eq!(t.slot_temperatures(&ladder, 0), ladder);
    let mid = t.slot_temperatures(&ladder, 5);
    for (m, l) in mid.iter().zip(&ladder) {
        assert!((m - 0.5 * l).abs() < 1e-18);
    }
    assert!(t.slot_temperatures(&ladder, 10).iter().all(|&x| x == 0.0));
}
