//! The same population run on 1 and 3 rayon threads, continued bit for bit from its
//! state through JSON, and `run_schedule` stepping once per block whatever the chunking.

use rand_chacha::ChaCha8Rng;

use super::*;
use crate::tempering_exact::{T_COLD, T_HOT};
use vesica::rng::stream;
use vesica::sampler::schedule::ScheduleKind;
use vesica::sampler::{Population, PopulationState, Schedule, StepRecord};

#[derive(Debug, PartialEq)]
struct Trace {
    history: Vec<StepRecord>,
    positions: Vec<usize>,
    ancestors: Vec<usize>,
    log_weights: Vec<f64>,
    rngs: Vec<ChaCha8Rng>,
    state: PopulationState,
}

fn trace(pop: &Population<Walker>) -> Trace {
    Trace {
        history: pop.history().to_vec(),
        positions: pop.chains.iter().map(|c| c.x).collect(),
        ancestors: pop.ancestors().to_vec(),
        log_weights: pop.log_weights().to_vec(),
        rngs: pop.chains.iter().map(|c| c.rng.clone()).collect(),
        state: pop.state(),
    }
}

const SMALL_R: usize = 60;

fn small_population(seed: u64, how: Resampling, ess_fraction: f64) -> Population<Walker> {
    let chains = (0..SMALL_R).map(|k| Walker::new(seed, k)).collect();
    Population::new(chains, stream(seed, 0), opts(ess_fraction, how), seed)
}

/// Steps first..last of a 60-step anneal from T_HOT to T_COLD, 2 sweeps each.
fn advance(pop: &mut Population<Walker>, first: usize, last: usize) {
    let t = |k: usize| T_HOT * (T_COLD / T_HOT).powf(k as f64 / 60.0);
    for k in first..last {
        if k == 0 {
            pop.run_sweeps(50, t(0));
        } else {
            pop.step(t(k - 1), t(k));
            pop.run_sweeps(2, t(k));
        }
    }
}

#[test]
fn same_run_on_one_and_three_threads() {
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                // Resampling at every step: the most clones.
                let mut pop = small_population(42, how, 1.0);
                advance(&mut pop, 0, 61);
                trace(&pop)
            })
        };
        let one = run(1);
        let three = run(3);
        let resamplings = one.history.iter().filter(|r| r.resampled).count();
        println!(
            "{how:?}: {resamplings} resamplings, {} clones, {} families",
            one.state.clones,
            one.history.last().unwrap().families
        );
        assert!(resamplings >= 5, "{how:?}: only {resamplings} resamplings");
        assert!(one.state.clones > 50);
        assert_eq!(one, three, "{how:?}");
    }
}

#[test]
fn resumed_from_state_equals_uninterrupted() {
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let mut whole = small_population(9, how, 0.97);
        advance(&mut whole, 0, 61);

        let mut first = small_population(9, how, 0.97);
        advance(&mut first, 0, 30);
        assert!(first.history().iter().any(|r| r.resampled));
        // Checkpointed with weights carried since the last resampling and clones made.
        assert!(first.log_weights().iter().any(|&l| l != 0.0));
        assert!(first.clones() > 0);
        // The engine state through JSON, as a checkpoint stores it; the chains as they
        // were (a checkpoint saves them separately).
        let json = serde_json::to_string(&first.state()).unwrap();
        let st: PopulationState = serde_json::from_str(&json).unwrap();
        assert_eq!(st, first.state());
        let mut resumed = Population::from_state(first.chains.clone(), st);
        drop(first);
        advance(&mut resumed, 30, 61);
        assert_eq!(trace(&resumed), trace(&whole), "{how:?}");
    }
}

#[test]
fn run_schedule_steps_per_block_and_does_not_depend_on_chunking() {
    let sched = Schedule {
        kind: ScheduleKind::Linear,
        t_start: T_HOT,
        t_end: T_COLD,
        exponent: 1.0,
        sweeps: 595,
    };
    let every = 10;
    // At once.
    let mut whole = small_population(5, Resampling::Nearest, 0.9);
    whole.run_schedule(0, sched.sweeps, every, |n| sched.at(n));
    // 60 blocks (the last one short), one step before each but the first, each to the
    // temperature of its block's last sweep: the run ends exactly at t_end.
    let h = whole.history();
    assert_eq!(h.len(), 59);
    for (b, rec) in h.iter().enumerate() {
        assert_eq!(
            rec.t,
            sched.at((b as u64 + 2) * every - 1),
            "block {}",
            b + 1
        );
        assert_eq!(rec.sweep, (b as u64 + 1) * every);
        assert!(rec.reweighted);
    }
    assert_eq!(h.last().unwrap().t, T_COLD);
    assert_eq!(whole.temperature(), Some(T_COLD));
    assert!(h.iter().any(|r| r.resampled));
    // In uneven chunks, through a checkpoint mid-block.
    let mut part = small_population(5, Resampling::Nearest, 0.9);
    part.run_schedule(0, 137, every, |n| sched.at(n));
    let st: PopulationState =
        serde_json::from_str(&serde_json::to_string(&part.state()).unwrap()).unwrap();
    let mut part = Population::from_state(part.chains.clone(), st);
    part.run_schedule(137, 3, every, |n| sched.at(n));
    // Records taken out (to a file) on the way leave the run unchanged.
    let mut taken = part.take_history();
    assert!(part.history().is_empty() && part.state().history.is_empty());
    part.run_schedule(140, sched.sweeps - 140, every, |n| sched.at(n));
    taken.extend(part.take_history());
    assert_eq!(taken, whole.history());
    let mut whole_trace = trace(&whole);
    whole_trace.history.clear();
    whole_trace.state.history.clear();
    assert_eq!(trace(&part), whole_trace);
}
