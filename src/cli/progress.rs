//! Progress of long commands on stderr: a bar on a terminal; without one (stderr redirected to
//! a log file, a CI job) one plain line every few seconds, so a long run is never silent.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Seconds between two plain progress lines (`--progress-interval`).
static INTERVAL: OnceLock<Duration> = OnceLock::new();

/// Default of `--progress-interval`, seconds.
pub const DEFAULT_INTERVAL_S: f64 = 5.0;

/// Set the interval of plain progress lines (once, at start-up). Errors: not a positive
/// number of seconds.
pub fn set_interval(seconds: f64) -> anyhow::Result<()> {
    if !(seconds.is_finite() && seconds > 0.0) {
        anyhow::bail!("--progress-interval {seconds}: expected a positive number of seconds");
    }
    let _ = INTERVAL.set(Duration::from_secs_f64(seconds));
    Ok(())
}

/// The progress of one piece of work (frames, views, messages, runs).
pub struct Progress {
    bar: ProgressBar,
    plain: Option<Mutex<Plain>>,
}

struct Plain {
    what: String,
    unit: &'static str,
    interval: Duration,
    start: Instant,
    last: Instant,
    total: u64,
    done: u64,
    message: String,
}

impl Progress {
    /// Progress over `total` items called `unit` (0 = not known yet); `what` names the work.
    /// `quiet` shows nothing.
    pub fn new(what: &str, unit: &'static str, total: usize, quiet: bool) -> Self {
        if quiet {
            return Self {
                bar: ProgressBar::hidden(),
                plain: None,
            };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total as u64);
            let template = format!("{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{per_sec}}, {{eta}} left) {{msg}}");
            bar.set_style(
                ProgressStyle::with_template(&template)
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            bar.set_prefix(what.to_owned());
            return Self { bar, plain: None };
        }
        let now = Instant::now();
        Self {
            bar: ProgressBar::hidden(),
            plain: Some(Mutex::new(Plain {
                what: what.to_owned(),
                unit,
                interval: INTERVAL
                    .get()
                    .copied()
                    .unwrap_or(Duration::from_secs_f64(DEFAULT_INTERVAL_S)),
                start: now,
                last: now,
                total: total as u64,
                done: 0,
                message: String::new(),
            })),
        }
    }

    /// The number of items, once known.
    pub fn set_length(&self, total: usize) {
        self.bar.set_length(total as u64);
        self.with_plain(|p| p.total = total as u64);
    }

    /// `done` items are done.
    pub fn set_position(&self, done: usize) {
        self.bar.set_position(done as u64);
        self.with_plain(|p| {
            p.done = done as u64;
            p.maybe_print();
        });
    }

    /// One more item is done.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
        self.with_plain(|p| {
            p.done += n;
            p.maybe_print();
        });
    }

    /// What is being done right now (shown after the counts).
    pub fn set_message(&self, message: impl Into<String>) {
        let message = message.into();
        self.with_plain(|p| p.message.clone_from(&message));
        self.bar.set_message(message);
    }

    /// Print a line above the bar (or as a plain line).
    pub fn println(&self, line: &str) {
        if self.plain.is_some() || self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// The work is over: clear the bar; without a terminal, print the last counts.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
        self.with_plain(|p| p.print());
    }

    fn with_plain(&self, f: impl FnOnce(&mut Plain)) {
        if let Some(plain) = &self.plain {
            if let Ok(mut p) = plain.lock() {
                f(&mut p);
            }
        }
    }
}

impl Plain {
    fn maybe_print(&mut self) {
        if self.last.elapsed() >= self.interval {
            self.print();
        }
    }

    fn print(&mut self) {
        self.last = Instant::now();
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = if elapsed > 0.0 {
            self.done as f64 / elapsed
        } else {
            0.0
        };
        let mut line = format!("rdhslam: {}: {}", self.what, self.done);
        if self.total > 0 {
            line += &format!(
                "/{} {} ({:.0} %)",
                self.total,
                self.unit,
                100.0 * self.done as f64 / self.total as f64
            );
        } else {
            line += &format!(" {}", self.unit);
        }
        line += &format!(", {rate:.1}/s, {elapsed:.0} s");
        if self.total > self.done && rate > 0.0 {
            line += &format!(
                ", about {:.0} s left",
                (self.total - self.done) as f64 / rate
            );
        }
        if !self.message.is_empty() {
            line += &format!(" ({})", self.message);
        }
        eprintln!("{line}");
    }
}
