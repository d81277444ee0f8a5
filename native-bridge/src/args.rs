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
//! ([`check_rate_hz`], [`check_emulator`], [`check_training`]). The domains
//! of the protocol parameters (β, σ, α, K, E, epochs, tests) are not here:
//! they are the core's parameter registry's ([`tawdi::parameter`]), which
//! `reproduce`'s flags, sweeps, the teaching demo's links and
//! [`check_training`] all read. Errors are typed ([`RangeError`],
//! [`ValueError`], [`SeedsError`], [`ChoiceError`]) and name no flag.

use tawdi::alg1::{MethodConfig, SigmaEstimate};
use tawdi::parameter::{self, ParameterError, to_usize};
pub use tawdi::parameter::{Range, RangeError, number_text};

use crate::emulator::EmulatorConfig;

/// An integer in `[min, max]`.
pub fn parse_count(s: &str, min: u64, max: u64, why: &'static str) -> Result<u64, RangeError> {
    Range::count(min, max, why).parse_count(s)
}

/// A value of a configuration table outside its domain, named by its path
/// (`training.policy.epochs`, `emulator.delay_ms`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValueError {
    /// A number outside its range.
    #[error("{name}: {source}")]
    Range { name: String, source: RangeError },
    /// A value that is no number of any range.
    #[error("{name}: {why}")]
    Invalid { name: String, why: String },
}

fn named(name: impl Into<String>) -> impl FnOnce(RangeError) -> ValueError {
    let name = name.into();
    move |source| ValueError::Range { name, source }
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

/// Most episodes one command records, deploys or tele-operates.
pub const MAX_EPISODES: u64 = 100_000;
/// Largest episode index (file names `e{e:03}`; keeps `first + episodes` far from overflow).
pub const MAX_EPISODE_INDEX: u64 = 10_000_000;
/// Largest iteration k of Alg. 1.
pub const MAX_ITERATION: u64 = 100_000;
/// Most seeds of `reproduce` (the paper runs 10).
pub const MAX_SEEDS: u64 = 10_000;
/// Most worker threads.
pub const MAX_THREADS: u64 = 1024;

pub fn rate_hz(s: &str) -> Result<f64, RangeError> {
    RATE_HZ.parse(s)
}

pub fn mocap_rate_hz(s: &str) -> Result<f64, RangeError> {
    MOCAP_RATE_HZ.parse(s)
}

pub fn timeout_ms(s: &str) -> Result<f64, RangeError> {
    TIMEOUT_MS.parse(s)
}

pub fn delay_ms(s: &str) -> Result<f64, RangeError> {
    DELAY_MS.parse(s)
}

pub fn probability(s: &str) -> Result<f64, RangeError> {
    PROBABILITY.parse(s)
}

pub fn duration_s(s: &str) -> Result<f64, RangeError> {
    DURATION_S.parse(s)
}

pub fn dt_s(s: &str) -> Result<f64, RangeError> {
    DT_S.parse(s)
}

pub fn speed(s: &str) -> Result<f32, RangeError> {
    SPEED.parse(s).map(|v| v as f32)
}

/// A name that is none of the choices.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{name:?} is not {what} (one of: {known})")]
pub struct ChoiceError {
    pub name: String,
    pub what: &'static str,
    pub known: String,
}

/// Whose residuals estimate Σ: `held-out` or `in-sample` ([`SigmaEstimate::name`]).
pub fn sigma_estimate(s: &str) -> Result<SigmaEstimate, ChoiceError> {
    SigmaEstimate::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = SigmaEstimate::ALL.iter().map(|e| e.name()).collect();
        ChoiceError { name: s.to_string(), what: "a Σ estimate", known: names.join(", ") }
    })
}

/// Episodes of one command: 1 ..= [`MAX_EPISODES`].
pub fn episodes(s: &str) -> Result<usize, RangeError> {
    to_usize(parse_count(s, 1, MAX_EPISODES, "split a longer session into several commands")?)
}

/// An episode index: 0 ..= [`MAX_EPISODE_INDEX`].
pub fn episode_index(s: &str) -> Result<usize, RangeError> {
    to_usize(parse_count(s, 0, MAX_EPISODE_INDEX, "far beyond any session")?)
}

/// An iteration k: 0 ..= [`MAX_ITERATION`].
pub fn iteration(s: &str) -> Result<usize, RangeError> {
    to_usize(parse_count(s, 0, MAX_ITERATION, "far beyond any run of Alg. 1 (the paper runs 10)")?)
}

/// Training epochs ([`tawdi::parameter::EPOCHS`]'s domain).
pub fn epochs(s: &str) -> Result<usize, RangeError> {
    to_usize(parameter::EPOCHS.range.parse_count(s)?)
}

/// Seeds of `reproduce`: 1 ..= [`MAX_SEEDS`].
pub fn seeds(s: &str) -> Result<u64, RangeError> {
    parse_count(s, 1, MAX_SEEDS, "a thousand times the paper's 10 (the run would not end)")
}

/// Worker threads: 1 ..= [`MAX_THREADS`].
pub fn threads(s: &str) -> Result<usize, RangeError> {
    to_usize(parse_count(s, 1, MAX_THREADS, "far more than this machine has cores")?)
}

/// Seeds that pass the largest seed, or none.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SeedsError {
    /// No seeds.
    #[error("0 seeds: at least one seed")]
    None,
    /// `first + count − 1` beyond `u64::MAX`.
    #[error("{count} seeds from seed {first} pass the largest seed {} (at most {} seeds from there)", u64::MAX, u64::MAX - first + 1)]
    Overflow { first: u64, count: u64 },
}

/// The seeds `first ..= first + count − 1`, refused if they would pass
/// u64::MAX (instead of wrapping around and running nothing).
pub fn seed_range(first: u64, count: u64) -> Result<std::ops::RangeInclusive<u64>, SeedsError> {
    if count == 0 {
        return Err(SeedsError::None);
    }
    first.checked_add(count - 1).map(|last| first..=last).ok_or(SeedsError::Overflow { first, count })
}

/// A control rate from the command line or a configuration file.
pub fn check_rate_hz(r: f64) -> Result<f64, ValueError> {
    RATE_HZ.check(r).map_err(named("rate_hz"))
}

/// The emulator's timing and fault knobs, from the flags and the `[emulator]`
/// table together.
pub fn check_emulator(c: &EmulatorConfig) -> Result<(), ValueError> {
    let check = |name: &str, r: &Range, v: f64| r.check(v).map(drop).map_err(named(name));
    check("command_timeout_ms", &TIMEOUT_MS, c.command_timeout_ms)?;
    check("session_timeout_ms", &TIMEOUT_MS, c.session_timeout_ms)?;
    if c.session_timeout_ms < c.command_timeout_ms {
        return Err(ValueError::Invalid {
            name: "session_timeout_ms".into(),
            why: format!(
                "{} is shorter than command_timeout_ms {}: the pin would lapse while the machine still moves on \
                 the last command",
                c.session_timeout_ms, c.command_timeout_ms
            ),
        });
    }
    if let Some(r) = c.rate_hz {
        check("rate_hz", &RATE_HZ, r)?;
    }
    check("delay_ms", &DELAY_MS, c.faults.delay_ms)?;
    check("jitter_ms", &DELAY_MS, c.faults.jitter_ms)?;
    check("drop_rate", &PROBABILITY, c.faults.drop_rate)?;
    check("duplicate_rate", &PROBABILITY, c.faults.duplicate_rate)?;
    check("reorder_rate", &PROBABILITY, c.faults.reorder_rate)?;
    Ok(())
}

/// The training configuration (`[training]`, or the task's defaults with the
/// flags applied) before `train` uses it: the protocol parameters within
/// their registry domains ([`tawdi::parameter::PARAMETERS`], the bounds of `reproduce`'s
/// flags), the rest within the bounds below; the error names the value
/// `training.…`.
pub fn check_training(c: &MethodConfig) -> Result<(), ValueError> {
    parameter::check_config(c)
        .map_err(|ParameterError { key, source }| ValueError::Range { name: format!("training.{key}"), source })?;
    let check = |name: &str, r: &Range, v: f64| r.check(v).map(drop).map_err(named(format!("training.{name}")));
    if !c.optimal_threshold.is_finite() {
        return Err(ValueError::Invalid {
            name: "training.optimal_threshold".into(),
            why: format!("{} is not a finite number", c.optimal_threshold),
        });
    }
    if let Some(cap) = c.max_disturbance_trace {
        let r = Range {
            min: 0.0,
            min_exclusive: false,
            max: tawdi::Disturbance::TRACE_LIMIT,
            why: "beyond any actuator's variance",
            unit: "",
        };
        check("max_disturbance_trace", &r, cap)?;
    }
    let p = &c.policy;
    let count = |name: &str, v: usize, max: u64, why: &'static str| {
        parse_count(&v.to_string(), 1, max, why).map(drop).map_err(named(format!("training.policy.{name}")))
    };
    count("batch_size", p.batch_size, 1 << 20, "a million samples per step")?;
    count("hidden (layers)", p.hidden.len().max(1), 64, "deeper than this MLP is meant to be")?;
    for &h in &p.hidden {
        count("hidden (width)", h, 1 << 14, "wider than this MLP is meant to be")?;
    }
    let lr = Range { min: 0.0, min_exclusive: true, max: 10.0, why: "Adam would diverge at once", unit: "" };
    check("policy.learning_rate", &lr, p.learning_rate as f64)?;
    let beta = Range { min: 0.0, min_exclusive: false, max: 0.999_999_9, why: "Adam's β must be below 1", unit: "" };
    check("policy.adam_beta1", &beta, p.adam_beta1 as f64)?;
    check("policy.adam_beta2", &beta, p.adam_beta2 as f64)?;
    let eps = Range { min: 0.0, min_exclusive: true, max: 1.0, why: "Adam's ε is a small guard", unit: "" };
    check("policy.adam_eps", &eps, p.adam_eps as f64)?;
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
        assert!(e.to_string().contains("dead link"), "the error says why: {e}");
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
        assert!(rate_hz("1e12").unwrap_err().to_string().contains("1 ms"));
        assert_eq!(rate_hz("10"), Ok(10.0));
        assert_eq!(rate_hz("500"), Ok(500.0));
        assert!(check_rate_hz(0.0).is_err());
        assert!(mocap_rate_hz("0").is_err() && mocap_rate_hz("120").is_ok());
    }

    #[test]
    fn counts_refuse_zero_and_unbounded_values() {
        assert!(epochs(&u64::MAX.to_string()).is_err());
        assert!(epochs("0").is_err());
        assert!(seeds("18446744073709551615").is_err());
        assert!(seeds("0").is_err());
        assert!(episodes("0").is_err() && episodes("-1").is_err());
        assert!(episode_index(&u64::MAX.to_string()).is_err());
        assert!(iteration(&usize::MAX.to_string()).is_err());
        assert!(threads("0").is_err());
    }

    #[test]
    fn seed_ranges_never_wrap() {
        assert_eq!(seed_range(u64::MAX, 2), Err(SeedsError::Overflow { first: u64::MAX, count: 2 }));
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
        assert_eq!(sigma_estimate("in-sample"), Ok(SigmaEstimate::InSample));
        assert!(sigma_estimate("both").unwrap_err().to_string().contains("held-out, in-sample"));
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
        assert!(check_training(&c).unwrap_err().to_string().starts_with("training.temperature: -1 is out of range"));
        c = base.clone();
        c.policy.epochs = usize::MAX;
        assert!(check_training(&c).unwrap_err().to_string().starts_with("training.policy.epochs: "));
        c = base.clone();
        c.policy.learning_rate = f32::NAN;
        assert!(check_training(&c).unwrap_err().to_string().contains("learning_rate"));
        c = base.clone();
        c.max_disturbance_trace = Some(f64::INFINITY);
        assert!(check_training(&c).unwrap_err().to_string().contains("max_disturbance_trace"));
        c = base;
        c.policy.batch_size = 0;
        assert!(check_training(&c).is_err());
    }

    #[test]
    fn emulator_config_values_are_checked_too() {
        let mut c = EmulatorConfig::default();
        assert!(check_emulator(&c).is_ok());
        c.command_timeout_ms = 1e30;
        assert!(check_emulator(&c).unwrap_err().to_string().contains("command_timeout_ms"));
        c = EmulatorConfig::default();
        c.faults.jitter_ms = f64::INFINITY;
        assert!(check_emulator(&c).unwrap_err().to_string().contains("jitter_ms"));
        c = EmulatorConfig::default();
        c.faults.delay_ms = 1e30;
        assert!(check_emulator(&c).is_err());
        for bad in [f64::NAN, -1.0, 1e308, 100.0] {
            c = EmulatorConfig { session_timeout_ms: bad, ..EmulatorConfig::default() };
            assert!(check_emulator(&c).unwrap_err().to_string().contains("session_timeout_ms"), "{bad}");
        }
    }
}
