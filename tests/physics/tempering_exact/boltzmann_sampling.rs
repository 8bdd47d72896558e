//! Every slot of the engine's ladder samples its own Boltzmann distribution (energy
//! histogram and mean energy), with the power to reject the neighbouring temperatures,
//! wrong exchange rules and no exchanges at all; and every pair's swap acceptance
//! matches the value computed from the exact distributions.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use super::exchange_rules::*;
use super::statistics::*;
use super::*;
use vesica::sampler::tempering::Heading;
use vesica::sampler::{ExchangeStats, Tempering};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Exchange {
    /// `Tempering::exchange`.
    Engine,
    /// `exchange_with(rule)`.
    Scratch(Rule),
    /// No exchanges at all.
    Off,
}

struct Run {
    /// Per slot: energy level of its occupant after every recorded round.
    energies: Vec<Vec<u8>>,
    /// Per pair: outcome of every recorded attempt (engine runs only).
    accepted: Vec<Vec<bool>>,
    /// Engine statistics over the recorded rounds (engine runs only).
    stats: Option<ExchangeStats>,
    elapsed: Duration,
}

fn zeroed(st: &ExchangeStats) -> ExchangeStats {
    let mut z = st.clone();
    for v in [
        &mut z.attempts,
        &mut z.accepts,
        &mut z.round_trips,
        &mut z.up_visits,
        &mut z.labelled_visits,
    ] {
        v.iter_mut().for_each(|c| *c = 0);
    }
    z.trip_rounds = 0;
    z.rounds = 0;
    z.heading.iter_mut().for_each(|h| *h = Heading::Unknown);
    z.trip_start.iter_mut().for_each(|s| *s = None);
    z
}

/// `burn + rounds` rounds of (one sweep on every chain, one exchange round); records the
/// slot energies after each of the last `rounds`. Engine statistics restart after burn-in.
fn simulate(seed: u64, how: Exchange, burn: usize, rounds: usize) -> Run {
    let ladder = geometric_ladder();
    let chains = (0..R).map(|k| Walker::new(seed, k)).collect();
    let mut eng = Tempering::new(chains, ladder.clone(), stream(seed, 0));
    let start = Instant::now();
    let mut energies: Vec<Vec<u8>> = (0..R).map(|_| Vec::with_capacity(rounds)).collect();
    let mut accepted: Vec<Vec<bool>> = (1..R).map(|_| Vec::with_capacity(rounds / 2 + 1)).collect();
    for i in 0..burn + rounds {
        eng.run_sweeps(i as u64, 1, |slot, _| ladder[slot]);
        let before = eng.stats.accepts.clone();
        match how {
            Exchange::Engine => eng.exchange(&ladder),
            Exchange::Scratch(rule) => exchange_with(&mut eng, &ladder, rule),
            Exchange::Off => {}
        }
        if i + 1 == burn {
            eng.stats = zeroed(&eng.stats);
        } else if i >= burn {
            for (s, e) in energies.iter_mut().enumerate() {
                e.push(eng.chains[eng.replica_in_slot[s]].energy() as u8);
            }
            if how == Exchange::Engine {
                let parity = 1 - eng.parity; // the parity this round used
                for s in (parity..R - 1).step_by(2) {
                    accepted[s].push(eng.stats.accepts[s] > before[s]);
                }
            }
        }
    }
    Run {
        energies,
        accepted,
        stats: (how == Exchange::Engine).then(|| eng.stats.clone()),
        elapsed: start.elapsed(),
    }
}

const SEED: u64 = 20_240_611;
const BURN: usize = 5_000;
const ROUNDS: usize = 200_000;

/// The main engine run, shared by the histogram and the acceptance tests.
fn main_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| simulate(SEED, Exchange::Engine, BURN, ROUNDS))
}

/// Per slot: the corrected statistic against the slot's own temperature, and the
/// smallest one against a neighbouring slot's temperature.
fn slot_chi2(run: &Run) -> Vec<(Chi2, f64)> {
    let u = potential();
    let ladder = geometric_ladder();
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    (0..R)
        .map(|s| {
            let own = chi2(&run.energies[s], &exact[s]);
            let neighbour = [s.wrapping_sub(1), s + 1]
                .into_iter()
                .filter(|&n| n < R)
                .map(|n| chi2(&run.energies[s], &exact[n]).corrected())
                .fold(f64::INFINITY, f64::min);
            (own, neighbour)
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// 1. Energy histograms in every slot
// ---------------------------------------------------------------------------------------

#[test]
fn every_slot_samples_its_boltzmann_distribution() {
    let run = main_run();
    let ladder = geometric_ladder();
    let u = potential();
    let p_cold = boltzmann(&u, ladder[0]);
    let left_cold: f64 = u[..LEFT]
        .iter()
        .map(|&e| (-f64::from(e) / ladder[0]).exp())
        .sum::<f64>()
        / u.iter()
            .map(|&e| (-f64::from(e) / ladder[0]).exp())
            .sum::<f64>();
    use std::fmt::Write;
    let mut out = String::new();
    writeln!(
        out,
        "main run: {} rounds in {:.2?}; cold slot p(E=0) = {:.3}, p(left well) = {left_cold:.3}",
        ROUNDS, run.elapsed, p_cold[0]
    )
    .unwrap();
    let st = run.stats.as_ref().unwrap();
    writeln!(
        out,
        "round trips {} (mean {:.1} rounds), up-flow f = {:.3?}",
        st.total_round_trips(),
        st.mean_round_trip_rounds(),
        st.up_fraction()
    )
    .unwrap();
    writeln!(
        out,
        "slot      T   dof      X^2      g  X^2/g  thresh  neighbour X^2/g   <E> exact     z"
    )
    .unwrap();
    let mut power = Vec::new();
    let mut failures = Vec::new();
    for (s, (c, nb)) in slot_chi2(run).into_iter().enumerate() {
        let th = threshold(c.dof);
        let p = boltzmann(&u, ladder[s]);
        let mean: f64 = p.iter().enumerate().map(|(e, q)| e as f64 * q).sum();
        let z = mean_energy_z(&run.energies[s], &p);
        writeln!(
            out,
            "{s:4} {:6.3} {:5} {:8.1} {:6.1} {:6.2} {:7.1} {:10.0}   {mean:9.3} {z:5.2}",
            ladder[s],
            c.dof,
            c.raw,
            c.g,
            c.corrected(),
            th,
            nb
        )
        .unwrap();
        if z.abs() > Z_MAX {
            failures.push(format!("slot {s}: mean energy off by z = {z:.2}"));
        }
        if c.corrected() > th {
            failures.push(format!("slot {s}: X^2/g = {:.1} > {th:.1}", c.corrected()));
        }
        // Power: the neighbouring temperature is rejected by a wide margin.
        power.push((s, nb, th));
    }
    print!("{out}");
    assert!(failures.is_empty(), "{failures:?}");
    for (s, nb, th) in power {
        assert!(
            nb > 5.0 * th,
            "slot {s}: neighbour X^2/g = {nb:.1} is not far above {th:.1}"
        );
    }
    // Bookkeeping that must hold for any run: the ends of f(T), and trips happened.
    let f = st.up_fraction();
    assert_eq!(f[0], 1.0);
    assert_eq!(f[R - 1], 0.0);
    assert!(st.total_round_trips() > 1000);
}

// ---------------------------------------------------------------------------------------
// 1b. Power: wrong rules and no exchanges fail; the scratch exchange equals the engine's
// ---------------------------------------------------------------------------------------

#[test]
fn wrong_exchange_rules_fail_the_histogram_test() {
    // The scratch exchange with the correct rule reproduces the engine exactly, so the
    // wrong-rule runs below differ from the engine in the rule alone.
    let u = potential();
    let ladder = geometric_ladder();
    let mk = || {
        let chains = (0..R).map(|k| Walker::new(5, k)).collect();
        Tempering::new(chains, ladder.clone(), stream(5, 0))
    };
    let (mut a, mut b) = (mk(), mk());
    for i in 0..3_000u64 {
        a.run_sweeps(i, 1, |s, _| ladder[s]);
        b.run_sweeps(i, 1, |s, _| ladder[s]);
        a.exchange(&ladder);
        exchange_with(&mut b, &ladder, Rule::Correct);
        assert_eq!(a.replica_in_slot, b.replica_in_slot, "round {i}");
    }
    assert!(a.stats.accepts.iter().sum::<u64>() > 1000);

    // Each variant: 40 000 recorded rounds, another seed. Failing = the chi-square
    // statistic above its threshold (ratio > 1) or |z| of the mean energy above Z_MAX in
    // some slot.
    let rounds = 40_000;
    let cases = [
        (
            "correct rule, scratch exchange",
            Exchange::Scratch(Rule::Correct),
        ),
        ("sign flipped", Exchange::Scratch(Rule::SignFlipped)),
        (
            "(T_i - T_j) for (1/T_i - 1/T_j)",
            Exchange::Scratch(Rule::TemperatureDifference),
        ),
        ("energies indexed by slot", Exchange::Scratch(Rule::BySlot)),
        ("exponent x 0.8", Exchange::Scratch(Rule::Scaled(0.8))),
        ("no exchanges", Exchange::Off),
    ];
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    for (name, how) in cases {
        let run = simulate(SEED + 1, how, 2_000, rounds);
        let ratios: Vec<f64> = slot_chi2(&run)
            .iter()
            .map(|(c, _)| c.corrected() / threshold(c.dof))
            .collect();
        let zs: Vec<f64> = (0..R)
            .map(|s| mean_energy_z(&run.energies[s], &exact[s]))
            .collect();
        println!(
            "{name:32} ({:.2?})\n    chi-square X^2/g / threshold per slot {ratios:.2?}\n    \
             mean-energy z per slot                {zs:.1?}",
            run.elapsed
        );
        let worst_ratio = ratios.iter().cloned().fold(0.0, f64::max);
        let worst_z = zs.iter().map(|z| z.abs()).fold(0.0, f64::max);
        match how {
            Exchange::Scratch(Rule::Correct) => {
                assert!(worst_ratio < 1.0 && worst_z < Z_MAX, "{name} failed");
            }
            // Subtle: too small a change for the (conservative) chi-square at this run
            // length, but the mean energies see it.
            Exchange::Scratch(Rule::Scaled(_)) => {
                assert!(
                    worst_z > Z_MAX,
                    "{name} passed the mean-energy test: {zs:.1?}"
                );
            }
            // Gross errors: far above both thresholds.
            _ => {
                assert!(
                    worst_ratio > 3.0,
                    "{name} passed the histogram test: {ratios:.2?}"
                );
                assert!(
                    worst_z > 3.0 * Z_MAX,
                    "{name} passed the mean-energy test: {zs:.1?}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2. Swap acceptance of every pair against the exact value
// ---------------------------------------------------------------------------------------

#[test]
fn swap_acceptance_matches_exact_distributions() {
    let run = main_run();
    let st = run.stats.as_ref().unwrap();
    let u = potential();
    let ladder = geometric_ladder();
    let exact: Vec<Vec<f64>> = ladder.iter().map(|&t| boltzmann(&u, t)).collect();
    let measured = st.acceptance();
    let mut out = String::from(
        "pair  measured     exact  |diff|  5*SE(batch)  SE/SE(binomial)  (T_i-T_j) rule on exact p\n",
    );
    let mut checks = Vec::new();
    for s in 0..R - 1 {
        let series: Vec<f64> = run.accepted[s]
            .iter()
            .map(|&a| f64::from(u8::from(a)))
            .collect();
        // The stats count exactly the recorded attempts: every other round.
        assert_eq!(st.attempts[s] as usize, series.len());
        assert_eq!(st.attempts[s] as usize, ROUNDS / 2);
        let mean = series.iter().sum::<f64>() / series.len() as f64;
        assert!((mean - measured[s]).abs() < 1e-12);

        let (pi, pj, ti, tj) = (&exact[s], &exact[s + 1], ladder[s], ladder[s + 1]);
        let a = expected_acceptance(pi, pj, ti, tj, Rule::Correct);
        // What the (T_i - T_j) rule would accept on the same distributions.
        let alt = expected_acceptance(pi, pj, ti, tj, Rule::TemperatureDifference);
        // Successive attempts are correlated (the same replicas meet again), so the
        // standard error is from batch means, not binomial.
        let se = batch_se(&series);
        let binomial = (a * (1.0 - a) / series.len() as f64).sqrt();
        let tol = 5.0 * se;
        let diff = (measured[s] - a).abs();
        out += &format!(
            "{s}-{}  {:8.4}  {a:8.4}  {diff:6.4}  {tol:11.4}  {:15.2}  {alt:.4}\n",
            s + 1,
            measured[s],
            se / binomial
        );
        checks.push((s, measured[s], a, alt, tol, diff));
    }
    print!("{out}");
    for (s, m, a, alt, tol, diff) in checks {
        assert!(
            tol < 0.025,
            "pair {s}: tolerance {tol} too loose to mean anything"
        );
        assert!(
            diff < tol,
            "pair {s}: measured {m} vs exact {a} (tol {tol})"
        );
        // The tolerance resolves a wrong rule's acceptance.
        assert!((alt - a).abs() > 3.0 * tol, "pair {s}");
    }
}
