//! Replica exchange over a temperature ladder.
//!
//! Chains (replicas) sweep in parallel on the rayon pool, each with its own RNG, so the
//! result does not depend on the thread count. Exchanges alternate even and odd
//! neighbouring pairs (non-reversible), use their own RNG stream, and swap temperature
//! labels (the slot permutation), never coordinates.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Chain;

/// Where a replica last came from, for round trips and the up-flow f(T).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Heading {
    /// Not yet at either end of the ladder.
    Unknown,
    /// Last end visited was the coldest slot.
    Up,
    /// Last end visited was the hottest slot.
    Down,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExchangeStats {
    /// Per neighbouring pair (slot s, s+1).
    pub attempts: Vec<u64>,
    pub accepts: Vec<u64>,
    /// Per replica: completed cold -> hot -> cold trips.
    pub round_trips: Vec<u64>,
    /// Per slot: exchange rounds at which the occupant was heading up / had a heading.
    pub up_visits: Vec<u64>,
    pub labelled_visits: Vec<u64>,
    /// Per replica: heading and the exchange round at which its current trip began.
    pub heading: Vec<Heading>,
    pub trip_start: Vec<Option<u64>>,
    /// Sum of completed round-trip lengths, in exchange rounds.
    pub trip_rounds: u64,
    pub rounds: u64,
    /// Ladder adaptations done (the gain decays with it).
    #[serde(default)]
    pub adaptations: u64,
    /// Attempts and accepts per pair since the last ladder adaptation.
    #[serde(default)]
    pub window_attempts: Vec<u64>,
    #[serde(default)]
    pub window_accepts: Vec<u64>,
}

impl ExchangeStats {
    pub fn new(r: usize) -> ExchangeStats {
        ExchangeStats {
            attempts: vec![0; r.saturating_sub(1)],
            accepts: vec![0; r.saturating_sub(1)],
            round_trips: vec![0; r],
            up_visits: vec![0; r],
            labelled_visits: vec![0; r],
            heading: vec![Heading::Unknown; r],
            trip_start: vec![None; r],
            trip_rounds: 0,
            rounds: 0,
            adaptations: 0,
            window_attempts: vec![0; r.saturating_sub(1)],
            window_accepts: vec![0; r.saturating_sub(1)],
        }
    }

    pub fn acceptance(&self) -> Vec<f64> {
        self.attempts
            .iter()
            .zip(&self.accepts)
            .map(|(&a, &k)| {
                if a == 0 {
                    f64::NAN
                } else {
                    k as f64 / a as f64
                }
            })
            .collect()
    }

    /// f(T): fraction of labelled visits to each slot made by upward-heading replicas.
    pub fn up_fraction(&self) -> Vec<f64> {
        self.up_visits
            .iter()
            .zip(&self.labelled_visits)
            .map(|(&u, &l)| {
                if l == 0 {
                    f64::NAN
                } else {
                    u as f64 / l as f64
                }
            })
            .collect()
    }

    pub fn total_round_trips(&self) -> u64 {
        self.round_trips.iter().sum()
    }

    /// Mean round-trip time in exchange rounds (NaN before the first trip).
    pub fn mean_round_trip_rounds(&self) -> f64 {
        let n = self.total_round_trips();
        if n == 0 {
            f64::NAN
        } else {
            self.trip_rounds as f64 / n as f64
        }
    }
}

/// The engine's own state, for checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngineState {
    pub ladder: Vec<f64>,
    pub replica_in_slot: Vec<usize>,
    pub slot_of_replica: Vec<usize>,
    pub rng: ChaCha8Rng,
    pub parity: usize,
    pub stats: ExchangeStats,
}

pub struct Tempering<C: Chain> {
    /// Indexed by replica.
    pub chains: Vec<C>,
    /// Base temperature of each slot, ascending (slot 0 coldest).
    pub ladder: Vec<f64>,
    /// slot -> replica and replica -> slot.
    pub replica_in_slot: Vec<usize>,
    pub slot_of_replica: Vec<usize>,
    pub rng: ChaCha8Rng,
    /// 0: next round tries pairs (0,1), (2,3), ...; 1: pairs (1,2), (3,4), ...
    pub parity: usize,
    pub stats: ExchangeStats,
}

impl<C: Chain> Tempering<C> {
    pub fn new(chains: Vec<C>, ladder: Vec<f64>, rng: ChaCha8Rng) -> Self {
        let r = chains.len();
        assert_eq!(r, ladder.len(), "one chain per temperature slot");
        Tempering {
            chains,
            ladder,
            replica_in_slot: (0..r).collect(),
            slot_of_replica: (0..r).collect(),
            rng,
            parity: 0,
            stats: ExchangeStats::new(r),
        }
    }

    pub fn state(&self) -> EngineState {
        EngineState {
            ladder: self.ladder.clone(),
            replica_in_slot: self.replica_in_slot.clone(),
            slot_of_replica: self.slot_of_replica.clone(),
            rng: self.rng.clone(),
            parity: self.parity,
            stats: self.stats.clone(),
        }
    }

    pub fn from_state(chains: Vec<C>, st: EngineState) -> Self {
        assert_eq!(chains.len(), st.ladder.len());
        Tempering {
            chains,
            ladder: st.ladder,
            replica_in_slot: st.replica_in_slot,
            slot_of_replica: st.slot_of_replica,
            rng: st.rng,
            parity: st.parity,
            stats: st.stats,
        }
    }

    pub fn slots(&self) -> usize {
        self.ladder.len()
    }

    /// Runs sweeps first..first+count on every replica, in parallel; `temperature(slot,
    /// sweep)` gives each slot's temperature at each sweep.
    pub fn run_sweeps<F>(&mut self, first: u64, count: u64, temperature: F)
    where
        F: Fn(usize, u64) -> f64 + Sync,
    {
        let slot_of = &self.slot_of_replica;
        self.chains
            .par_iter_mut()
            .enumerate()
            .for_each(|(r, chain)| {
                let slot = slot_of[r];
                for n in first..first + count {
                    chain.sweep(temperature(slot, n));
                }
            });
    }

    /// One exchange round at the given slot temperatures: every other neighbouring pair,
    /// alternating the parity each round.
    pub fn exchange(&mut self, temperatures: &[f64]) {
        let beta = |t: f64| 1.0 / t;
        self.exchange_by(|chains, s, a, b| {
            (beta(temperatures[s]) - beta(temperatures[s + 1]))
                * (chains[a].energy() - chains[b].energy())
        });
    }

    /// One exchange round with the log acceptance ratio of each pair given by
    /// `log_ratio(chains, s, a, b)` for replica a in slot s and replica b in slot s + 1
    /// (a Hamiltonian ladder evaluates each configuration under its neighbour's
    /// parameters). Accepted with probability min(1, exp(log_ratio)); NaN never.
    pub fn exchange_by<F>(&mut self, mut log_ratio: F)
    where
        F: FnMut(&[C], usize, usize, usize) -> f64,
    {
        let r = self.slots();
        let mut s = self.parity;
        while s + 1 < r {
            let (a, b) = (self.replica_in_slot[s], self.replica_in_slot[s + 1]);
            let arg = log_ratio(&self.chains, s, a, b);
            // Always draw, so the stream position does not depend on the energies.
            let u: f64 = self.rng.random();
            self.stats.attempts[s] += 1;
            self.stats.window_attempts[s] += 1;
            let accept = if arg >= 0.0 {
                true
            } else if arg.is_nan() {
                false
            } else {
                u < arg.exp()
            };
            if accept {
                self.stats.accepts[s] += 1;
                self.stats.window_accepts[s] += 1;
                self.replica_in_slot.swap(s, s + 1);
                self.slot_of_replica[a] = s + 1;
                self.slot_of_replica[b] = s;
            }
            s += 2;
        }
        self.parity = 1 - self.parity;
        self.track_flow();
    }

    /// Burn-in only: moves the interior temperatures (the ends stay) so that the pair
    /// acceptances even out (after Vousden, Farr & Mandel 2016): each log-temperature
    /// gap grows where its acceptance is above the mean and shrinks where it is below.
    /// Acts once every pair has `ADAPT_WINDOW` attempts since the last adaptation, with a
    /// gain that decays as 1/(1 + k/10) over adaptations k, so the ladder settles.
    pub fn adapt_ladder(&mut self) {
        const ADAPT_WINDOW: u64 = 100;
        const GAIN: f64 = 3.0;
        let r = self.slots();
        let st = &mut self.stats;
        if r < 3 || st.window_attempts.iter().any(|&a| a < ADAPT_WINDOW) {
            return;
        }
        let acc: Vec<f64> = st
            .window_accepts
            .iter()
            .zip(&st.window_attempts)
            .map(|(&k, &a)| k as f64 / a as f64)
            .collect();
        let mean = acc.iter().sum::<f64>() / acc.len() as f64;
        let gain = GAIN / (1.0 + st.adaptations as f64 / 10.0);
        st.adaptations += 1;
        let (lo, hi) = (self.ladder[0], self.ladder[r - 1]);
        let mut gaps: Vec<f64> = (0..r - 1)
            .map(|i| (self.ladder[i + 1] / self.ladder[i]).ln() * (gain * (acc[i] - mean)).exp())
            .collect();
        let scale = (hi / lo).ln() / gaps.iter().sum::<f64>();
        gaps.iter_mut().for_each(|g| *g *= scale);
        let mut log_t = lo.ln();
        for i in 1..r - 1 {
            log_t += gaps[i - 1];
            self.ladder[i] = log_t.exp();
        }
        st.window_attempts.iter_mut().for_each(|a| *a = 0);
        st.window_accepts.iter_mut().for_each(|a| *a = 0);
    }

    /// Forgets the exchange statistics (at the end of a burn-in).
    pub fn reset_stats(&mut self) {
        self.stats = ExchangeStats::new(self.slots());
    }

    fn track_flow(&mut self) {
        let r = self.slots();
        let st = &mut self.stats;
        st.rounds += 1;
        let round = st.rounds;
        for (slot, &rep) in self.replica_in_slot.iter().enumerate() {
            if slot == 0 {
                if st.heading[rep] == Heading::Down {
                    if let Some(start) = st.trip_start[rep] {
                        st.round_trips[rep] += 1;
                        st.trip_rounds += round - start;
                    }
                }
                if st.heading[rep] != Heading::Up {
                    st.trip_start[rep] = Some(round);
                }
                st.heading[rep] = Heading::Up;
            } else if slot == r - 1 && st.heading[rep] != Heading::Unknown {
                st.heading[rep] = Heading::Down;
            }
            match st.heading[rep] {
                Heading::Up => {
                    st.up_visits[slot] += 1;
                    st.labelled_visits[slot] += 1;
                }
                Heading::Down => st.labelled_visits[slot] += 1,
                Heading::Unknown => {}
            }
        }
    }
}
