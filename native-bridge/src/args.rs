//! Validation of every number on the command line (clap value parsers).
//!
//! Each flag that is a duration, a rate, a count, a seed range or a scale is
//! parsed by one of these functions: it must be a finite number, positive
//! where zero makes no sense, and below an upper bound; the error says why
//! the bound is there. A bad value ends the command before it touches a
//! robot or a file (clap's usage error, exit code 2), never in a panic
//! inside `Duration::from_secs_f64`, a 1000 s tick or an endless run.
//!
//! The same checks are applied to the values a configuration file supplies
//! ([`check_rate_hz`], [`check_emulator`]).

use tawdi::alg1::{MethodConfig, SigmaEstimate};

use crate::emulator::EmulatorConfig;

/// A number in `[min, max]` (or `(min, max]` when `min_exclusive`).
#[derive(Clone, Copy, Debug)]
pub struct Range {
    pub min: f64,
    pub min_exclusive: bool,
    pub max: f64,
    /// Why the upper bound is there (part of the error message).
    pub why: &'static str,
    pub unit: &'static str,
}

/// A number as messages write it: plain (`0.45`, `-1`), or with an exponent
/// when plain would be a wall of digits (`1e308`, `5e-7`).
pub fn number_text(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-5..1e16).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

impl Range {
    pub fn check(&self, v: f64) -> Result<f64, String> {
        let open = if self.min_exclusive { "(" } else { "[" };
        let u = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        let range = format!("{open}{}, {}]{u}", self.min, self.max);
        let shown = number_text(v);
        if !v.is_finite() {
            return Err(format!("{v} is not a finite number; expected one in {range}"));
        }
        let low = if self.min_exclusive { v <= self.min } else { v < self.min };
        if low {
            let what = if self.min_exclusive { "greater than" } else { "at least" };
            return Err(format!("{shown} is out of range: must be {what} {}{u} (range {range})", self.min));
        }
        if v > self.max {
            return Err(format!("{shown} is out of range: at most {}{u}, {} (range {range})", self.max, self.why));
        }
        Ok(v)
    }

    pub fn parse(&self, s: &str) -> Result<f64, String> {
        let v: f64 = s.trim().parse().map_err(|_| format!("{s:?} is not a number"))?;
        self.check(v)
    }
}

/// An integer in `[min, max]`.
pub fn parse_count(s: &str, min: u64, max: u64, why: &str) -> Result<u64, String> {
    let v: u64 = s.trim().parse().map_err(|_| format!("{s:?} is not a whole number ≥ 0"))?;
    if v < min {
        return Err(format!("{v} is out of range: at least {min} (range [{min}, {max}])"));
    }
    if v > max {
        return Err(format!("{v} is out of range: at most {max}, {why} (range [{min}, {max}])"));
    }
    Ok(v)
}

fn to_usize(v: u64) -> Result<usize, String> {
    usize::try_from(v).map_err(|_| format!("{v} does not fit this machine's usize"))
}

/// Control rate (Hz) of the bridge or the emulator.
pub const RATE_HZ: Range = Range {
    min: 1.0,
    min_exclusive: false,
    max: 1000.0,
    why: "a tick under 1 ms cannot be paced by the fixed-rate loop (commands would burst); below 1 Hz the robot's \
          command watchdog stops it between ticks",
    unit: "Hz",
};

/// Frame rate of the motion capture (Hz), the velocities' time base.
pub const MOCAP_RATE_HZ: Range =
    Range { min: 0.0, min_exclusive: true, max: 10_000.0, why: "faster than any motion capture system", unit: "Hz" };

/// Waits for an answer or a command (ms).
pub const TIMEOUT_MS: Range = Range {
    min: 0.0,
    min_exclusive: true,
    max: 60_000.0,
    why: "a minute without an answer is a dead link, not a slow one",
    unit: "ms",
};

/// The emulator's added latency and jitter (ms).
pub const DELAY_MS: Range = Range {
    min: 0.0,
    min_exclusive: false,
    max: 10_000.0,
    why: "a state 10 s late is a dead link; use --dead-link for that",
    unit: "ms",
};

/// A probability (fault rates).
pub const PROBABILITY: Range = Range { min: 0.0, min_exclusive: false, max: 1.0, why: "it is a probability", unit: "" };

/// How long the emulator serves (s).
pub const DURATION_S: Range = Range {
    min: 0.0,
    min_exclusive: true,
    max: 31_536_000.0,
    why: "a year; leave it out to run until killed",
    unit: "s",
};

/// The export's control period (s).
pub const DT_S: Range =
    Range { min: 0.0, min_exclusive: true, max: 3600.0, why: "a control period of more than an hour", unit: "s" };

/// Teleop speed at full deflection (rad/s); the safety layer limits it further.
pub const SPEED: Range =
    Range { min: 0.0, min_exclusive: false, max: 10.0, why: "faster than any excavator joint", unit: "rad/s" };

/// The weights' temperature: β as a multiple of sd(R) (docs/decisions.md §20).
pub const TEMPERATURE: Range =
    Range { min: 0.0, min_exclusive: true, max: 1e12, why: "beyond it every weight is the same", unit: "" };

/// DART's α, the multiplier on the estimated Σ.
pub const DISTURBANCE_SCALE: Range = Range {
    min: 0.0,
    min_exclusive: false,
    max: 1000.0,
    why: "a thousand times the estimated noise is no longer a disturbance",
    unit: "",
};

/// The demonstration noise σ of `reproduce` (m; `TaskKind::scenario_with_noise`).
pub const DEMONSTRATION_NOISE: Range = Range {
    min: 0.0,
    min_exclusive: false,
    max: 2.0,
    why: "beyond the scale of both tasks' workspaces (the paper's σ is 0.3 m; the app's slider ends at 2 m)",
    unit: "m",
};

/// Most episodes one command records, deploys or tele-operates.
pub const MAX_EPISODES: u64 = 100_000;
/// Largest episode index (file names `e{e:03}`; keeps `first + episodes` far from overflow).
pub const MAX_EPISODE_INDEX: u64 = 10_000_000;
/// Largest iteration k of Alg. 1.
pub const MAX_ITERATION: u64 = 100_000;
/// Most training epochs per iteration (the default is 100).
pub const MAX_EPOCHS: u64 = 100_000;
/// Most iterations K of `reproduce` (the paper runs 10).
pub const MAX_ITERATIONS: u64 = 1000;
/// Most seeds of `reproduce` (the paper runs 10).
pub const MAX_SEEDS: u64 = 10_000;
/// Most episodes (or test episodes) per iteration in `reproduce` (paper: 2 and 3).
pub const MAX_EPISODES_PER_ITERATION: u64 = 1000;
/// Most worker threads.
pub const MAX_THREADS: u64 = 1024;

pub fn rate_hz(s: &str) -> Result<f64, String> {
    RATE_HZ.parse(s)
}

pub fn mocap_rate_hz(s: &str) -> Result<f64, String> {
    MOCAP_RATE_HZ.parse(s)
}

pub fn timeout_ms(s: &str) -> Result<f64, String> {
    TIMEOUT_MS.parse(s)
}

pub fn delay_ms(s: &str) -> Result<f64, String> {
    DELAY_MS.parse(s)
}

pub fn probability(s: &str) -> Result<f64, String> {
    PROBABILITY.parse(s)
}

pub fn duration_s(s: &str) -> Result<f64, String> {
    DURATION_S.parse(s)
}

pub fn dt_s(s: &str) -> Result<f64, String> {
    DT_S.parse(s)
}

pub fn speed(s: &str) -> Result<f32, String> {
    SPEED.parse(s).map(|v| v as f32)
}

pub fn temperature(s: &str) -> Result<f64, String> {
    TEMPERATURE.parse(s)
}

pub fn disturbance_scale(s: &str) -> Result<f64, String> {
    DISTURBANCE_SCALE.parse(s)
}

pub fn demonstration_noise(s: &str) -> Result<f64, String> {
    DEMONSTRATION_NOISE.parse(s)
}

/// Whose residuals estimate Σ: `held-out` or `in-sample` ([`SigmaEstimate::name`]).
pub fn sigma_estimate(s: &str) -> Result<SigmaEstimate, String> {
    SigmaEstimate::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = SigmaEstimate::ALL.iter().map(|e| e.name()).collect();
        format!("{s:?} is not a Σ estimate (one of: {})", names.join(", "))
    })
}

/// Episodes of one command: 1 ..= [`MAX_EPISODES`].
pub fn episodes(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 1, MAX_EPISODES, "split a longer session into several commands")?)
}

/// An episode index: 0 ..= [`MAX_EPISODE_INDEX`].
pub fn episode_index(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 0, MAX_EPISODE_INDEX, "far beyond any session")?)
}

/// An iteration k: 0 ..= [`MAX_ITERATION`].
pub fn iteration(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 0, MAX_ITERATION, "far beyond any run of Alg. 1 (the paper runs 10)")?)
}

/// Training epochs: 1 ..= [`MAX_EPOCHS`].
pub fn epochs(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 1, MAX_EPOCHS, "a thousand times the default of 100 (training would not end)")?)
}

/// Iterations K of `reproduce`: 1 ..= [`MAX_ITERATIONS`].
pub fn iterations(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 1, MAX_ITERATIONS, "a hundred times the paper's 10 (the run would not end)")?)
}

/// Seeds of `reproduce`: 1 ..= [`MAX_SEEDS`].
pub fn seeds(s: &str) -> Result<u64, String> {
    parse_count(s, 1, MAX_SEEDS, "a thousand times the paper's 10 (the run would not end)")
}

/// Episodes or tests per iteration of `reproduce`: 1 ..= [`MAX_EPISODES_PER_ITERATION`].
pub fn per_iteration(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 1, MAX_EPISODES_PER_ITERATION, "hundreds of times the paper's 2 and 3")?)
}

/// Worker threads: 1 ..= [`MAX_THREADS`].
pub fn threads(s: &str) -> Result<usize, String> {
    to_usize(parse_count(s, 1, MAX_THREADS, "far more than this machine has cores")?)
}

/// The seeds `first ..= first + count − 1`, refused if they would pass
/// u64::MAX (instead of wrapping around and running nothing).
pub fn seed_range(first: u64, count: u64) -> Result<std::ops::RangeInclusive<u64>, String> {
    if count == 0 {
        return Err("--seeds 0: at least one seed".into());
    }
    match first.checked_add(count - 1) {
        Some(last) => Ok(first..=last),
        None => Err(format!(
            "--first-seed {first} with --seeds {count} passes the largest seed {} (at most {} seeds from there)",
            u64::MAX,
            u64::MAX - first + 1
        )),
    }
}

/// A control rate from the command line or a configuration file.
pub fn check_rate_hz(r: f64) -> Result<f64, String> {
    RATE_HZ.check(r).map_err(|e| format!("rate_hz: {e}"))
}

/// The emulator's timing and fault knobs, from the flags and the `[emulator]`
/// table together.
pub fn check_emulator(c: &EmulatorConfig) -> Result<(), String> {
    let named = |name: &str, r: &Range, v: f64| r.check(v).map(|_| ()).map_err(|e| format!("{name}: {e}"));
    named("command_timeout_ms", &TIMEOUT_MS, c.command_timeout_ms)?;
    named("session_timeout_ms", &TIMEOUT_MS, c.session_timeout_ms)?;
    if c.session_timeout_ms < c.command_timeout_ms {
        return Err(format!(
            "session_timeout_ms: {} is shorter than command_timeout_ms {}: the pin would lapse while the machine \
             still moves on the last command",
            c.session_timeout_ms, c.command_timeout_ms
        ));
    }
    if let Some(r) = c.rate_hz {
        named("rate_hz", &RATE_HZ, r)?;
    }
    named("delay_ms", &DELAY_MS, c.faults.delay_ms)?;
    named("jitter_ms", &DELAY_MS, c.faults.jitter_ms)?;
    named("drop_rate", &PROBABILITY, c.faults.drop_rate)?;
    named("duplicate_rate", &PROBABILITY, c.faults.duplicate_rate)?;
    named("reorder_rate", &PROBABILITY, c.faults.reorder_rate)?;
    Ok(())
}

/// The training configuration (`[training]`, or the task's defaults with the
/// flags applied) before `train` uses it: the same bounds as the flags.
pub fn check_training(c: &MethodConfig) -> Result<(), String> {
    let named = |name: &str, r: &Range, v: f64| r.check(v).map(|_| ()).map_err(|e| format!("training.{name}: {e}"));
    named("temperature", &TEMPERATURE, c.temperature)?;
    named("disturbance_scale", &DISTURBANCE_SCALE, c.disturbance_scale)?;
    if !c.optimal_threshold.is_finite() {
        return Err(format!("training.optimal_threshold: {} is not a finite number", c.optimal_threshold));
    }
    if let Some(cap) = c.max_disturbance_trace {
        let r = Range {
            min: 0.0,
            min_exclusive: false,
            max: tawdi::Disturbance::TRACE_LIMIT,
            why: "beyond any actuator's variance",
            unit: "",
        };
        named("max_disturbance_trace", &r, cap)?;
    }
    let top = |name: &str, v: usize, max: u64, why: &str| {
        parse_count(&v.to_string(), 1, max, why).map(|_| ()).map_err(|e| format!("training.{name}: {e}"))
    };
    top("iterations", c.iterations, MAX_ITERATIONS, "a hundred times the paper's 10")?;
    top(
        "episodes_per_iteration",
        c.episodes_per_iteration,
        MAX_EPISODES_PER_ITERATION,
        "hundreds of times the paper's 2",
    )?;
    top("tests_per_iteration", c.tests_per_iteration, MAX_EPISODES_PER_ITERATION, "hundreds of times the paper's 3")?;
    let p = &c.policy;
    let count = |name: &str, v: usize, max: u64, why: &str| {
        parse_count(&v.to_string(), 1, max, why).map(|_| ()).map_err(|e| format!("training.policy.{name}: {e}"))
    };
    count("epochs", p.epochs, MAX_EPOCHS, "a thousand times the default of 100 (training would not end)")?;
    count("batch_size", p.batch_size, 1 << 20, "a million samples per step")?;
    count("hidden (layers)", p.hidden.len().max(1), 64, "deeper than this MLP is meant to be")?;
    for &h in &p.hidden {
        count("hidden (width)", h, 1 << 14, "wider than this MLP is meant to be")?;
    }
    let lr = Range { min: 0.0, min_exclusive: true, max: 10.0, why: "Adam would diverge at once", unit: "" };
    named("policy.learning_rate", &lr, p.learning_rate as f64)?;
    let beta = Range { min: 0.0, min_exclusive: false, max: 0.999_999_9, why: "Adam's β must be below 1", unit: "" };
    named("policy.adam_beta1", &beta, p.adam_beta1 as f64)?;
    named("policy.adam_beta2", &beta, p.adam_beta2 as f64)?;
    let eps = Range { min: 0.0, min_exclusive: true, max: 1.0, why: "Adam's ε is a small guard", unit: "" };
    named("policy.adam_eps", &eps, p.adam_eps as f64)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_refuse_nan_negative_and_huge_values() {
        for bad in ["NaN", "nan", "-1", "1e30", "inf", "-inf", "0", "", "ten"] {
            assert!(timeout_ms(bad).is_err(), "answer/command timeout {bad:?}");
        }
        assert_eq!(timeout_ms("1000"), Ok(1000.0));
        let e = timeout_ms("1e30").unwrap_err();
        assert!(e.contains("dead link"), "the error says why: {e}");
        for bad in ["1e30", "inf", "NaN", "-0.5"] {
            assert!(delay_ms(bad).is_err(), "delay/jitter {bad:?}");
        }
        assert_eq!(delay_ms("0"), Ok(0.0));
        // Every accepted duration converts without a panic.
        for ok in ["0.001", "60000", "1"] {
            let _ = std::time::Duration::from_secs_f64(timeout_ms(ok).unwrap() / 1e3);
        }
    }

    #[test]
    fn rates_refuse_zero_nan_negative_and_unpaceable_values() {
        for bad in ["0", "NaN", "-5", "1e12", "inf", "0.5"] {
            assert!(rate_hz(bad).is_err(), "{bad}");
        }
        assert!(rate_hz("1e12").unwrap_err().contains("1 ms"));
        assert_eq!(rate_hz("10"), Ok(10.0));
        assert_eq!(rate_hz("500"), Ok(500.0));
        assert!(check_rate_hz(0.0).is_err());
        assert!(mocap_rate_hz("0").is_err() && mocap_rate_hz("120").is_ok());
    }

    #[test]
    fn counts_refuse_zero_and_unbounded_values() {
        assert!(iterations("0").is_err());
        assert!(iterations("100000000").is_err());
        assert!(iterations("1e8").is_err(), "not a whole number");
        assert_eq!(iterations("10"), Ok(10));
        assert!(epochs(&u64::MAX.to_string()).is_err());
        assert!(epochs("0").is_err());
        assert!(seeds("18446744073709551615").is_err());
        assert!(seeds("0").is_err());
        assert!(episodes("0").is_err() && episodes("-1").is_err());
        assert!(episode_index(&u64::MAX.to_string()).is_err());
        assert!(iteration(&usize::MAX.to_string()).is_err());
        assert!(threads("0").is_err());
        assert!(per_iteration("0").is_err());
    }

    #[test]
    fn seed_ranges_never_wrap() {
        assert!(seed_range(u64::MAX, 2).is_err());
        assert_eq!(seed_range(u64::MAX, 1), Ok(u64::MAX..=u64::MAX), "the largest seed itself is a seed");
        assert_eq!(seed_range(u64::MAX - 2, 2), Ok(u64::MAX - 2..=u64::MAX - 1));
        assert_eq!(seed_range(0, 10), Ok(0..=9));
        assert!(seed_range(5, 0).is_err());
    }

    #[test]
    fn scales_and_probabilities_are_bounded() {
        for bad in ["-1", "NaN", "1.5"] {
            assert!(probability(bad).is_err(), "{bad}");
        }
        assert!(temperature("0").is_err() && temperature("-1").is_err() && temperature("inf").is_err());
        assert!(disturbance_scale("-1").is_err() && disturbance_scale("1e9").is_err());
        assert_eq!(disturbance_scale("2"), Ok(2.0));
        assert_eq!(sigma_estimate("in-sample"), Ok(SigmaEstimate::InSample));
        assert!(sigma_estimate("both").unwrap_err().contains("held-out, in-sample"));
        assert!(speed("NaN").is_err() && speed("1e30").is_err());
        assert!(dt_s("0").is_err() && duration_s("NaN").is_err());
    }

    #[test]
    fn training_config_values_are_checked_too() {
        for kind in tawdi::TaskKind::ALL {
            let c = MethodConfig::for_task(&kind.scenario().defaults);
            assert_eq!(check_training(&c), Ok(()), "{}", kind.name());
        }
        let base = MethodConfig::for_task(&tawdi::TaskKind::Reaching.scenario().defaults);
        let mut c = base.clone();
        c.temperature = -1.0;
        assert!(check_training(&c).unwrap_err().contains("temperature"));
        c = base.clone();
        c.policy.epochs = usize::MAX;
        assert!(check_training(&c).unwrap_err().contains("epochs"));
        c = base.clone();
        c.policy.learning_rate = f32::NAN;
        assert!(check_training(&c).unwrap_err().contains("learning_rate"));
        c = base.clone();
        c.max_disturbance_trace = Some(f64::INFINITY);
        assert!(check_training(&c).unwrap_err().contains("max_disturbance_trace"));
        c = base;
        c.policy.batch_size = 0;
        assert!(check_training(&c).is_err());
    }

    #[test]
    fn emulator_config_values_are_checked_too() {
        let mut c = EmulatorConfig::default();
        assert!(check_emulator(&c).is_ok());
        c.command_timeout_ms = 1e30;
        assert!(check_emulator(&c).unwrap_err().contains("command_timeout_ms"));
        c = EmulatorConfig::default();
        c.faults.jitter_ms = f64::INFINITY;
        assert!(check_emulator(&c).unwrap_err().contains("jitter_ms"));
        c = EmulatorConfig::default();
        c.faults.delay_ms = 1e30;
        assert!(check_emulator(&c).is_err());
        for bad in [f64::NAN, -1.0, 1e308, 100.0] {
            c = EmulatorConfig { session_timeout_ms: bad, ..EmulatorConfig::default() };
            assert!(check_emulator(&c).unwrap_err().contains("session_timeout_ms"), "{bad}");
        }
    }
}
