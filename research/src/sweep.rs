//! Sweeps as data: a grid of protocol parameters, its configurations, and
//! the report across them.
//!
//! A [`SweepSpec`] is what a sweep file says (the CLI parses it from TOML;
//! this crate only sees the serde structs): the task, methods, seeds and a
//! [`Grid`] of values per parameter. [`Sweep::new`] checks it and expands
//! the grid into [`Configuration`]s — the Cartesian product of the lists, in
//! [`Parameter::ALL`] order with the last parameter varying fastest and each
//! list in the file's order — each one [`Protocol`] with a stable key
//! ([`Configuration::key`]: the swept parameters only, e.g.
//! `alpha=2_sigma=0.15`). The job grid of a sweep is configuration ×
//! method × seed ([`Sweep::jobs`], configuration by configuration, each
//! configuration's jobs in [`Protocol::jobs`] order), so shards
//! ([`crate::Shard`]) slice it round robin like a single protocol's.
//!
//! Each configuration's report is [`crate::report`] of its outputs, the same
//! files one `tawdi reproduce` of that configuration writes; across them
//! [`summary_files`] writes `sweep.json` ([`SweepSummary`]) and the top
//! `results.md` ([`sweep_markdown`]).

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Deserializer, Serialize};
use tawdi::TaskKind;
use tawdi::alg1::Method;
use tawdi::experiment::Results;
use tawdi::stats::Summary;

use crate::findings::{Verdict, findings};
use crate::markdown::{iteration_header, row, summary_table};
use crate::protocol::{Job, JobOutput, Overrides, Protocol, ProtocolError};
use crate::{Report, report};

/// The most jobs (configurations × methods × seeds) one sweep may hold.
pub const MAX_JOBS: usize = 10_000;
/// The seeds of a sweep that does not say (as `tawdi reproduce --seeds`).
pub const DEFAULT_SEEDS: u64 = 10;
/// The `format` of `sweep.json`.
pub const FORMAT: &str = "tawdi-sweep";
/// The `version` of the `sweep.json` format this code writes.
pub const VERSION: u32 = 1;
/// The key of the one configuration of a sweep that sweeps nothing.
pub const SINGLE_KEY: &str = "single";

/// A sweep file: the task, methods, seeds and the grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The task.
    pub task: TaskKind,
    /// The methods (paper names; the ASCII spellings of `--methods` are
    /// accepted); absent means all ([`Method::ALL`]).
    #[serde(default, deserialize_with = "methods", skip_serializing_if = "Option::is_none")]
    pub methods: Option<Vec<Method>>,
    /// How many seeds ([`DEFAULT_SEEDS`] when absent).
    #[serde(default = "default_seeds")]
    pub seeds: u64,
    /// The first seed (0 when absent): the seeds are `first_seed .. first_seed + seeds`.
    #[serde(default)]
    pub first_seed: u64,
    /// The values of each swept parameter.
    #[serde(default)]
    pub grid: Grid,
}

fn default_seeds() -> u64 {
    DEFAULT_SEEDS
}

/// Method names through [`Method::from_name`] (the spellings `--methods` takes).
fn methods<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<Method>>, D::Error> {
    let names: Vec<String> = Vec::deserialize(d)?;
    names.iter().map(|n| n.parse::<Method>().map_err(serde::de::Error::custom)).collect::<Result<Vec<_>, _>>().map(Some)
}

/// The values of each parameter; a parameter left out takes the task's
/// default. The paper's symbols are accepted as keys too (`beta`, `sigma`,
/// `alpha`, `K`, `E`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// The temperature value of the weights (β as a multiple of sd(R) under
    /// the default rule, docs/decisions.md §20).
    #[serde(default, alias = "beta", skip_serializing_if = "Option::is_none")]
    pub temperature: Option<Vec<f64>>,
    /// Demonstration noise σ (m; [`TaskKind::scenario_with_noise`]).
    #[serde(default, alias = "sigma", skip_serializing_if = "Option::is_none")]
    pub demonstration_noise: Option<Vec<f64>>,
    /// Multiplier α on the estimated Σ.
    #[serde(default, alias = "alpha", skip_serializing_if = "Option::is_none")]
    pub disturbance_scale: Option<Vec<f64>>,
    /// Iterations K.
    #[serde(default, alias = "K", skip_serializing_if = "Option::is_none")]
    pub iterations: Option<Vec<u64>>,
    /// Episodes per iteration E.
    #[serde(default, alias = "E", skip_serializing_if = "Option::is_none")]
    pub episodes: Option<Vec<u64>>,
    /// Training epochs per policy update.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epochs: Option<Vec<u64>>,
    /// Test episodes per iteration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tests: Option<Vec<u64>>,
}

/// A parameter a sweep can vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Parameter {
    /// β, `temperature` (`beta`).
    Temperature,
    /// σ, `demonstration_noise` (`sigma`).
    DemonstrationNoise,
    /// α, `disturbance_scale` (`alpha`).
    DisturbanceScale,
    /// K, `iterations` (`K`).
    Iterations,
    /// E, `episodes` (`E`).
    Episodes,
    /// `epochs`.
    Epochs,
    /// `tests`.
    Tests,
}

impl Parameter {
    /// Every parameter, in expansion and key order.
    pub const ALL: [Parameter; 7] = [
        Parameter::Temperature,
        Parameter::DemonstrationNoise,
        Parameter::DisturbanceScale,
        Parameter::Iterations,
        Parameter::Episodes,
        Parameter::Epochs,
        Parameter::Tests,
    ];

    /// Its key in the `[grid]` table.
    pub fn key(self) -> &'static str {
        match self {
            Parameter::Temperature => "temperature",
            Parameter::DemonstrationNoise => "demonstration_noise",
            Parameter::DisturbanceScale => "disturbance_scale",
            Parameter::Iterations => "iterations",
            Parameter::Episodes => "episodes",
            Parameter::Epochs => "epochs",
            Parameter::Tests => "tests",
        }
    }

    /// Its name in a configuration key (ASCII, filesystem-safe).
    pub fn short(self) -> &'static str {
        match self {
            Parameter::Temperature => "beta",
            Parameter::DemonstrationNoise => "sigma",
            Parameter::DisturbanceScale => "alpha",
            Parameter::Iterations => "K",
            Parameter::Episodes => "E",
            Parameter::Epochs => "epochs",
            Parameter::Tests => "tests",
        }
    }

    /// The paper's symbol (`σ`, `α`, `K`, `E`; the temperature is written
    /// `β/sd(R)`, the multiple of the achievements' spread the default rule
    /// takes, docs/decisions.md §20) or the name.
    pub fn symbol(self) -> &'static str {
        match self {
            Parameter::Temperature => "β/sd(R)",
            Parameter::DemonstrationNoise => "σ",
            Parameter::DisturbanceScale => "α",
            Parameter::Iterations => "K",
            Parameter::Episodes => "E",
            Parameter::Epochs => "epochs",
            Parameter::Tests => "tests",
        }
    }
}

impl Parameter {
    /// ` m` for σ, nothing for the others.
    pub fn unit(self) -> &'static str {
        if self == Parameter::DemonstrationNoise { " m" } else { "" }
    }
}

impl fmt::Display for Parameter {
    /// `grid.temperature (β/sd(R))`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.symbol() == self.key() {
            write!(f, "grid.{}", self.key())
        } else {
            write!(f, "grid.{} ({})", self.key(), self.symbol())
        }
    }
}

/// One value of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// β, σ, α.
    Real(f64),
    /// K, E, epochs, tests.
    Count(u64),
}

impl fmt::Display for Value {
    /// The shortest text that reads back to the value (`1`, `0.15`,
    /// `1e-5`): what configuration keys and tables show.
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

/// Why a sweep file is not a sweep.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// A list with no values (`methods` or a grid key).
    #[error("`{0}` is an empty list: give at least one value, or leave the key out for the default")]
    EmptyList(String),
    /// A value listed twice (two configurations would be the same).
    #[error("`{key}` lists {value} more than once")]
    Duplicate { key: String, value: String },
    /// A value outside its parameter's domain.
    #[error("`{key}` value {value} is out of its domain: {reason}")]
    OutOfDomain { key: String, value: String, reason: String },
    /// No seeds, or seeds beyond `u64::MAX`.
    #[error("seeds = {seeds} from first_seed = {first_seed}: {reason}")]
    Seeds { seeds: u64, first_seed: u64, reason: String },
    /// More than [`MAX_JOBS`] runs (counts as text: they may not fit a `usize`).
    #[error(
        "the sweep is {configurations} configuration(s) × {methods} method(s) × {seeds} seed(s) = {jobs} runs, more than \
         the {max} one sweep may hold: split it into several sweep files",
        max = MAX_JOBS
    )]
    TooLarge { configurations: String, methods: usize, seeds: u64, jobs: String },
}

/// Every parameter's value in one configuration (the defaults included).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// β.
    pub temperature: f64,
    /// σ (m).
    pub demonstration_noise: f64,
    /// α.
    pub disturbance_scale: f64,
    /// K.
    pub iterations: usize,
    /// E.
    pub episodes: usize,
    /// Training epochs per policy update.
    pub epochs: usize,
    /// Test episodes per iteration.
    pub tests: usize,
}

impl Parameters {
    /// The parameters `protocol` runs with.
    pub fn of(protocol: &Protocol) -> Self {
        let c = &protocol.config;
        Self {
            temperature: c.temperature,
            demonstration_noise: protocol.demonstration_noise.unwrap_or_else(|| protocol.task.demonstration_noise()),
            disturbance_scale: c.disturbance_scale,
            iterations: c.iterations,
            episodes: c.episodes_per_iteration,
            epochs: c.policy.epochs,
            tests: c.tests_per_iteration,
        }
    }

    /// The value of `p`.
    pub fn get(&self, p: Parameter) -> Value {
        let count = |n: usize| Value::Count(n as u64);
        match p {
            Parameter::Temperature => Value::Real(self.temperature),
            Parameter::DemonstrationNoise => Value::Real(self.demonstration_noise),
            Parameter::DisturbanceScale => Value::Real(self.disturbance_scale),
            Parameter::Iterations => count(self.iterations),
            Parameter::Episodes => count(self.episodes),
            Parameter::Epochs => count(self.epochs),
            Parameter::Tests => count(self.tests),
        }
    }
}

/// One point of the grid: its key, parameters and protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// `name=value` of each swept parameter (more than one value in the
    /// grid), `_`-separated in [`Parameter::ALL`] order, e.g.
    /// `beta=0.5_alpha=2`; [`SINGLE_KEY`] when nothing is swept. ASCII
    /// letters, digits, `=`, `_`, `.`, `-` (exponents, `1e-5`) only.
    pub key: String,
    /// Every parameter's value, defaults included.
    pub parameters: Parameters,
    /// The protocol this configuration runs.
    pub protocol: Protocol,
}

/// A checked sweep: the file and its configurations in grid order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The sweep file's contents.
    pub spec: SweepSpec,
    /// The configurations, in grid order.
    pub configurations: Vec<Configuration>,
}

/// One run of a sweep: a job of one configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SweepJob {
    /// Index into [`Sweep::configurations`].
    pub configuration: usize,
    /// The (method, seed) job of that configuration's protocol.
    pub job: Job,
}

/// A finished run of a sweep: its configuration's key and its output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepOutput {
    /// [`Configuration::key`].
    pub configuration: String,
    /// What the report needs of the run.
    pub output: JobOutput,
}

impl Grid {
    /// The values listed for `p` (`None`: not in the file).
    pub fn values(&self, p: Parameter) -> Option<Vec<Value>> {
        let reals = |v: &Option<Vec<f64>>| v.as_ref().map(|v| v.iter().map(|x| Value::Real(*x)).collect());
        let counts = |v: &Option<Vec<u64>>| v.as_ref().map(|v| v.iter().map(|x| Value::Count(*x)).collect());
        match p {
            Parameter::Temperature => reals(&self.temperature),
            Parameter::DemonstrationNoise => reals(&self.demonstration_noise),
            Parameter::DisturbanceScale => reals(&self.disturbance_scale),
            Parameter::Iterations => counts(&self.iterations),
            Parameter::Episodes => counts(&self.episodes),
            Parameter::Epochs => counts(&self.epochs),
            Parameter::Tests => counts(&self.tests),
        }
    }

    /// How many values `p` has (1 when not listed: the default).
    fn len(&self, p: Parameter) -> usize {
        match p {
            Parameter::Temperature => self.temperature.as_ref().map_or(1, Vec::len),
            Parameter::DemonstrationNoise => self.demonstration_noise.as_ref().map_or(1, Vec::len),
            Parameter::DisturbanceScale => self.disturbance_scale.as_ref().map_or(1, Vec::len),
            Parameter::Iterations => self.iterations.as_ref().map_or(1, Vec::len),
            Parameter::Episodes => self.episodes.as_ref().map_or(1, Vec::len),
            Parameter::Epochs => self.epochs.as_ref().map_or(1, Vec::len),
            Parameter::Tests => self.tests.as_ref().map_or(1, Vec::len),
        }
    }
}

/// `overrides` with `p` set to `v`.
fn set(overrides: &mut Overrides, p: Parameter, v: Value) {
    let count = |v: Value| match v {
        Value::Count(n) => usize::try_from(n).unwrap_or(usize::MAX),
        Value::Real(x) => x as usize,
    };
    let real = |v: Value| match v {
        Value::Real(x) => x,
        Value::Count(n) => n as f64,
    };
    match p {
        Parameter::Temperature => overrides.temperature = Some(real(v)),
        Parameter::DemonstrationNoise => overrides.demonstration_noise = Some(real(v)),
        Parameter::DisturbanceScale => overrides.disturbance_scale = Some(real(v)),
        Parameter::Iterations => overrides.iterations = Some(count(v)),
        Parameter::Episodes => overrides.episodes_per_iteration = Some(count(v)),
        Parameter::Epochs => overrides.epochs = Some(count(v)),
        Parameter::Tests => overrides.tests_per_iteration = Some(count(v)),
    }
}

/// A check of one value beyond the domain (e.g. the command line's upper
/// bounds): `Err(reason)` refuses it.
pub type Bounds<'a> = &'a dyn Fn(Parameter, Value) -> Result<(), String>;

impl Sweep {
    /// Check `spec` and expand its grid ([`Sweep::with_bounds`] without
    /// further bounds).
    pub fn new(spec: SweepSpec) -> Result<Self, SweepError> {
        Self::with_bounds(spec, &|_, _| Ok(()))
    }

    /// Check `spec` and expand its grid. In this order, so that nothing is
    /// sized by an unchecked number: empty lists, the seeds, the number of
    /// runs (≤ [`MAX_JOBS`]), duplicates, each value's domain (`bounds`,
    /// then [`Overrides::config`]'s and the counts' `≥ 1`).
    pub fn with_bounds(spec: SweepSpec, bounds: Bounds<'_>) -> Result<Self, SweepError> {
        if spec.methods.as_ref().is_some_and(Vec::is_empty) {
            return Err(SweepError::EmptyList("methods".into()));
        }
        for p in Parameter::ALL {
            if spec.grid.len(p) == 0 {
                return Err(SweepError::EmptyList(p.to_string()));
            }
        }
        let seeds_error = |reason: &str| SweepError::Seeds {
            seeds: spec.seeds,
            first_seed: spec.first_seed,
            reason: reason.to_string(),
        };
        if spec.seeds == 0 {
            return Err(seeds_error("at least one seed"));
        }
        if spec.first_seed.checked_add(spec.seeds - 1).is_none() {
            return Err(seeds_error("the last seed would be beyond 2^64 − 1"));
        }
        let methods = spec.methods.clone().unwrap_or_else(|| Method::ALL.to_vec());
        let configurations = Parameter::ALL.iter().try_fold(1usize, |n, p| n.checked_mul(spec.grid.len(*p)));
        let jobs = configurations
            .and_then(|c| c.checked_mul(methods.len()))
            .and_then(|j| usize::try_from(spec.seeds).ok().and_then(|s| j.checked_mul(s)));
        if jobs.is_none_or(|j| j > MAX_JOBS) {
            let text = |n: Option<usize>| n.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
            return Err(SweepError::TooLarge {
                configurations: text(configurations),
                methods: methods.len(),
                seeds: spec.seeds,
                jobs: text(jobs),
            });
        }
        for (i, m) in methods.iter().enumerate() {
            if methods[..i].contains(m) {
                return Err(SweepError::Duplicate { key: "methods".into(), value: m.name().into() });
            }
        }
        let mut lists: Vec<(Parameter, Vec<Value>)> = Vec::new();
        for p in Parameter::ALL {
            let Some(values) = spec.grid.values(p) else { continue };
            // −0 is 0 (the same protocol, and the key "0", not "-0").
            let values: Vec<Value> = values
                .into_iter()
                .map(|v| match v {
                    Value::Real(x) => Value::Real(x + 0.0),
                    c => c,
                })
                .collect();
            for (i, v) in values.iter().enumerate() {
                if values[..i].contains(v) {
                    return Err(SweepError::Duplicate { key: p.to_string(), value: v.to_string() });
                }
                let refuse =
                    |reason: String| SweepError::OutOfDomain { key: p.to_string(), value: v.to_string(), reason };
                bounds(p, *v).map_err(refuse)?;
                if matches!(v, Value::Count(0)) {
                    return Err(refuse("at least 1".into()));
                }
                let mut o = Overrides::default();
                set(&mut o, p, *v);
                Protocol::new(spec.task, &o, methods.clone(), Vec::new()).map_err(|e| refuse(e.to_string()))?;
            }
            lists.push((p, values));
        }
        let seeds: Vec<u64> = (spec.first_seed..=spec.first_seed + (spec.seeds - 1)).collect();
        let swept: Vec<Parameter> = lists.iter().filter(|(_, v)| v.len() > 1).map(|(p, _)| *p).collect();
        let mut points: Vec<Vec<(Parameter, Value)>> = vec![Vec::new()];
        for (p, values) in &lists {
            points = points
                .into_iter()
                .flat_map(|point| {
                    values.iter().map(move |v| {
                        let mut next = point.clone();
                        next.push((*p, *v));
                        next
                    })
                })
                .collect();
        }
        let mut out = Vec::with_capacity(points.len());
        for point in points {
            let mut o = Overrides::default();
            for &(p, v) in &point {
                set(&mut o, p, v);
            }
            let protocol =
                Protocol::new(spec.task, &o, methods.clone(), seeds.clone()).map_err(|e: ProtocolError| {
                    SweepError::OutOfDomain { key: "grid".into(), value: format!("{point:?}"), reason: e.to_string() }
                })?;
            let key = point
                .iter()
                .filter(|(p, _)| swept.contains(p))
                .map(|(p, v)| format!("{}={v}", p.short()))
                .collect::<Vec<_>>()
                .join("_");
            let key = if key.is_empty() { SINGLE_KEY.to_string() } else { key };
            out.push(Configuration { key, parameters: Parameters::of(&protocol), protocol });
        }
        Ok(Sweep { spec, configurations: out })
    }

    /// The parameters with more than one value, in [`Parameter::ALL`] order.
    pub fn swept(&self) -> Vec<Parameter> {
        Parameter::ALL.into_iter().filter(|p| self.spec.grid.len(*p) > 1).collect()
    }

    /// Every run: configuration by configuration, each configuration's
    /// jobs in [`Protocol::jobs`] order.
    pub fn jobs(&self) -> Vec<SweepJob> {
        self.configurations
            .iter()
            .enumerate()
            .flat_map(|(configuration, c)| {
                c.protocol.jobs().into_iter().map(move |job| SweepJob { configuration, job })
            })
            .collect()
    }

    /// Run one job ([`Protocol::run_output`] of its configuration).
    pub fn run_output(&self, job: SweepJob) -> SweepOutput {
        let c = &self.configurations[job.configuration];
        SweepOutput { configuration: c.key.clone(), output: c.protocol.run_output(job.job) }
    }

    /// The outputs of each configuration, in grid order (outputs of keys
    /// not in the sweep are dropped; [`crate::merge_sweep`] refuses them).
    pub fn group(&self, outputs: &[SweepOutput]) -> Vec<(&Configuration, Vec<JobOutput>)> {
        let mut by_key: BTreeMap<&str, Vec<JobOutput>> = BTreeMap::new();
        for o in outputs {
            by_key.entry(o.configuration.as_str()).or_default().push(o.output.clone());
        }
        self.configurations.iter().map(|c| (c, by_key.remove(c.key.as_str()).unwrap_or_default())).collect()
    }
}

/// A method's final achievements in one configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MethodSummary {
    /// The method.
    pub method: Method,
    /// Final-iteration test achievement over seeds (mean, 95 % interval).
    pub final_achievement: Summary,
    /// The last three iterations' test achievement over seeds.
    pub last_three_achievement: Summary,
}

/// A finding's verdicts in one configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FindingVerdicts {
    /// The finding's number in `results.md` (1-based, the paper's order).
    pub finding: usize,
    /// The claim, as that configuration's `results.md` states it.
    pub claim: String,
    /// The claim's own verdict (findings 3, 4).
    pub verdict: Option<Verdict>,
    /// The verdict of each comparison (finding 1: `"TAW-DI > DART°"`, …).
    pub comparisons: Vec<(String, Verdict)>,
}

/// One configuration in `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConfigurationSummary {
    /// [`Configuration::key`] (its folder's name).
    pub key: String,
    /// Every parameter's value.
    pub parameters: Parameters,
    /// Whether σ was set on the protocol (false: the task's default
    /// scenario, whose σ `parameters` names).
    pub demonstration_noise_set: bool,
    /// Each method's final achievements, in the sweep's method order.
    pub methods: Vec<MethodSummary>,
    /// The findings' verdicts (a finding whose methods did not run is left out).
    pub findings: Vec<FindingVerdicts>,
}

/// `sweep.json`: the sweep and each configuration's final numbers and verdicts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepSummary {
    /// [`FORMAT`].
    pub format: &'static str,
    /// [`VERSION`].
    pub version: u32,
    /// The sweep file's contents.
    pub sweep: SweepSpec,
    /// The swept parameters' grid keys.
    pub swept: Vec<&'static str>,
    /// The configurations, in grid order.
    pub configurations: Vec<ConfigurationSummary>,
}

impl SweepSummary {
    /// The summary of `sweep` from each configuration's results (grid order).
    pub fn new(sweep: &Sweep, results: &[&Results]) -> Self {
        let configurations = sweep
            .configurations
            .iter()
            .zip(results)
            .map(|(c, r)| ConfigurationSummary {
                key: c.key.clone(),
                parameters: c.parameters.clone(),
                demonstration_noise_set: c.protocol.demonstration_noise.is_some(),
                methods: c
                    .protocol
                    .methods
                    .iter()
                    .filter_map(|&m| {
                        r.method(m).map(|mr| MethodSummary {
                            method: m,
                            final_achievement: mr.final_achievement,
                            last_three_achievement: mr.last_three_achievement,
                        })
                    })
                    .collect(),
                findings: findings(r)
                    .into_iter()
                    .enumerate()
                    .map(|(i, f)| FindingVerdicts {
                        finding: i + 1,
                        comparisons: f.evidence.iter().filter_map(|e| Some((e.subject.clone()?, e.verdict?))).collect(),
                        claim: f.claim,
                        verdict: f.verdict,
                    })
                    .collect(),
            })
            .collect();
        SweepSummary {
            format: FORMAT,
            version: VERSION,
            sweep: sweep.spec.clone(),
            swept: sweep.swept().into_iter().map(Parameter::key).collect(),
            configurations,
        }
    }
}

/// The paper's findings as the across-configurations table names them (the
/// claims of [`crate::findings()`], without a configuration's own numbers).
pub const FINDING_CLAIMS: [&str; 4] = [
    "Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC",
    "DART°'s disturbance level keeps growing while TAW-DI's converges",
    "TAW-DI reaches the optimal demonstrator's level (within 10 %) in fewer iterations than DART*",
    "TAW-DI ends within 10 % of the optimal demonstrator",
];

/// The top `results.md` of a sweep: the protocol, the findings' verdicts
/// across configurations (rows = configurations, one column per verdict),
/// and one table per configuration ([`summary_table`], as each
/// configuration's own `results.md` shows it).
pub fn sweep_markdown(sweep: &Sweep, summary: &SweepSummary, results: &[&Results]) -> String {
    let swept = sweep.swept();
    let spec = &sweep.spec;
    let first = sweep.configurations.first();
    let mut md = format!(
        "# Sweep: {} task, {} configuration(s)\n\nGenerated by `tawdi reproduce --sweep` (or `tawdi merge` of its shards) \
         from each configuration's `results.json`, as is `sweep.json`; do not edit by hand.\n\n",
        spec.task,
        sweep.configurations.len()
    );
    if let Some(c) = first {
        let p = &c.protocol;
        md.push_str(&format!(
            "Every configuration runs {} on {} seeds ({}) and is one `tawdi reproduce` run: its folder holds that \
             run's `results.json`, `results.md` (every finding with its numbers, the diagnostics) and plots.\n\n",
            p.methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "),
            p.seeds.len(),
            p.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        ));
        let fixed: Vec<String> =
            Parameter::ALL.into_iter().filter(|q| !swept.contains(q)).map(|q| assignment(q, &c.parameters)).collect();
        md.push_str(&format!("Fixed: {} (optimal threshold {}). ", fixed.join(", "), p.config.optimal_threshold));
    }
    if swept.is_empty() {
        md.push_str("Nothing is swept.\n\n");
    } else {
        let lists: Vec<String> = swept
            .iter()
            .map(|q| {
                let values = spec.grid.values(*q).unwrap_or_default();
                let values = values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ");
                format!("{} ∈ {{{values}}}{}", q.symbol(), q.unit())
            })
            .collect();
        md.push_str(&format!("Swept: {}.\n\n", lists.join(", ")));
    }

    // The verdict columns: (finding, comparison) in order of first appearance.
    let mut columns: Vec<(usize, Option<String>)> = Vec::new();
    for c in &summary.configurations {
        for f in &c.findings {
            let mut add = |col: (usize, Option<String>)| {
                if !columns.contains(&col) {
                    columns.push(col);
                }
            };
            if f.verdict.is_some() {
                add((f.finding, None));
            }
            for (subject, _) in &f.comparisons {
                add((f.finding, Some(subject.clone())));
            }
        }
    }
    columns.sort_by_key(|c| c.0);
    md.push_str("## Findings across configurations\n\n| configuration |");
    for q in &swept {
        md.push_str(&format!(" {} |", q.symbol()));
    }
    for (n, subject) in &columns {
        match subject {
            Some(s) => md.push_str(&format!(" {n}: {s} |")),
            None => md.push_str(&format!(" {n} |")),
        }
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(swept.len() + columns.len()));
    md.push('\n');
    for c in &summary.configurations {
        md.push_str(&format!("| [`{0}`]({0}/results.md) |", c.key));
        for q in &swept {
            md.push_str(&format!(" {} |", c.parameters.get(*q)));
        }
        for (n, subject) in &columns {
            let f = c.findings.iter().find(|f| f.finding == *n);
            let verdict = match subject {
                None => f.and_then(|f| f.verdict),
                Some(s) => f.and_then(|f| f.comparisons.iter().find(|(t, _)| t == s).map(|(_, v)| *v)),
            };
            md.push_str(&format!(" {} |", verdict.map_or("–", Verdict::markdown)));
        }
        md.push('\n');
    }
    md.push_str("\nThe findings (each configuration's `results.md` states them with its own numbers):\n\n");
    for (i, claim) in FINDING_CLAIMS.iter().enumerate() {
        let n = i + 1;
        let note = if columns.iter().any(|c| c.0 == n) {
            ""
        } else {
            " — not checked: a method it needs did not run (or no optimal demonstrator level)"
        };
        md.push_str(&format!("{n}. {claim}{note}\n"));
    }
    md.push_str(
        "\n“–”: not checked in that configuration. Verdicts of comparisons: on the paired per-seed differences \
         (their 95 % interval above 0, or their mean only), or for files without per-seed data the means ordered \
         and the 95 % intervals separate, or the means ordered only.\n",
    );
    md.push_str(&trade_off_markdown(sweep, results));
    md.push_str("\n## Configurations\n");
    for (c, r) in sweep.configurations.iter().zip(results) {
        let params: Vec<String> = Parameter::ALL.into_iter().map(|q| assignment(q, &c.parameters)).collect();
        md.push_str(&format!("\n### [`{0}`]({0}/results.md)\n\n{1}.\n\n", c.key, params.join(", ")));
        md.push_str(&summary_table(r));
    }
    md.push_str("\nIntervals are 95 % t-intervals of the mean over seeds; each seed's value is the mean of its test episodes.\n");
    md
}

/// The weighting trade-off across configurations, per iteration: TAW-DI's
/// sub-optimal share of the weight and its effective sample size, and the
/// paired difference of its achievement against DART*'s (empty when either
/// did not run or the runs have no records).
pub fn trade_off_markdown(sweep: &Sweep, results: &[&Results]) -> String {
    use tawdi::DemonstratorRole;
    let mut shares = String::new();
    let mut ess = String::new();
    let mut diffs = String::new();
    let mut k = 0;
    for (c, r) in sweep.configurations.iter().zip(results) {
        let (Some(taw), Some(dart)) = (r.method(Method::TawDi), r.method(Method::DartStar)) else { continue };
        if taw.iterations_by_seed.is_empty() || taw.achievement_by_seed.len() != dart.achievement_by_seed.len() {
            continue;
        }
        k = r.iterations;
        let name = format!("[`{0}`]({0}/results.md)", c.key);
        let sub = DemonstratorRole::SubOptimal.name();
        let cells = |f: &dyn Fn(&tawdi::experiment::IterationLog) -> f64, dp: usize| {
            (0..k).map(|i| format!("{:.dp$}", taw.logged_mean(i, f))).collect::<Vec<_>>()
        };
        shares.push_str(&row(&name, cells(&|it| it.weight_shares.get(sub).copied().unwrap_or(f64::NAN), 4)));
        ess.push_str(&row(&name, cells(&|it| it.effective_trajectories, 2)));
        let d = (0..k).map(|i| {
            let col = |m: &tawdi::experiment::MethodResults| {
                m.achievement_by_seed.iter().map(|s| s.get(i).copied().unwrap_or(f64::NAN)).collect::<Vec<f64>>()
            };
            let d = crate::paired::paired_difference(&col(taw), &col(dart));
            let mark = if d.above_zero() || d.ci95[1] < 0.0 { "**" } else { "" };
            format!("{mark}{}{mark}", d.fmt(0))
        });
        diffs.push_str(&row(&name, d.collect::<Vec<_>>()));
    }
    if shares.is_empty() {
        return String::new();
    }
    let header = iteration_header("configuration", k);
    format!(
        "\n## The weighting trade-off\n\nPer iteration k, means over seeds. The sub-optimal demonstrator's share of \
         TAW-DI's policy weight:\n\n{header}{shares}\nThe effective sample size of TAW-DI's weights (trajectories):\n\n\
         {header}{ess}\nTAW-DI − DART*, the paired difference of the mean test achievement, mean [95 % t-interval] over \
         seeds (DART* does not depend on β: its runs are the same in every configuration); **bold** where the interval \
         excludes 0:\n\n{header}{diffs}"
    )
}

/// `β = 0.5`, `σ = 0.3 m`: a parameter's value as the tables write it.
fn assignment(q: Parameter, p: &Parameters) -> String {
    format!("{} = {}{}", q.symbol(), p.get(q), q.unit())
}

/// `sweep.json` and the top `results.md` from each configuration's
/// results (grid order), in the order a writer should write them.
pub fn summary_files(sweep: &Sweep, results: &[&Results]) -> Result<Vec<(&'static str, String)>, serde_json::Error> {
    let summary = SweepSummary::new(sweep, results);
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    Ok(vec![("sweep.json", json), ("results.md", sweep_markdown(sweep, &summary, results))])
}

/// A sweep's report: each configuration's (key, report) in grid order and
/// the files across them ([`summary_files`]).
#[derive(Clone, Debug)]
pub struct SweepReport {
    /// Each configuration's key and report (its folder's files).
    pub configurations: Vec<(String, Report)>,
    /// `sweep.json` and `results.md`, for the top folder.
    pub files: Vec<(&'static str, String)>,
}

/// The report of a sweep's outputs (any order): one [`crate::report`] per
/// configuration and the files across them.
pub fn sweep_report(sweep: &Sweep, outputs: &[SweepOutput]) -> Result<SweepReport, serde_json::Error> {
    let configurations = sweep
        .group(outputs)
        .into_iter()
        .map(|(c, outs)| Ok((c.key.clone(), report(&c.protocol, &outs)?)))
        .collect::<Result<Vec<_>, serde_json::Error>>()?;
    let results: Vec<&Results> = configurations.iter().map(|(_, r)| &r.results).collect();
    let files = summary_files(sweep, &results)?;
    Ok(SweepReport { configurations, files })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shard::{AnyShardFile, MergeError, Shard, ShardFile, SweepShardFile, merge_any, merge_sweep};

    fn spec(json: &str) -> SweepSpec {
        serde_json::from_str(json).unwrap()
    }

    fn sweep(json: &str) -> Result<Sweep, SweepError> {
        Sweep::new(spec(json))
    }

    /// A sweep small enough to run in a test: reaching, K = 1, 1 epoch, 1 test.
    fn tiny(grid: &str) -> Sweep {
        sweep(&format!(
            r#"{{"task": "reaching", "methods": ["TAW-DI", "DARTo"], "seeds": 2,
                "grid": {{"iterations": [1], "epochs": [1], "tests": [1], {grid}}}}}"#
        ))
        .unwrap()
    }

    #[test]
    fn the_grid_expands_in_parameter_order_with_the_last_parameter_fastest() {
        let s = sweep(
            r#"{"task": "excavation", "seeds": 3, "first_seed": 5,
                "grid": {"disturbance_scale": [1, 2, 4], "beta": [0.5, 1.0], "K": [3]}}"#,
        )
        .unwrap();
        let keys: Vec<&str> = s.configurations.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "beta=0.5_alpha=1",
                "beta=0.5_alpha=2",
                "beta=0.5_alpha=4",
                "beta=1_alpha=1",
                "beta=1_alpha=2",
                "beta=1_alpha=4"
            ]
        );
        let c = &s.configurations[2].protocol;
        assert_eq!((c.config.temperature, c.config.disturbance_scale, c.config.iterations), (0.5, 4.0, 3));
        assert_eq!(c.seeds, [5, 6, 7]);
        assert_eq!(c.methods, Method::ALL, "no methods: all of them");
        let defaults = Overrides::default().config(TaskKind::Excavation).unwrap();
        assert_eq!(c.config.policy.epochs, defaults.policy.epochs, "a parameter not listed takes the default");
        assert_eq!(s.configurations[2].parameters.demonstration_noise, 0.3);
        assert_eq!(c.demonstration_noise, None, "σ not listed: the task's own scenario");
        assert_eq!(s.swept(), [Parameter::Temperature, Parameter::DisturbanceScale]);
        // Stable: the same file expands to the same configurations.
        assert_eq!(sweep(&serde_json::to_string(&s.spec).unwrap()).unwrap(), s);
    }

    #[test]
    fn keys_name_only_swept_parameters_and_are_filesystem_safe() {
        let s = sweep(r#"{"task": "reaching", "seeds": 1, "grid": {"sigma": [0, -0.0e0, 1e-5], "tests": [2]}}"#);
        assert!(matches!(s, Err(SweepError::Duplicate { ref value, .. }) if value == "0"), "{s:?}");
        let s = sweep(r#"{"task": "reaching", "seeds": 1, "grid": {"sigma": [1e-5, 0.15, 1], "epochs": [7, 30]}}"#)
            .unwrap();
        let keys: Vec<&str> = s.configurations.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(keys[..3], ["sigma=1e-5_epochs=7", "sigma=1e-5_epochs=30", "sigma=0.15_epochs=7"]);
        for k in &keys {
            assert!(k.chars().all(|c| c.is_ascii_alphanumeric() || "=_.-".contains(c)), "{k}");
        }
        let mut unique = keys.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), keys.len());
        assert_eq!(s.configurations[3].protocol.demonstration_noise, Some(0.15));
        let one = sweep(r#"{"task": "reaching", "seeds": 1, "grid": {"alpha": [2]}}"#).unwrap();
        assert_eq!(one.configurations.len(), 1);
        assert_eq!(one.configurations[0].key, SINGLE_KEY);
        let o = Overrides { disturbance_scale: Some(2.0), ..Overrides::default() };
        assert_eq!(one.configurations[0].protocol, Protocol::new(TaskKind::Reaching, &o, vec![], vec![0]).unwrap());
    }

    #[test]
    fn unknown_keys_are_refused_and_the_papers_symbols_accepted() {
        for bad in [
            r#"{"task": "reaching", "seeds": 1, "gird": {}}"#,
            r#"{"task": "reaching", "seeds": 1, "grid": {"temprature": [1]}}"#,
            r#"{"task": "reaching", "seeds": 1, "grid": {"beta": [1], "temperature": [2]}}"#,
            r#"{"task": "reaching", "methods": ["TAW-DI", "NOPE"]}"#,
            r#"{"task": "digging"}"#,
            r#"{"task": "reaching", "grid": {"K": [-1]}}"#,
            r#"{"task": "reaching", "grid": {"K": [1.5]}}"#,
        ] {
            assert!(serde_json::from_str::<SweepSpec>(bad).is_err(), "{bad}");
        }
        let s = spec(r#"{"task": "reaching", "methods": ["DARTo", "DART*"], "grid": {"alpha": [1], "E": [3]}}"#);
        assert_eq!(s.methods, Some(vec![Method::DartAll, Method::DartStar]));
        assert_eq!((s.seeds, s.first_seed), (DEFAULT_SEEDS, 0));
        assert_eq!((s.grid.disturbance_scale, s.grid.episodes), (Some(vec![1.0]), Some(vec![3])));
    }

    #[test]
    fn empty_lists_duplicates_and_values_outside_their_domain_are_refused_by_name() {
        let refused = |json: &str, want: &str| {
            let err = sweep(json).unwrap_err().to_string();
            assert!(err.contains(want), "{json}: {err}");
        };
        refused(r#"{"task": "reaching", "methods": []}"#, "`methods` is an empty list");
        refused(r#"{"task": "reaching", "grid": {"alpha": []}}"#, "`grid.disturbance_scale (α)` is an empty list");
        refused(r#"{"task": "reaching", "methods": ["BCo", "BC°"]}"#, "`methods` lists BC° more than once");
        refused(r#"{"task": "reaching", "grid": {"K": [2, 3, 2]}}"#, "`grid.iterations (K)` lists 2 more than once");
        refused(
            r#"{"task": "reaching", "grid": {"beta": [1, 0]}}"#,
            "`grid.temperature (β/sd(R))` value 0 is out of its domain",
        );
        refused(r#"{"task": "reaching", "grid": {"alpha": [-1]}}"#, "disturbance scale α = -1");
        refused(r#"{"task": "reaching", "grid": {"sigma": [0.3, -0.1]}}"#, "demonstration noise σ = -0.1");
        refused(
            r#"{"task": "reaching", "grid": {"tests": [0]}}"#,
            "`grid.tests` value 0 is out of its domain: at least 1",
        );
        refused(r#"{"task": "reaching", "seeds": 0}"#, "at least one seed");
        refused(r#"{"task": "reaching", "seeds": 2, "first_seed": 18446744073709551615}"#, "beyond 2^64");
        let bounded = Sweep::with_bounds(spec(r#"{"task": "reaching", "grid": {"epochs": [10, 200]}}"#), &|p, v| {
            if p == Parameter::Epochs && v == Value::Count(200) { Err("too many".into()) } else { Ok(()) }
        });
        assert_eq!(bounded.unwrap_err().to_string(), "`grid.epochs` value 200 is out of its domain: too many");
    }

    #[test]
    fn a_grid_of_more_than_the_bound_of_runs_is_refused_before_it_is_expanded() {
        let err = sweep(r#"{"task": "reaching", "seeds": 10000}"#).unwrap_err();
        assert!(
            err.to_string().starts_with("the sweep is 1 configuration(s) × 7 method(s) × 10000 seed(s) = 70000 runs"),
            "{err}"
        );
        let values: Vec<String> = (1..=101).map(|k| k.to_string()).collect();
        let list = values.join(", ");
        let json = format!(
            r#"{{"task": "reaching", "methods": ["BC*"], "seeds": 1, "grid": {{"K": [{list}], "epochs": [{list}]}}}}"#
        );
        assert!(matches!(sweep(&json), Err(SweepError::TooLarge { ref jobs, .. }) if jobs == "10201"));
        // Exactly the bound is allowed.
        let json = format!(
            r#"{{"task": "reaching", "methods": ["BC*"], "seeds": 100, "grid": {{"K": [{}]}}}}"#,
            values[..100].join(",")
        );
        assert_eq!(sweep(&json).unwrap().jobs().len(), MAX_JOBS);
    }

    #[test]
    fn the_job_grid_is_configuration_by_configuration_and_shards_slice_all_of_it() {
        let s = tiny(r#""alpha": [1, 2]"#);
        let jobs = s.jobs();
        assert_eq!(jobs.len(), 2 * 2 * 2);
        let order: Vec<(usize, Method, u64)> =
            jobs.iter().map(|j| (j.configuration, j.job.method, j.job.seed)).collect();
        assert_eq!(order[..3], [(0, Method::TawDi, 0), (0, Method::TawDi, 1), (0, Method::DartAll, 0)]);
        assert_eq!(order[4], (1, Method::TawDi, 0));
        let mut seen: Vec<SweepJob> = (0..3).flat_map(|index| Shard { index, count: 3 }.slice(jobs.clone())).collect();
        assert_eq!(seen.len(), jobs.len());
        seen.sort_by_key(|j| jobs.iter().position(|a| a == j));
        assert_eq!(seen, jobs);
        assert!(Shard { index: 0, count: 3 }.slice(jobs.clone()).iter().any(|j| j.configuration == 1));
    }

    fn sweep_shard(s: &Sweep, shard: Shard) -> SweepShardFile {
        let outputs = shard.slice(s.jobs()).into_iter().map(|j| s.run_output(j)).collect();
        match AnyShardFile::from_json(&SweepShardFile::new(s.clone(), shard, outputs).to_json().unwrap()).unwrap() {
            AnyShardFile::Sweep(f) => f,
            AnyShardFile::Protocol(_) => panic!("a sweep shard read back as a protocol's"),
        }
    }

    #[test]
    fn a_sweep_in_three_shards_merges_to_the_report_of_the_whole_and_mixed_sets_are_refused() {
        let s = tiny(r#""alpha": [1, 2]"#);
        let whole: Vec<SweepOutput> = s.jobs().into_iter().map(|j| s.run_output(j)).collect();
        let want = sweep_report(&s, &whole).unwrap();
        let parts: Vec<(String, SweepShardFile)> =
            (0..3).rev().map(|index| (format!("s{index}"), sweep_shard(&s, Shard { index, count: 3 }))).collect();
        let (merged, outputs) = merge_sweep(parts.clone()).unwrap();
        // The outputs as JSON: a record may hold NaN, equal to itself only as bytes.
        let json = |o: &[SweepOutput]| serde_json::to_string(o).unwrap();
        assert_eq!((&merged, json(&outputs)), (&s, json(&whole)));
        let got = sweep_report(&merged, &outputs).unwrap();
        assert_eq!(got.files, want.files);
        for ((k, a), (l, b)) in got.configurations.iter().zip(&want.configurations) {
            assert_eq!((k, &a.files), (l, &b.files));
        }

        let other = tiny(r#""alpha": [1, 4]"#);
        let mut mixed = parts.clone();
        mixed[1] = ("other".into(), sweep_shard(&other, Shard { index: 1, count: 3 }));
        let err = merge_sweep(mixed).unwrap_err();
        assert!(matches!(err, MergeError::MixedSweeps { what: "grid", .. }), "{err}");
        assert!(err.to_string().contains("other") && err.to_string().contains("another sweep"), "{err}");

        let mut tampered = parts.clone();
        tampered[0].1.sweep.configurations[1].protocol.config.disturbance_scale = 3.0;
        assert!(matches!(merge_sweep(tampered).unwrap_err(), MergeError::BadSweep { .. }));
        let mut missing = parts.clone();
        missing.remove(0);
        assert!(matches!(merge_sweep(missing).unwrap_err(), MergeError::Missing { .. }));
        let mut wrong = parts.clone();
        wrong[0].1.outputs[0].configuration = "alpha=4".into();
        assert!(matches!(merge_sweep(wrong).unwrap_err(), MergeError::WrongJobs { .. }));

        // A protocol's shard among a sweep's, and the other way round.
        let p = &s.configurations[0].protocol;
        let protocol_shard = ShardFile::new(p.clone(), Shard { index: 1, count: 3 }, Vec::new());
        let mut kinds: Vec<(String, AnyShardFile)> =
            parts.into_iter().map(|(n, f)| (n, AnyShardFile::Sweep(f))).collect();
        kinds.push(("plain".into(), AnyShardFile::Protocol(protocol_shard.clone())));
        assert!(matches!(merge_any(kinds.clone()).unwrap_err(), MergeError::MixedKinds { .. }));
        kinds.reverse();
        assert!(matches!(merge_any(kinds).unwrap_err(), MergeError::MixedKinds { .. }));
        let text = SweepShardFile::new(s.clone(), Shard::WHOLE, Vec::new()).to_json().unwrap();
        assert!(
            matches!(ShardFile::from_json(&text), Err(MergeError::NotAShard(_))),
            "merge of protocols reads no sweep"
        );
    }

    #[test]
    fn each_configuration_reports_as_its_own_protocol_and_the_summary_tabulates_every_verdict() {
        let s = tiny(r#""alpha": [1, 2], "sigma": [0.05]"#);
        let outputs: Vec<SweepOutput> = s.jobs().into_iter().map(|j| s.run_output(j)).collect();
        let r = sweep_report(&s, &outputs).unwrap();
        assert_eq!(r.configurations.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>(), ["alpha=1", "alpha=2"]);
        let o = Overrides {
            iterations: Some(1),
            epochs: Some(1),
            tests_per_iteration: Some(1),
            disturbance_scale: Some(2.0),
            demonstration_noise: Some(0.05),
            ..Overrides::default()
        };
        let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::TawDi, Method::DartAll], vec![0, 1]).unwrap();
        let alone: Vec<JobOutput> = p.jobs().into_iter().map(|j| p.run_output(j)).collect();
        assert_eq!(r.configurations[1].1.files, report(&p, &alone).unwrap().files, "a configuration is its protocol");
        assert!(r.configurations[1].1.files.iter().any(|(n, t)| *n == "results.md" && t.contains("σ = 0.05 m")));

        let [(json_name, json), (md_name, md)] = &r.files[..] else { panic!("{:?}", r.files) };
        assert_eq!((*json_name, *md_name), ("sweep.json", "results.md"));
        let v: serde_json::Value = serde_json::from_str(json).unwrap();
        assert_eq!(v["format"], FORMAT);
        assert_eq!(v["swept"], serde_json::json!(["disturbance_scale"]));
        assert_eq!(v["sweep"]["grid"]["disturbance_scale"], serde_json::json!([1.0, 2.0]));
        let c = &v["configurations"][1];
        assert_eq!((c["key"].as_str(), c["parameters"]["disturbance_scale"].as_f64()), (Some("alpha=2"), Some(2.0)));
        assert_eq!(c["parameters"]["demonstration_noise"], 0.05);
        let taw = &c["methods"][0];
        let results = &r.configurations[1].1.results;
        assert_eq!(taw["method"], "TAW-DI");
        assert_eq!(taw["final_achievement"]["mean"].as_f64(), Some(results.methods["TAW-DI"].final_achievement.mean));
        assert!(taw["last_three_achievement"]["ci95"].is_array());
        let f = &c["findings"][0];
        assert_eq!((f["finding"].as_u64(), f["comparisons"][0][0].as_str()), (Some(1), Some("TAW-DI > DART°")));
        let verdict = findings(results)[0].evidence[0].verdict.unwrap();
        assert_eq!(f["comparisons"][0][1], serde_json::to_value(verdict).unwrap());

        assert!(md.starts_with("# Sweep: reaching task, 2 configuration(s)\n\nGenerated by `tawdi reproduce --sweep`"));
        assert!(md.contains("Swept: α ∈ {1, 2}."), "{md}");
        assert!(md.contains("Fixed: β/sd(R) = 1, σ = 0.05 m, K = 1, E = 2, epochs = 1, tests = 1"), "{md}");
        // No DART*: finding 3 has no verdict, so no column, and says why.
        assert!(md.contains("| configuration | α | 1: TAW-DI > DART° | 2 | 4 |\n|---|---|---|---|---|\n"), "{md}");
        assert!(md.contains("than DART* — not checked: a method it needs did not run"), "{md}");
        let row = format!("| [`alpha=2`](alpha=2/results.md) | 2 | {} |", verdict.markdown());
        assert!(md.contains(&row), "{row} in\n{md}");
        assert!(md.contains("\n### [`alpha=1`](alpha=1/results.md)\n\nβ/sd(R) = 1, σ = 0.05 m, α = 1, K = 1"), "{md}");
        assert!(md.contains(&summary_table(&r.configurations[0].1.results)), "each configuration's table");
        let at = |s: &str| md.find(s).unwrap();
        assert!(
            at("## Findings across configurations") < at("## Configurations")
                && at("### [`alpha=1`") < at("### [`alpha=2`")
        );
    }

    #[test]
    fn the_finding_claims_of_the_summary_are_the_findings_claims() {
        let k = [0.0, 1.0];
        let r = crate::findings::tests::results(
            &[(Method::TawDi, 1.0, 0.1, &k, &k), (Method::DartStar, 1.0, 0.1, &k, &k)],
            Some(1.0),
        );
        let f = findings(&r);
        assert_eq!(f.len(), FINDING_CLAIMS.len());
        for (finding, claim) in f.iter().zip(FINDING_CLAIMS) {
            let (head, tail) = claim.split_once(" (within 10 %)").unwrap_or((claim, ""));
            assert!(finding.claim.starts_with(head) && finding.claim.ends_with(tail), "{} vs {claim}", finding.claim);
        }
    }

    #[test]
    fn values_print_as_the_shortest_text_that_reads_back() {
        for (v, s) in [(1.0, "1"), (0.15, "0.15"), (1e-5, "1e-5"), (100.0, "100"), (1e16, "1e16"), (0.0, "0")] {
            assert_eq!(Value::Real(v).to_string(), s);
            assert_eq!(s.parse::<f64>().unwrap(), v);
        }
        assert_eq!(Value::Count(10).to_string(), "10");
    }
}
