//! Progress a person can read: a bar with counts, rate and ETA on a
//! terminal (indicatif), plain periodic lines when stderr is not a terminal
//! (CI, Slurm logs), nothing with `--quiet`.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How often a plain progress line is written at most (and at every 10 %).
const LINE_EVERY: Duration = Duration::from_secs(15);

enum Mode {
    Quiet,
    Bar(ProgressBar),
    /// Plain lines: when the last one was written, and at which tenth.
    Lines(Mutex<(Instant, u64)>),
}

/// Progress of `total` units of work.
pub struct Meter {
    mode: Mode,
    label: String,
    unit: &'static str,
    total: u64,
    started: Instant,
}

impl Meter {
    /// A meter for `total` `unit`s (e.g. "runs", "steps"), labelled `label`.
    pub fn new(label: impl Into<String>, total: u64, unit: &'static str, quiet: bool) -> Self {
        let label = label.into();
        let mode = if quiet {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            let template = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}})");
            if let Ok(style) = ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_message(label.clone());
            Mode::Bar(bar)
        } else {
            Mode::Lines(Mutex::new((Instant::now(), 0)))
        };
        Self { mode, label, unit, total, started: Instant::now() }
    }

    /// `done` units are finished.
    pub fn set(&self, done: u64) {
        match &self.mode {
            Mode::Quiet => {}
            Mode::Bar(bar) => bar.set_position(done),
            Mode::Lines(state) => {
                let Ok(mut s) = state.lock() else { return };
                let tenth = done.saturating_mul(10) / self.total.max(1);
                if done >= self.total || tenth > s.1 || s.0.elapsed() >= LINE_EVERY {
                    *s = (Instant::now(), tenth);
                    eprintln!("{}", self.line(done));
                }
            }
        }
    }

    /// A line of text above the bar (or among the plain lines).
    pub fn note(&self, text: &str) {
        match &self.mode {
            Mode::Quiet => {}
            Mode::Bar(bar) => bar.println(text),
            Mode::Lines(_) => eprintln!("{text}"),
        }
    }

    /// The work is over: the bar stays with its final count.
    pub fn finish(&self) {
        if let Mode::Bar(bar) = &self.mode {
            bar.finish();
        }
    }

    /// `label: done/total unit (rate/s, ETA …)`.
    fn line(&self, done: u64) -> String {
        let secs = self.started.elapsed().as_secs_f64();
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let eta = if rate > 0.0 && done < self.total {
            format!("ETA {:.0} s", (self.total - done) as f64 / rate)
        } else {
            format!("{secs:.0} s")
        };
        format!("{}: {done}/{} {} ({rate:.2}/s, {eta})", self.label, self.total, self.unit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_give_counts_rate_and_eta() {
        let m = Meter { mode: Mode::Quiet, label: "reproduce".into(), unit: "runs", total: 4, started: Instant::now() };
        let line = m.line(1);
        assert!(line.starts_with("reproduce: 1/4 runs (") && line.contains("/s, ETA "), "{line}");
        assert!(!m.line(4).contains("ETA"), "no ETA when done: {}", m.line(4));
        let empty = Meter { total: 0, ..m };
        assert!(empty.line(0).starts_with("reproduce: 0/0 runs"));
    }
}
