//! The same exchange history, permutations, energies and statistics on 1 and 3 rayon
//! threads, with uneven sweep counts and a sweep-dependent schedule.

use super::*;
use vesica::sampler::{ExchangeStats, Tempering};

#[derive(Debug, PartialEq)]
struct History {
    perms: Vec<Vec<usize>>,
    energies: Vec<Vec<f64>>,
    positions: Vec<usize>,
    stats: ExchangeStats,
    rng_next: u64,
}

fn history(threads: usize) -> History {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let ladder = geometric_ladder();
        let chains = (0..R).map(|k| Walker::new(99, k)).collect();
        let mut eng = Tempering::new(chains, ladder.clone(), stream(99, 0));
        let (mut perms, mut energies) = (Vec::new(), Vec::new());
        let mut done = 0u64;
        for round in 0..2_000u64 {
            // Uneven sweep counts and a sweep-dependent schedule.
            let count = 1 + round % 3;
            let lad = &ladder;
            eng.run_sweeps(done, count, |slot, sweep| {
                lad[slot] * (1.0 + 0.1 * (sweep % 5) as f64)
            });
            done += count;
            eng.exchange(&ladder);
            perms.push(eng.replica_in_slot.clone());
            energies.push(eng.chains.iter().map(|c| c.energy()).collect());
        }
        History {
            perms,
            energies,
            positions: eng.chains.iter().map(|c| c.x).collect(),
            stats: eng.stats.clone(),
            rng_next: eng.rng.random(),
        }
    })
}

#[test]
fn same_history_on_one_and_three_threads() {
    let one = history(1);
    let three = history(3);
    assert!(
        one.stats.accepts.iter().sum::<u64>() > 1000,
        "exchanges happened"
    );
    assert!(one.perms.windows(2).filter(|w| w[0] != w[1]).count() > 500);
    for (i, (a, b)) in one.perms.iter().zip(&three.perms).enumerate() {
        assert_eq!(a, b, "permutation differs at round {i}");
    }
    assert_eq!(one, three);
}
