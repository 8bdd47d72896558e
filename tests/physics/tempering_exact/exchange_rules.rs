//! Exchange rules for the power checks: a re-implementation of the exchange round with a
//! replaceable rule (the right one and deliberately wrong ones), and the acceptance a
//! rule gives on exact distributions.

use rand::Rng;
use vesica::sampler::{Chain, Tempering};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Rule {
    /// (1/T_i - 1/T_j)(E_i - E_j): the right one.
    Correct,
    /// The sign flipped.
    SignFlipped,
    /// (T_i - T_j)(E_i - E_j).
    TemperatureDifference,
    /// The right exponent times a factor (a subtle error).
    Scaled(f64),
    /// The right exponent, but with the energies of chains[s], chains[s+1] (indexed by
    /// slot instead of by replica: an indexing bug).
    BySlot,
}

impl Rule {
    pub(super) fn arg(self, ti: f64, tj: f64, ei: f64, ej: f64) -> f64 {
        match self {
            Rule::Correct | Rule::BySlot => (1.0 / ti - 1.0 / tj) * (ei - ej),
            Rule::SignFlipped => -(1.0 / ti - 1.0 / tj) * (ei - ej),
            Rule::TemperatureDifference => (ti - tj) * (ei - ej),
            Rule::Scaled(f) => f * (1.0 / ti - 1.0 / tj) * (ei - ej),
        }
    }
}

/// Same pairs, parity, RNG use and permutation update as `Tempering::exchange`, but with
/// `rule` deciding; no statistics. Driven through the engine's public fields.
pub(super) fn exchange_with<C: Chain>(eng: &mut Tempering<C>, temps: &[f64], rule: Rule) {
    let r = eng.slots();
    let mut s = eng.parity;
    while s + 1 < r {
        let (a, b) = (eng.replica_in_slot[s], eng.replica_in_slot[s + 1]);
        let (ea, eb) = match rule {
            Rule::BySlot => (eng.chains[s].energy(), eng.chains[s + 1].energy()),
            _ => (eng.chains[a].energy(), eng.chains[b].energy()),
        };
        let arg = rule.arg(temps[s], temps[s + 1], ea, eb);
        let u: f64 = eng.rng.random();
        if arg >= 0.0 || u < arg.exp() {
            eng.replica_in_slot.swap(s, s + 1);
            eng.slot_of_replica[a] = s + 1;
            eng.slot_of_replica[b] = s;
        }
        s += 2;
    }
    eng.parity = 1 - eng.parity;
}

/// Expected acceptance of a swap between a replica drawn from p_i (slot at t_i) and one
/// drawn independently from p_j (slot at t_j), accepted with min(1, exp(rule.arg(..))).
pub(super) fn expected_acceptance(p_i: &[f64], p_j: &[f64], t_i: f64, t_j: f64, rule: Rule) -> f64 {
    let mut a = 0.0;
    for (ei, &pi) in p_i.iter().enumerate() {
        for (ej, &pj) in p_j.iter().enumerate() {
            let x = rule.arg(t_i, t_j, ei as f64, ej as f64);
            a += pi * pj * x.exp().min(1.0);
        }
    }
    a
}
