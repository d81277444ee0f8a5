//! A fixed-rate loop with absolute deadlines.
//!
//! Tick `k` is due at `start + k·period`. The loop sleeps until the next
//! deadline (never a relative `sleep(period)`, which drifts by the work time,
//! and never a bursting interval that fires missed ticks back to back). A
//! tick that starts more than one period late is an *overrun*: it is counted,
//! and the missed deadlines are skipped (the schedule stays on the original
//! grid), so the robot never receives a burst of commands.

use std::time::{Duration, Instant};

/// Timing statistics of a loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LoopStats {
    pub ticks: u64,
    /// Ticks that started more than one period after their deadline.
    pub overruns: u64,
    /// Deadlines skipped after overruns.
    pub skipped: u64,
    /// Largest lateness of a tick start (µs).
    pub max_late_us: u64,
}

/// The schedule of a fixed-rate loop.
#[derive(Clone, Debug)]
pub struct Ticker {
    period: Duration,
    start: Instant,
    k: u64,
    pub stats: LoopStats,
}

impl Ticker {
    pub fn new(period: Duration) -> Self {
        Self { period, start: Instant::now(), k: 0, stats: LoopStats::default() }
    }

    pub fn from_rate_hz(rate_hz: f64) -> Self {
        Self::new(Duration::from_secs_f64(1.0 / rate_hz.max(1e-3)))
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    /// The deadline of the next tick.
    pub fn next_deadline(&self) -> Instant {
        self.start + self.period.mul_f64(self.k as f64)
    }

    /// Sleep until the next deadline; return the tick index and the deadline
    /// of the tick after it (the budget of this tick).
    pub fn wait(&mut self) -> (u64, Instant) {
        let deadline = self.next_deadline();
        let now = Instant::now();
        if now < deadline {
            std::thread::sleep(deadline - now);
        }
        let late = Instant::now().saturating_duration_since(deadline);
        self.stats.max_late_us = self.stats.max_late_us.max(late.as_micros() as u64);
        if late > self.period {
            self.stats.overruns += 1;
            let missed = (late.as_secs_f64() / self.period.as_secs_f64()).floor() as u64;
            self.stats.skipped += missed;
            self.k += missed;
        }
        let k = self.stats.ticks;
        self.stats.ticks += 1;
        self.k += 1;
        (k, self.next_deadline())
    }
}

/// Run `body` on a dedicated, named thread (the control thread).
pub fn spawn_control_thread<T: Send + 'static>(
    name: &str,
    body: impl FnOnce() -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    std::thread::Builder::new().name(name.to_string()).spawn(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute() {
        let mut t = Ticker::new(Duration::from_millis(2));
        let start = t.next_deadline();
        for _ in 0..10 {
            t.wait();
        }
        // The 11th deadline is exactly 10 periods after the first, whatever
        // the work or sleep jitter of the ticks in between (unless overruns
        // skipped some, which moves it by whole periods).
        let expected = start + Duration::from_millis(2) * (10 + t.stats.skipped as u32);
        assert_eq!(t.next_deadline(), expected);
        assert_eq!(t.stats.ticks, 10);
    }

    #[test]
    fn an_overrun_is_counted_and_skips_instead_of_bursting() {
        let mut t = Ticker::new(Duration::from_millis(1));
        t.wait();
        std::thread::sleep(Duration::from_millis(5));
        t.wait();
        assert!(t.stats.overruns >= 1);
        assert!(t.stats.skipped >= 3);
    }
}
