//! The protocol parameters, each defined once: the registry that the
//! command line's flags, the sweep file's `[grid]`, the teaching demo's URL
//! hash and sliders, the Python keywords and the robot bridge's
//! `[training]` table all read.
//!
//! A [`Parameter`] names its key (the flag `--{key}` with `-` for `_`, the
//! sweep key, the Python keyword), its short name (the paper's symbol in
//! ASCII: the URL hash key, the name in a sweep configuration's key) and
//! other accepted names, its symbol and unit as reports
//! write them, its domain with the reason for its bound ([`Range`]), the
//! [`MethodConfig`] field it sets, and how it reads and writes a [`Setup`].
//! [`PARAMETERS`] lists them; adding a parameter is one entry there.
//!
//! Symbols (the paper's): β the temperature of the weights of
//! Eq. (distribution_optimality_variable), here as a multiple of sd(R)
//! (`docs/decisions.md` §20); σ the half-width of the demonstrators' uniform
//! noise; α the multiplier on the estimated Σ of Eq. (loss_dart); K the
//! iterations and E the episodes per iteration of Alg. 1.

use std::fmt;

use crate::alg1::MethodConfig;
use crate::registry::TaskKind;

/// One value of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A real number (β, σ, α).
    Real(f64),
    /// A whole number (K, E, epochs, tests).
    Count(u64),
}

impl Value {
    /// The value as a real number (a count converts exactly up to 2^53).
    pub fn real(self) -> f64 {
        match self {
            Value::Real(x) => x,
            Value::Count(n) => n as f64,
        }
    }

    /// The value as a count (a real truncates; parsing never makes one:
    /// [`Parameter::value`] keeps each parameter's kind).
    pub fn count(self) -> usize {
        match self {
            Value::Count(n) => usize::try_from(n).unwrap_or(usize::MAX),
            Value::Real(x) => x as usize,
        }
    }
}

impl fmt::Display for Value {
    /// The shortest text that reads back to the value (`1`, `0.15`,
    /// `1e-5`): what configuration keys, tables and links show.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Value::Real(v) => {
                let s = format!("{v:?}");
                f.write_str(s.strip_suffix(".0").unwrap_or(&s))
            }
            Value::Count(n) => write!(f, "{n}"),
        }
    }
}

impl serde::Serialize for Value {
    /// A real as a JSON float (`1.0`), a count as an integer.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Value::Real(x) => s.serialize_f64(x),
            Value::Count(n) => s.serialize_u64(n),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Value {
    /// An integer ≥ 0 as a count, any other number as a real (a parameter
    /// converts it to its kind, or refuses it: [`Parameter::check`]).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = Value;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_u64<E>(self, n: u64) -> Result<Value, E> {
                Ok(Value::Count(n))
            }
            fn visit_i64<E>(self, n: i64) -> Result<Value, E> {
                Ok(u64::try_from(n).map_or(Value::Real(n as f64), Value::Count))
            }
            fn visit_f64<E>(self, x: f64) -> Result<Value, E> {
                Ok(Value::Real(x))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// Whether a parameter takes real or whole numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Any real number in the range.
    Real,
    /// A whole number in the range.
    Count,
}

/// A number in `[min, max]` (or `(min, max]` when `min_exclusive`), with
/// why the upper bound is there: the domain of a parameter or of any
/// number a command or a configuration file takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: f64,
    pub min_exclusive: bool,
    pub max: f64,
    /// Why the upper bound is there (part of the error message).
    pub why: &'static str,
    pub unit: &'static str,
}

/// A number outside its [`Range`], or text that is not one.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RangeError {
    /// Text that does not parse as a number.
    #[error("{0:?} is not a number")]
    NotANumber(String),
    /// Text that does not parse as a whole number ≥ 0.
    #[error("{0:?} is not a whole number ≥ 0")]
    NotWhole(String),
    /// NaN or an infinity.
    #[error("{value} is not a finite number; expected one in {range}")]
    NotFinite { value: f64, range: String },
    /// Below the range.
    #[error("{value} is out of range: {what} {min} (range {range})")]
    Low { value: String, what: &'static str, min: String, range: String },
    /// Above the range; says why the bound is there.
    #[error("{value} is out of range: at most {max}, {why} (range {range})")]
    High { value: String, max: String, why: &'static str, range: String },
    /// A count that does not fit this machine's `usize`.
    #[error("{0} does not fit this machine's usize")]
    Usize(u64),
}

/// A number as messages write it: plain (`0.45`, `-1`), or with an exponent
/// when plain would be a wall of digits (`1e308`, `5e-7`).
pub fn number_text(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-5..1e16).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

impl Range {
    /// A whole-number range `[min, max]`.
    pub const fn count(min: u64, max: u64, why: &'static str) -> Self {
        Range { min: min as f64, min_exclusive: false, max: max as f64, why, unit: "" }
    }

    fn unit_text(&self) -> String {
        if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) }
    }

    /// The range as messages write it: `(0, 1000000000000]`, `[0, 2] m`.
    pub fn text(&self) -> String {
        let open = if self.min_exclusive { "(" } else { "[" };
        format!("{open}{}, {}]{}", self.min, self.max, self.unit_text())
    }

    /// `v` if it lies in the range.
    pub fn check(&self, v: f64) -> Result<f64, RangeError> {
        let u = self.unit_text();
        if !v.is_finite() {
            return Err(RangeError::NotFinite { value: v, range: self.text() });
        }
        let low = if self.min_exclusive { v <= self.min } else { v < self.min };
        if low {
            let what = if self.min_exclusive { "must be greater than" } else { "must be at least" };
            return Err(RangeError::Low {
                value: number_text(v),
                what,
                min: format!("{}{u}", self.min),
                range: self.text(),
            });
        }
        if v > self.max {
            return Err(RangeError::High {
                value: number_text(v),
                max: format!("{}{u}", self.max),
                why: self.why,
                range: self.text(),
            });
        }
        Ok(v)
    }

    /// Parse a real number and check it.
    pub fn parse(&self, s: &str) -> Result<f64, RangeError> {
        let v: f64 = s.trim().parse().map_err(|_| RangeError::NotANumber(s.to_string()))?;
        self.check(v)
    }

    /// Parse a whole number and check it.
    pub fn parse_count(&self, s: &str) -> Result<u64, RangeError> {
        let v: u64 = s.trim().parse().map_err(|_| RangeError::NotWhole(s.to_string()))?;
        self.check_count(v)
    }

    /// `v` if it lies in the range (a whole number).
    pub fn check_count(&self, v: u64) -> Result<u64, RangeError> {
        let (min, max) = (self.min as u64, self.max as u64);
        let range = format!("[{min}, {max}]");
        if v < min {
            return Err(RangeError::Low { value: v.to_string(), what: "at least", min: min.to_string(), range });
        }
        if v > max {
            return Err(RangeError::High { value: v.to_string(), max: max.to_string(), why: self.why, range });
        }
        Ok(v)
    }
}

/// A count as a `usize`.
pub fn to_usize(v: u64) -> Result<usize, RangeError> {
    usize::try_from(v).map_err(|_| RangeError::Usize(v))
}

/// Everything the protocol parameters set for one run: Alg. 1's
/// configuration and the demonstration noise σ of its scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Setup {
    /// The task (its defaults fill what no parameter sets).
    pub task: TaskKind,
    /// Alg. 1's configuration.
    pub config: MethodConfig,
    /// σ (m) when it is not the task's default
    /// ([`TaskKind::scenario_with_noise`]).
    pub demonstration_noise: Option<f64>,
}

impl Setup {
    /// The task's protocol defaults ([`MethodConfig::for_task`], its σ).
    pub fn for_task(task: TaskKind) -> Self {
        Self { task, config: MethodConfig::for_task(&task.info().defaults), demonstration_noise: None }
    }

    /// σ (m): the one set, else the task's.
    pub fn noise(&self) -> f64 {
        self.demonstration_noise.unwrap_or_else(|| self.task.demonstration_noise())
    }
}

/// One protocol parameter. Two parameters are the same when their keys are.
#[derive(Clone, Copy)]
pub struct Parameter {
    /// The key: the sweep's `[grid]` key, the Python keyword, and with `-`
    /// for `_` the command line's flag ([`Parameter::flag`]).
    pub key: &'static str,
    /// The command line's flag without the dashes (`demonstration-noise`).
    pub flag: &'static str,
    /// The short ASCII name (the paper's symbol where it has one: `beta`,
    /// `K`): the URL hash's key and the name in a sweep configuration's key.
    pub short: &'static str,
    /// Other names accepted wherever the key is (besides the flag and the
    /// short name: e.g. Python's `episodes_per_iteration`).
    pub aliases: &'static [&'static str],
    /// The paper's symbol as reports write it (`σ`, `β/sd(R)`), or the key.
    pub symbol: &'static str,
    /// What it is, one line: the flag's help.
    pub help: &'static str,
    /// Real or whole numbers.
    pub kind: Kind,
    /// Its domain, with the reason for the bound and the unit.
    pub range: Range,
    /// The field of [`MethodConfig`] it sets, as its serde path (the robot
    /// bridge's `[training]` key); `None` for a parameter of the scenario.
    pub field: Option<&'static str>,
    /// Its value in a setup.
    pub get: fn(&Setup) -> Value,
    /// Set it in a setup (the value is in the range).
    pub set: fn(&mut Setup, Value),
}

impl PartialEq for Parameter {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}

impl fmt::Debug for Parameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Parameter").field("key", &self.key).finish_non_exhaustive()
    }
}

impl fmt::Display for Parameter {
    /// `temperature (β/sd(R))`, or the key when the symbol is the key.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.symbol == self.key { f.write_str(self.key) } else { write!(f, "{} ({})", self.key, self.symbol) }
    }
}

impl Parameter {
    /// ` m` for a parameter with a unit, nothing otherwise.
    pub fn unit(&self) -> String {
        if self.range.unit.is_empty() { String::new() } else { format!(" {}", self.range.unit) }
    }

    /// Whether `name` is its key, flag or one of its aliases.
    pub fn is_named(&self, name: &str) -> bool {
        name == self.key || name == self.flag || name == self.short || self.aliases.contains(&name)
    }

    /// A number of this parameter's kind, checked against its range (−0 is 0).
    pub fn value(&self, x: f64) -> Result<Value, RangeError> {
        match self.kind {
            Kind::Real => self.range.check(x).map(|x| Value::Real(x + 0.0)),
            Kind::Count if x.fract() == 0.0 && x >= 0.0 && x <= u64::MAX as f64 => {
                self.range.check_count(x as u64).map(Value::Count)
            }
            Kind::Count => Err(RangeError::NotWhole(number_text(x))),
        }
    }

    /// A value of the right kind, checked against the range.
    pub fn check(&self, v: Value) -> Result<Value, RangeError> {
        match (self.kind, v) {
            (Kind::Count, Value::Count(n)) => self.range.check_count(n).map(Value::Count),
            (_, v) => self.value(v.real()),
        }
    }

    /// Parse text (a flag's, a link's) into a checked value.
    pub fn parse(&self, s: &str) -> Result<Value, RangeError> {
        match self.kind {
            Kind::Real => self.range.parse(s).map(|x| Value::Real(x + 0.0)),
            Kind::Count => self.range.parse_count(s).map(Value::Count),
        }
    }

    /// The help line with the domain: what the flag's help shows.
    pub fn help_text(&self) -> String {
        format!("{} Range {}.", self.help, self.range.text())
    }
}

/// The parameter named `name` (key, flag or alias) in `registry`.
pub fn find<'a>(registry: &[&'a Parameter], name: &str) -> Option<&'a Parameter> {
    registry.iter().copied().find(|p| p.is_named(name))
}

/// β, the temperature value of the weights of Eq. (distribution_optimality_variable):
/// `config.temperature`, a multiple of sd(R) under the default rule.
pub const TEMPERATURE: Parameter = Parameter {
    key: "temperature",
    flag: "temperature",
    short: "beta",
    aliases: &[],
    symbol: "β/sd(R)",
    help: "Temperature of the weights: β as a multiple of sd(R), the spread of the achievements in scope (default 1, \
           docs/decisions.md §20).",
    kind: Kind::Real,
    range: Range { min: 0.0, min_exclusive: true, max: 1e12, why: "beyond it every weight is the same", unit: "" },
    field: Some("temperature"),
    get: |s| Value::Real(s.config.temperature),
    set: |s, v| s.config.temperature = v.real(),
};

/// σ, the half-width of the demonstrators' uniform noise (m): the
/// scenario's ([`TaskKind::scenario_with_noise`]), not Alg. 1's.
pub const DEMONSTRATION_NOISE: Parameter = Parameter {
    key: "demonstration_noise",
    flag: "demonstration-noise",
    short: "sigma",
    aliases: &[],
    symbol: "σ",
    help: "Demonstration noise σ in m: the paper's U(−σ, σ) on the excavation's support points, the reaching's aim \
           (default: the task's, 0.3 and 0.1).",
    kind: Kind::Real,
    range: Range {
        min: 0.0,
        min_exclusive: false,
        max: 2.0,
        why: "beyond the scale of both tasks' workspaces (the paper's σ is 0.3 m)",
        unit: "m",
    },
    field: None,
    get: |s| Value::Real(s.noise()),
    set: |s, v| s.demonstration_noise = Some(v.real()),
};

/// α, DART's multiplier on the estimated Σ of Eq. (loss_dart):
/// `config.disturbance_scale`.
pub const DISTURBANCE_SCALE: Parameter = Parameter {
    key: "disturbance_scale",
    flag: "disturbance-scale",
    short: "alpha",
    aliases: &[],
    symbol: "α",
    help: "Multiplier α on the estimated Σ (DART's α; default 1).",
    kind: Kind::Real,
    range: Range {
        min: 0.0,
        min_exclusive: false,
        max: 1000.0,
        why: "a thousand times the estimated noise is no longer a disturbance",
        unit: "",
    },
    field: Some("disturbance_scale"),
    get: |s| Value::Real(s.config.disturbance_scale),
    set: |s, v| s.config.disturbance_scale = v.real(),
};

/// K, the iterations of Alg. 1: `config.iterations`.
pub const ITERATIONS: Parameter = Parameter {
    key: "iterations",
    flag: "iterations",
    short: "K",
    aliases: &["k"],
    symbol: "K",
    help: "Iterations K of Alg. 1 (paper: 10).",
    kind: Kind::Count,
    range: Range::count(1, 1000, "a hundred times the paper's 10 (the run would not end)"),
    field: Some("iterations"),
    get: |s| Value::Count(s.config.iterations as u64),
    set: |s, v| s.config.iterations = v.count(),
};

/// E, the episodes collected per iteration: `config.episodes_per_iteration`.
pub const EPISODES: Parameter = Parameter {
    key: "episodes",
    flag: "episodes",
    short: "E",
    aliases: &["e", "episodes_per_iteration"],
    symbol: "E",
    help: "Episodes per iteration E (paper: 2, one per demonstrator).",
    kind: Kind::Count,
    range: Range::count(1, 1000, "hundreds of times the paper's 2"),
    field: Some("episodes_per_iteration"),
    get: |s| Value::Count(s.config.episodes_per_iteration as u64),
    set: |s, v| s.config.episodes_per_iteration = v.count(),
};

/// The training epochs of each policy update, Eq. (rw_dart_policy):
/// `config.policy.epochs`.
pub const EPOCHS: Parameter = Parameter {
    key: "epochs",
    flag: "epochs",
    short: "epochs",
    aliases: &[],
    symbol: "epochs",
    help: "Training epochs per iteration (default 100).",
    kind: Kind::Count,
    range: Range::count(1, 100_000, "a thousand times the default of 100 (training would not end)"),
    field: Some("policy.epochs"),
    get: |s| Value::Count(s.config.policy.epochs as u64),
    set: |s, v| s.config.policy.epochs = v.count(),
};

/// The test episodes of each iteration's policy: `config.tests_per_iteration`.
pub const TESTS: Parameter = Parameter {
    key: "tests",
    flag: "tests",
    short: "tests",
    aliases: &["tests_per_iteration"],
    symbol: "tests",
    help: "Test episodes per iteration (paper: 3).",
    kind: Kind::Count,
    range: Range::count(1, 1000, "hundreds of times the paper's 3"),
    field: Some("tests_per_iteration"),
    get: |s| Value::Count(s.config.tests_per_iteration as u64),
    set: |s, v| s.config.tests_per_iteration = v.count(),
};

/// A parameter shaped like the registry's entries but not in it: the
/// policy's minibatch size (`config.policy.batch_size`). The tests of the
/// registry's readers (the CLI's flags, sweeps, the app's links) add it to
/// [`PARAMETERS`] to see that one entry reaches each of them.
pub const UNLISTED_BATCH_SIZE: Parameter = Parameter {
    key: "batch_size",
    flag: "batch-size",
    short: "B",
    aliases: &[],
    symbol: "B",
    help: "Minibatch size of the policy update.",
    kind: Kind::Count,
    range: Range::count(1, 4096, "larger than any demonstration set here"),
    field: Some("policy.batch_size"),
    get: |s| Value::Count(s.config.policy.batch_size as u64),
    set: |s, v| s.config.policy.batch_size = v.count(),
};

/// Every protocol parameter, in the order sweeps expand them and
/// configuration keys and links list them.
pub const PARAMETERS: [&Parameter; 7] =
    [&TEMPERATURE, &DEMONSTRATION_NOISE, &DISTURBANCE_SCALE, &ITERATIONS, &EPISODES, &EPOCHS, &TESTS];

/// Values given for some parameters, in the order given (at most one per
/// parameter: a later one replaces an earlier), applied on a task's
/// defaults by [`Values::apply`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Values(Vec<(&'static Parameter, Value)>);

impl Values {
    /// No value given: the task's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// These values with `p` set to `v` (a value of the wrong kind converts).
    pub fn with(mut self, p: &'static Parameter, v: impl Into<Value>) -> Self {
        self.set(p, v.into());
        self
    }

    /// Set `p` to `v`, replacing a value given before.
    pub fn set(&mut self, p: &'static Parameter, v: Value) {
        // A count given for a real parameter is that real; a real given for
        // a count stays as given, so that the check refuses a fraction
        // instead of truncating it here.
        let v = match (p.kind, v) {
            (Kind::Real, v) => Value::Real(v.real()),
            (Kind::Count, v) => v,
        };
        match self.0.iter_mut().find(|(q, _)| q == &p) {
            Some(slot) => slot.1 = v,
            None => self.0.push((p, v)),
        }
    }

    /// The value given for `p`.
    pub fn get(&self, p: &Parameter) -> Option<Value> {
        self.0.iter().find(|(q, _)| *q == p).map(|(_, v)| *v)
    }

    /// Forget the value given for `p`.
    pub fn remove(&mut self, p: &Parameter) {
        self.0.retain(|(q, _)| *q != p);
    }

    /// The values given, in the order given.
    pub fn iter(&self) -> impl Iterator<Item = (&'static Parameter, Value)> + '_ {
        self.0.iter().copied()
    }

    /// Whether no value is given.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Check every value against its parameter's range; the error names it.
    pub fn check(&self) -> Result<(), ParameterError> {
        self.checked().map(drop)
    }

    /// Every value as its parameter's check returns it, or the first refused.
    fn checked(&self) -> Result<Vec<(&'static Parameter, Value)>, ParameterError> {
        self.iter()
            .map(|(p, v)| p.check(v).map(|v| (p, v)).map_err(|source| ParameterError { key: p.key, source }))
            .collect()
    }

    /// Check every value, then set each, as checked (−0 is 0, a whole real
    /// of a count its count), in `setup`; nothing is set if one is refused.
    pub fn apply(&self, setup: &mut Setup) -> Result<(), ParameterError> {
        for (p, v) in self.checked()? {
            (p.set)(setup, v);
        }
        Ok(())
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::Real(x)
    }
}

impl From<u64> for Value {
    fn from(n: u64) -> Self {
        Value::Count(n)
    }
}

impl From<usize> for Value {
    fn from(n: usize) -> Self {
        Value::Count(n as u64)
    }
}

impl From<i32> for Value {
    /// A literal count (negative values become 0, which no count's range admits).
    fn from(n: i32) -> Self {
        Value::Count(u64::try_from(n).unwrap_or(0))
    }
}

/// A parameter's value outside its domain, named by its key.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{key}: {source}")]
pub struct ParameterError {
    /// [`Parameter::key`].
    pub key: &'static str,
    /// What is wrong with the value.
    pub source: RangeError,
}

/// Check each registry parameter of a configuration against its range
/// (the robot bridge's `[training]` table): the error names the
/// parameter by its [`Parameter::field`] (`policy.epochs`).
pub fn check_config(config: &MethodConfig) -> Result<(), ParameterError> {
    let setup = Setup { task: TaskKind::ALL[0], config: config.clone(), demonstration_noise: Some(0.0) };
    for p in PARAMETERS {
        if let Some(field) = p.field {
            p.check((p.get)(&setup)).map_err(|source| ParameterError { key: field, source })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_has_its_own_key_flag_and_aliases() {
        let mut names: Vec<&str> = Vec::new();
        for p in PARAMETERS {
            assert_eq!(p.flag, p.key.replace('_', "-"), "{p}");
            let mut own: Vec<&str> = [p.key, p.flag, p.short].into_iter().chain(p.aliases.iter().copied()).collect();
            own.sort();
            own.dedup();
            for name in own {
                assert!(!names.contains(&name), "{name} names two parameters");
                names.push(name);
            }
            assert!(p.short.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'), "{p}: a URL and file name");
            assert!(find(&PARAMETERS, p.flag) == Some(p));
        }
    }

    #[test]
    fn each_parameter_reads_back_what_it_sets_and_touches_nothing_else() {
        for &task in TaskKind::ALL {
            for p in PARAMETERS {
                let base = Setup::for_task(task);
                let mut s = base.clone();
                let v = p.value(if p.kind == Kind::Count { 7.0 } else { 0.25 }).unwrap();
                (p.set)(&mut s, v);
                assert_eq!((p.get)(&s), v, "{p}");
                for q in PARAMETERS.into_iter().filter(|q| *q != p) {
                    assert_eq!((q.get)(&s), (q.get)(&base), "setting {p} changed {q}");
                }
            }
        }
    }

    #[test]
    fn every_default_lies_in_its_parameters_domain() {
        for &task in TaskKind::ALL {
            let s = Setup::for_task(task);
            for p in PARAMETERS {
                assert_eq!(p.check((p.get)(&s)), Ok((p.get)(&s)), "{task} {p}");
            }
        }
    }

    #[test]
    fn values_outside_the_domain_are_refused_with_the_reason() {
        assert!(TEMPERATURE.parse("0").is_err() && TEMPERATURE.parse("-1").is_err());
        assert!(TEMPERATURE.parse("inf").unwrap_err().to_string().contains("not a finite number"));
        assert!(TEMPERATURE.parse("1e13").unwrap_err().to_string().contains("every weight is the same"));
        assert_eq!(DEMONSTRATION_NOISE.parse("-0"), Ok(Value::Real(0.0)));
        assert!(DEMONSTRATION_NOISE.parse("-0").unwrap().real().is_sign_positive());
        assert!(ITERATIONS.parse("0").unwrap_err().to_string().contains("at least 1"));
        assert!(ITERATIONS.parse("1e3").is_err(), "not a whole number");
        assert!(ITERATIONS.value(2.5).is_err() && ITERATIONS.value(-1.0).is_err());
        assert_eq!(ITERATIONS.value(3.0), Ok(Value::Count(3)));
        assert!(EPOCHS.check(Value::Count(u64::MAX)).unwrap_err().to_string().contains("training would not end"));
        let fraction = Values::new().with(&ITERATIONS, 2.5).apply(&mut Setup::for_task(TaskKind::Reaching));
        assert!(fraction.unwrap_err().to_string().starts_with("iterations: \"2.5\" is not a whole number"));
        let e = Values::new().with(&DISTURBANCE_SCALE, f64::NAN).check().unwrap_err();
        assert!(e.to_string().starts_with("disturbance_scale: NaN is not a finite number"), "{e}");
    }

    #[test]
    fn values_apply_on_the_tasks_defaults_and_a_later_value_replaces_an_earlier() {
        let mut s = Setup::for_task(TaskKind::Reaching);
        let v = Values::new().with(&ITERATIONS, 3).with(&DEMONSTRATION_NOISE, 0.2).with(&ITERATIONS, 4);
        v.apply(&mut s).unwrap();
        assert_eq!((s.config.iterations, s.demonstration_noise), (4, Some(0.2)));
        assert_eq!(v.iter().count(), 2);
        let defaults = Setup::for_task(TaskKind::Reaching);
        assert_eq!(s.config.policy, defaults.config.policy);
    }

    #[test]
    fn a_configurations_out_of_range_field_is_named_by_its_path() {
        let mut c = Setup::for_task(TaskKind::Reaching).config;
        assert_eq!(check_config(&c), Ok(()));
        c.policy.epochs = 0;
        assert!(check_config(&c).unwrap_err().to_string().starts_with("policy.epochs: 0 is out of range"));
    }
}
