//! Progress of long stages. On a terminal: an `indicatif` bar. Otherwise (a log file, the
//! benchmark's child processes, CI), where the bar draws nothing: a line on stderr at most every
//! [`LOG_INTERVAL`] with the stage, done/total, rate and ETA, and one when the stage finishes.
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Least time between two progress lines when stderr is not a terminal.
pub const LOG_INTERVAL: Duration = Duration::from_secs(10);

/// A progress bar that also reports to logs.
pub struct Progress {
    bar: indicatif::ProgressBar,
    stage: String,
    unit: &'static str,
    start: Instant,
    /// When the last line was printed, and the bar's message (shown at the end of the line).
    log: Mutex<(Instant, String)>,
}

impl Progress {
    /// A progress of `total` `unit`s (`"steps"`, `"scenes"`, …) of the stage named `stage`; on a
    /// terminal the bar is drawn with the `indicatif` template `template`.
    pub fn new(stage: &str, total: u64, unit: &'static str, template: &str) -> Progress {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let now = Instant::now();
        Progress { bar, stage: stage.to_string(), unit, start: now, log: Mutex::new((now, String::new())) }
    }

    /// Moves to `done` units.
    pub fn set_position(&self, done: u64) {
        self.bar.set_position(done);
        self.log_if_due(false);
    }

    /// Adds `n` units.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
        self.log_if_due(false);
    }

    /// Sets the text shown after the bar (and at the end of the log lines).
    pub fn set_message(&self, message: String) {
        if let Ok(mut log) = self.log.lock() {
            log.1.clone_from(&message);
        }
        self.bar.set_message(message);
    }

    /// Prints a line on stderr above the bar (or on its own in a log).
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() { eprintln!("{line}") } else { self.bar.println(line) }
    }

    /// Runs `f` (which prints) with the bar cleared.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        self.bar.suspend(f)
    }

    /// Ends the stage: the bar stays drawn; a log gets a last line.
    pub fn finish(&self) {
        self.bar.finish();
        self.log_if_due(true);
    }

    fn log_if_due(&self, last: bool) {
        if !self.bar.is_hidden() {
            return;
        }
        let Ok(mut log) = self.log.lock() else { return };
        let now = Instant::now();
        if !last && now.duration_since(log.0) < LOG_INTERVAL {
            return;
        }
        log.0 = now;
        let line = log_line(&self.stage, self.bar.position(), self.bar.length(), self.unit, now - self.start);
        if log.1.is_empty() { eprintln!("{line}") } else { eprintln!("{line}  {}", log.1) }
    }
}

/// A log line: `stage: done/total unit (p %), rate unit/s, elapsed, ETA` (ETA `?` before the
/// first unit; no total, percentage or ETA when the total is unknown).
pub fn log_line(stage: &str, done: u64, total: Option<u64>, unit: &str, elapsed: Duration) -> String {
    let s = elapsed.as_secs_f64();
    let rate = if s > 0.0 { done as f64 / s } else { 0.0 };
    let rate = if rate >= 10.0 { format!("{rate:.0}") } else { format!("{rate:.2}") };
    match total {
        Some(total) => {
            let pct = if total > 0 { 100.0 * done as f64 / total as f64 } else { 100.0 };
            let eta = if done >= total {
                "done".to_string()
            } else if done == 0 || s <= 0.0 {
                "ETA ?".to_string()
            } else {
                format!("ETA {}", duration((total - done) as f64 * s / done as f64))
            };
            format!("{stage}: {done}/{total} {unit} ({pct:.0} %), {rate} {unit}/s, {} elapsed, {eta}", duration(s))
        }
        None => format!("{stage}: {done} {unit}, {rate} {unit}/s, {} elapsed", duration(s)),
    }
}

/// `s` seconds as `42 s`, `3 min 05 s` or `2 h 07 min`.
fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_give_stage_count_rate_and_eta() {
        let l = log_line("nerf train", 50, Some(200), "steps", Duration::from_secs(25));
        assert_eq!(l, "nerf train: 50/200 steps (25 %), 2.00 steps/s, 25 s elapsed, ETA 1 min 15 s");
        let l = log_line("render", 3, Some(48), "views", Duration::from_secs(600));
        assert_eq!(l, "render: 3/48 views (6 %), 0.01 views/s, 10 min 00 s elapsed, ETA 2 h 30 min");
        let l = log_line("generate", 0, Some(4), "scenes", Duration::from_secs(3));
        assert!(l.ends_with("ETA ?"), "{l}");
        let l = log_line("generate", 4, Some(4), "scenes", Duration::from_secs(40));
        assert_eq!(l, "generate: 4/4 scenes (100 %), 0.10 scenes/s, 40 s elapsed, done");
        let l = log_line("grasp", 1200, None, "candidates", Duration::from_secs(2));
        assert_eq!(l, "grasp: 1200 candidates, 600 candidates/s, 2 s elapsed");
    }
}
