//! Progress of a long stage. On a terminal, an indicatif bar; elsewhere (`make run > log`,
//! CI, a Slurm log) a line on stderr every few seconds: done, total, rate and ETA.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often the plain line is printed.
const EVERY: Duration = Duration::from_secs(5);

/// A stage's progress, updated from any thread.
pub struct Progress {
    bar: Option<ProgressBar>,
    what: &'static str,
    unit: &'static str,
    total: u64,
    done: AtomicU64,
    started: Instant,
    /// When the plain line was last printed, and the message it carries.
    plain: Mutex<(Instant, String)>,
}

impl Progress {
    /// `total` `unit`s of the stage `what` (e.g. "solve", "jobs").
    pub fn new(what: &'static str, unit: &'static str, total: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            ProgressBar::new(total).with_style(
                ProgressStyle::with_template(&format!(
                    "{what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {unit}, ETA {{eta}} {{msg}}"
                ))
                .expect("a valid template"),
            )
        });
        let now = Instant::now();
        Progress {
            bar,
            what,
            unit,
            total,
            done: AtomicU64::new(0),
            started: now,
            plain: Mutex::new((now, String::new())),
        }
    }

    pub fn inc(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        self.show(done);
    }

    pub fn set(&self, done: u64) {
        self.done.store(done, Ordering::Relaxed);
        self.show(done);
    }

    /// A short note after the counts (the fleet's lag and queue).
    pub fn set_message(&self, message: String) {
        match &self.bar {
            Some(bar) => bar.set_message(message),
            None => self.plain.lock().expect("the progress lock").1 = message,
        }
    }

    /// Clears the bar, or prints the last line.
    pub fn finish(&self) {
        match &self.bar {
            Some(bar) => bar.finish_and_clear(),
            None if self.done.load(Ordering::Relaxed) > 0 => {
                eprintln!("{}", self.line(self.done.load(Ordering::Relaxed)))
            }
            None => {}
        }
    }

    fn show(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        let mut plain = self.plain.lock().expect("the progress lock");
        if plain.0.elapsed() >= EVERY {
            plain.0 = Instant::now();
            drop(plain);
            eprintln!("{}", self.line(done));
        }
    }

    fn line(&self, done: u64) -> String {
        let secs = self.started.elapsed().as_secs_f64();
        let rate = done as f64 / secs.max(1e-9);
        let eta = if rate > 0.0 && done < self.total {
            format!(", ETA {}", clock((self.total - done) as f64 / rate))
        } else {
            String::new()
        };
        let message = &self.plain.lock().expect("the progress lock").1;
        format!(
            "{}: {done}/{} {} in {}, {rate:.2} {}/s{eta}{}{message}",
            self.what,
            self.total,
            self.unit,
            clock(secs),
            self.unit,
            if message.is_empty() { "" } else { "; " },
        )
    }
}

/// Seconds as `1h02m03s`, `2m03s` or `3s`.
fn clock(secs: f64) -> String {
    let s = secs.round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, s) => format!("{h}h{m:02}m{s:02}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plain_line_has_counts_rate_and_eta() {
        let p = Progress::new("solve", "jobs", 10);
        p.done.store(4, Ordering::Relaxed);
        let line = p.line(4);
        assert!(line.starts_with("solve: 4/10 jobs in "), "{line}");
        assert!(line.contains("jobs/s") && line.contains("ETA"), "{line}");
        assert_eq!(clock(3.2), "3s");
        assert_eq!(clock(125.0), "2m05s");
        assert_eq!(clock(3723.0), "1h02m03s");
    }
}
