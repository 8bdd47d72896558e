//! Periodic events of a run (samples, frames, checkpoints, exchanges), each every n
//! sweeps: the block loop runs up to the next sweep at which any of them is due.

/// Something due every `n` sweeps (n >= 1), or never.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Every(Option<u64>);

impl Every {
    pub fn sweeps(n: u64) -> Every {
        assert!(n >= 1, "a period is at least one sweep");
        Every(Some(n))
    }

    pub fn never() -> Every {
        Every(None)
    }

    /// Due after sweep `done` (sweeps counted from 1).
    pub fn due(&self, done: u64) -> bool {
        self.0.is_some_and(|n| done.is_multiple_of(n))
    }

    /// The first sweep after `done` at which it is due.
    pub fn next_after(&self, done: u64) -> Option<u64> {
        self.0.map(|n| (done / n + 1) * n)
    }
}

/// The periods of one run.
#[derive(Debug, Clone, Copy)]
pub struct Triggers {
    pub sample: Every,
    pub frame: Every,
    pub checkpoint: Every,
    pub exchange: Every,
    /// The end of a stage of `[sampler.step_adapt]`.
    pub step_stage: Every,
}

impl Triggers {
    /// The periods `spec` asks for: exchanges for tempering only, step stages with
    /// `[sampler.step_adapt]` only.
    pub fn of(spec: &crate::spec::RunSpec) -> Triggers {
        let rec = &spec.recording;
        Triggers {
            sample: Every::sweeps(rec.sample_every),
            frame: Every::sweeps(rec.frame_every),
            checkpoint: Every::sweeps(rec.checkpoint_every),
            exchange: if spec.tempering() {
                Every::sweeps(spec.exchange_every)
            } else {
                Every::never()
            },
            step_stage: match &spec.step_adapt {
                Some(a) => Every::sweeps(a.every),
                None => Every::never(),
            },
        }
    }

    /// The end of the block that starts after sweep `done`: the next sweep at which any
    /// event is due, or the end of the run.
    pub fn block_end(&self, done: u64, sweeps: u64) -> u64 {
        [
            self.sample,
            self.frame,
            self.checkpoint,
            self.exchange,
            self.step_stage,
        ]
        .iter()
        .filter_map(|e| e.next_after(done))
        .fold(sweeps, u64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_end_at_the_first_due_event() {
        let t = Triggers {
            sample: Every::sweeps(100),
            frame: Every::sweeps(1000),
            checkpoint: Every::sweeps(250),
            exchange: Every::never(),
            step_stage: Every::never(),
        };
        let mut ends = vec![];
        let mut done = 0;
        while done < 1100 {
            done = t.block_end(done, 1100);
            ends.push(done);
        }
        assert_eq!(
            ends,
            [100, 200, 250, 300, 400, 500, 600, 700, 750, 800, 900, 1000, 1100]
        );
        assert!(t.checkpoint.due(750) && !t.checkpoint.due(700));
        assert!(!Every::never().due(0) && Every::never().next_after(5).is_none());
    }
}
