//! The sweep's progress on stderr: one line per finished point, each starting with a
//! UTC timestamp and ending with the overall progress (points done / total, elapsed,
//! ETA); on a terminal the lines scroll above a progress bar. Nothing with
//! `Progress::Quiet`.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use indicatif::{ProgressBar, ProgressStyle};

use crate::driver::Progress;

/// `2026-12-15T03:10:07Z`: a time as UTC, to the second (ISO 8601).
pub fn utc_timestamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    crate::os::lock::utc_string(secs as i64)
}

/// The time left when `done` of `total` points took `elapsed` seconds: the remaining
/// points at the rate so far (None before the first point).
pub fn eta_seconds(elapsed: f64, done: usize, total: usize) -> Option<f64> {
    (done > 0).then(|| elapsed / done as f64 * total.saturating_sub(done) as f64)
}

/// `8.2 s`, `3 min 05 s`, `2 h 07 min`.
pub fn duration_text(s: f64) -> String {
    if !s.is_finite() || s < 0.0 {
        return "?".into();
    }
    if s < 60.0 {
        return format!("{s:.1} s");
    }
    let whole = s.round() as u64;
    if whole < 3600 {
        format!("{} min {:02} s", whole / 60, whole % 60)
    } else {
        format!("{} h {:02} min", whole / 3600, whole / 60 % 60)
    }
}

/// `4/9 points, elapsed 36.2 s, ETA 45.1 s`.
pub fn progress_text(elapsed: f64, done: usize, total: usize) -> String {
    let eta = eta_seconds(elapsed, done, total).map_or("?".into(), duration_text);
    format!(
        "{done}/{total} points, elapsed {}, ETA {eta}",
        duration_text(elapsed)
    )
}

/// The reporter shared by the worker threads.
pub(super) struct SweepProgress {
    bar: Option<ProgressBar>,
    log: bool,
    total: usize,
    started: Instant,
    done: Mutex<usize>,
}

impl SweepProgress {
    /// For `total` points to run (or resume) in this call.
    pub fn new(mode: Progress, total: usize) -> SweepProgress {
        let quiet = mode == Progress::Quiet;
        let bar = (!quiet && total > 0 && std::io::stderr().is_terminal()).then(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} {bar:30} {pos}/{len} points  ETA {eta}",
                )
                .expect("template"),
            );
            b
        });
        SweepProgress {
            bar,
            log: !quiet,
            total,
            started: Instant::now(),
            done: Mutex::new(0),
        }
    }

    /// A timestamped line (above the bar on a terminal).
    pub fn line(&self, msg: &str) {
        if !self.log {
            return;
        }
        let text = format!("{} vesica sweep: {msg}", utc_timestamp(SystemTime::now()));
        match &self.bar {
            Some(b) => b.println(text),
            None => eprintln!("{text}"),
        }
    }

    /// A point finished (`what`: "complete in 9.1 s", "FAILED: ..."): one line with
    /// the overall progress.
    pub fn point_done(&self, index: usize, label: &str, what: &str) {
        let done = {
            let mut d = self.done.lock().unwrap_or_else(|e| e.into_inner());
            *d += 1;
            *d
        };
        if let Some(b) = &self.bar {
            b.set_position(done as u64);
        }
        let el = self.started.elapsed().as_secs_f64();
        self.line(&format!(
            "point {index} ({label}) {what} [{}]",
            progress_text(el, done, self.total)
        ));
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        let at = |s: u64| utc_timestamp(UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 (a leap day of a century leap year), 12:34:56.
        assert_eq!(at(951_827_696), "2000-02-29T12:34:56Z");
        assert_eq!(at(951_868_800), "2000-03-01T00:00:00Z");
        // 2026-12-15T03:10:07Z and the last second of 2100 (not a leap year).
        assert_eq!(at(1_797_304_207), "2026-12-15T03:10:07Z");
        assert_eq!(at(4_133_980_799), "2100-12-31T23:59:59Z");
    }

    #[test]
    fn eta_is_the_rate_so_far() {
        assert_eq!(eta_seconds(10.0, 0, 9), None);
        assert_eq!(eta_seconds(12.0, 3, 9), Some(24.0));
        assert_eq!(eta_seconds(12.0, 9, 9), Some(0.0));
        assert_eq!(
            progress_text(36.2, 4, 9),
            "4/9 points, elapsed 36.2 s, ETA 45.2 s"
        );
        assert_eq!(progress_text(5.0, 0, 2), "0/2 points, elapsed 5.0 s, ETA ?");
        assert_eq!(duration_text(185.0), "3 min 05 s");
        assert_eq!(duration_text(7620.0), "2 h 07 min");
        assert_eq!(duration_text(f64::INFINITY), "?");
    }
}
