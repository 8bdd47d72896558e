//! The temperature plan of a run: each slot's temperature as a function of sweep.
//! Annealing: one slot whose temperature is the schedule itself; tempering: a ladder of
//! base temperatures, optionally scaled by a schedule (tempering while annealing).

use super::schedule::Schedule;

#[derive(Debug, Clone)]
pub struct TemperaturePlan {
    ladder: Vec<f64>,
    schedule: Option<Schedule>,
    /// Annealing: the schedule gives T itself; tempering: it scales the ladder.
    absolute: bool,
}

impl TemperaturePlan {
    /// `replicas` independent slots whose temperature follows the schedule.
    pub fn annealing(schedule: Schedule, replicas: usize) -> TemperaturePlan {
        TemperaturePlan {
            ladder: vec![1.0; replicas],
            schedule: Some(schedule),
            absolute: true,
        }
    }

    /// A ladder of base temperatures, slot 0 the coldest, scaled at sweep n by
    /// T(n) / t_start when a schedule is given.
    pub fn ladder(ladder: Vec<f64>, schedule: Option<Schedule>) -> TemperaturePlan {
        TemperaturePlan {
            ladder,
            schedule,
            absolute: false,
        }
    }

    pub fn slots(&self) -> usize {
        self.ladder.len()
    }

    /// The starting ladder (the engine owns the current one: an adaptive ladder moves).
    pub fn initial_ladder(&self) -> &[f64] {
        &self.ladder
    }

    /// What multiplies the ladder at a sweep: annealing, T(n) itself (ladder = [1]);
    /// tempering with a schedule, T(n) / t_start; otherwise 1.
    #[inline]
    pub fn factor(&self, sweep: u64) -> f64 {
        match (&self.schedule, self.absolute) {
            (Some(s), true) => s.at(sweep),
            (Some(s), false) if s.t_start > 0.0 => s.at(sweep) / s.t_start,
            _ => 1.0,
        }
    }

    /// The slot temperatures of a ladder at a sweep.
    pub fn slot_temperatures(&self, ladder: &[f64], sweep: u64) -> Vec<f64> {
        let f = self.factor(sweep);
        ladder.iter().map(|t| t * f).collect()
    }
}
