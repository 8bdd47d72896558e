//! Hand-computed bookkeeping on a scripted three-slot case: the permutation and its
//! inverse, acceptance, round trips, up-flow, the sweeps' temperatures and one uniform
//! draw per attempted pair.

use rand::Rng;
use vesica::rng::stream;
use vesica::sampler::tempering::Heading;
use vesica::sampler::{Chain, Tempering};

/// A chain whose energy the test sets; it records the temperatures it is swept at.
struct Scripted {
    e: f64,
    seen: Vec<f64>,
}

impl Chain for Scripted {
    fn energy(&self) -> f64 {
        self.e
    }
    fn sweep(&mut self, t: f64) {
        self.seen.push(t);
    }
}

#[derive(Clone, Copy, Debug)]
enum Force {
    /// Equal energies: exponent 0, accepted.
    AcceptEqual,
    /// Colder slot's occupant higher in energy: exponent > 0, accepted.
    AcceptUphill,
    /// Colder slot's occupant 1e4 lower: exp(-5000) = 0, rejected whatever u is.
    RejectHuge,
    /// A NaN energy: rejected.
    RejectNan,
}

#[test]
fn scripted_round_trips_acceptance_and_flow() {
    use Force::*;
    use Heading::{Down, Up};
    let ladder = vec![1.0, 2.0, 4.0];
    let chains = (0..3)
        .map(|_| Scripted {
            e: 0.0,
            seen: Vec::new(),
        })
        .collect();
    let mut eng = Tempering::new(chains, ladder.clone(), stream(7, 0));

    // With three slots a round tries one pair: (0,1) in rounds 1, 3, ...; (1,2) in 2, 4, ...
    // Expected occupant of slots 0, 1, 2 after each round, worked out by hand.
    let script: [(Force, [usize; 3]); 12] = [
        (AcceptEqual, [1, 0, 2]), // 1: r1 reaches the cold end, heading up, trip from 1
        (AcceptUphill, [1, 2, 0]), // 2
        (AcceptEqual, [2, 1, 0]), // 3: r2 at the cold end, trip from 3
        (AcceptUphill, [2, 0, 1]), // 4: r1 at the hot end, heading down
        (AcceptEqual, [0, 2, 1]), // 5: r0 at the cold end, trip from 5
        (AcceptEqual, [0, 1, 2]), // 6: r2 at the hot end
        (AcceptUphill, [1, 0, 2]), // 7: r1 back cold: round trip 1 -> 7 (6 rounds)
        (RejectHuge, [1, 0, 2]),  // 8
        (AcceptUphill, [0, 1, 2]), // 9: r0 back cold without the hot end: no trip
        (AcceptEqual, [0, 2, 1]), // 10: r1 at the hot end
        (AcceptEqual, [2, 0, 1]), // 11: r2 back cold: round trip 3 -> 11 (8 rounds)
        (RejectNan, [2, 0, 1]),   // 12
    ];
    let mut sweep = 0u64;
    for (k, &(force, expect)) in script.iter().enumerate() {
        let round = k + 1;
        // Sweeps see their slot's temperature and the sweep numbers first..first+count.
        eng.chains.iter_mut().for_each(|c| c.seen.clear());
        eng.run_sweeps(sweep, 2, |slot, n| (1000 * slot as u64 + n) as f64);
        for (r, c) in eng.chains.iter().enumerate() {
            let s = eng.slot_of_replica[r] as u64;
            assert_eq!(
                c.seen,
                vec![(1000 * s + sweep) as f64, (1000 * s + sweep + 1) as f64]
            );
        }
        sweep += 2;

        let s = eng.parity;
        assert_eq!(s, k % 2);
        let (cold, hot) = (eng.replica_in_slot[s], eng.replica_in_slot[s + 1]);
        eng.chains.iter_mut().for_each(|c| c.e = 0.0);
        match force {
            AcceptEqual => {}
            AcceptUphill => eng.chains[cold].e = 5.0,
            RejectHuge => eng.chains[hot].e = 1e4,
            RejectNan => eng.chains[cold].e = f64::NAN,
        }
        eng.exchange(&ladder);
        assert_eq!(eng.replica_in_slot, expect, "round {round} ({force:?})");
        for (slot, &rep) in eng.replica_in_slot.iter().enumerate() {
            assert_eq!(
                eng.slot_of_replica[rep], slot,
                "inverse permutation, round {round}"
            );
        }
        let trips: [u64; 3] = match round {
            1..=6 => [0, 0, 0],
            7..=10 => [0, 1, 0],
            _ => [0, 1, 1],
        };
        assert_eq!(
            eng.stats.round_trips, trips,
            "round trips after round {round}"
        );
        assert_eq!(eng.stats.rounds, round as u64);
    }

    let st = &eng.stats;
    assert_eq!(st.attempts, [6, 6]);
    assert_eq!(st.accepts, [6, 4]);
    assert_eq!(st.acceptance(), [1.0, 4.0 / 6.0]);
    assert_eq!(st.total_round_trips(), 2);
    assert_eq!(st.trip_rounds, 6 + 8);
    assert_eq!(st.mean_round_trip_rounds(), 7.0);
    // Per slot, per round: who was heading up (U), down (D) or unlabelled (-):
    //   round  1  2  3  4  5  6  7  8  9 10 11 12
    //   slot0  U  U  U  U  U  U  U  U  U  U  U  U
    //   slot1  -  -  U  -  U  D  U  U  U  D  U  U
    //   slot2  -  -  -  D  D  D  D  D  D  D  D  D
    assert_eq!(st.up_visits, [12, 7, 0]);
    assert_eq!(st.labelled_visits, [12, 9, 9]);
    assert_eq!(st.up_fraction(), [1.0, 7.0 / 9.0, 0.0]);
    assert_eq!(st.heading, [Up, Down, Up]);
    assert_eq!(st.trip_start, [Some(5), Some(7), Some(11)]);

    // One uniform draw per attempted pair, whatever the outcome.
    let mut reference = stream(7, 0);
    for _ in 0..12 {
        let _: f64 = reference.random();
    }
    assert_eq!(eng.rng, reference);

    // Before any exchange: acceptance undefined, no trips.
    let fresh = Tempering::new(
        (0..3)
            .map(|_| Scripted {
                e: 0.0,
                seen: Vec::new(),
            })
            .collect(),
        ladder,
        stream(7, 0),
    );
    assert!(fresh.stats.acceptance().iter().all(|a| a.is_nan()));
    assert!(fresh.stats.mean_round_trip_rounds().is_nan());
}
