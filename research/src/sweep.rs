//! Sweeps as data: a grid of protocol parameters, its configurations, and
//! the report across them.
//!
//! A [`SweepSpec`] is what a sweep file says (the CLI parses it from TOML;
//! this crate only sees the serde structs): the task, methods, seeds and a
//! [`Grid`] of values per parameter. [`Sweep::new`] checks it and expands
//! the grid into [`Configuration`]s — the Cartesian product of the lists, in
//! the parameter registry's order ([`tawdi::parameter::PARAMETERS`]) with
//! the last parameter varying fastest and each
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
use tawdi::parameter::{PARAMETERS, Parameter, Setup, Value, find};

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

/// The values of each parameter, as the file lists them: a key (a
/// parameter's key, flag, short name or alias: `beta`, `sigma`, `alpha`,
/// `K`, `E` are the paper's symbols) and its list of values; a parameter
/// left out takes the task's default. [`Sweep::new`] checks each key
/// against the parameter registry ([`tawdi::parameter::PARAMETERS`]) and
/// keeps the grid in registry order under each parameter's key, each
/// value of its parameter's kind.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grid(pub Vec<(String, Vec<Value>)>);

impl Serialize for Grid {
    /// A map of key → values, in the grid's order.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
    }
}

impl<'de> Deserialize<'de> for Grid {
    /// A map of key → list of numbers, in the file's order.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        ordered_map(d).map(Grid)
    }
}

/// A map's entries in the order the file gives them (serde's maps would
/// sort them or lose duplicates).
fn ordered_map<'de, D: Deserializer<'de>, V: Deserialize<'de>>(d: D) -> Result<Vec<(String, V)>, D::Error> {
    struct Visitor<V>(std::marker::PhantomData<V>);
    impl<'de, V: Deserialize<'de>> serde::de::Visitor<'de> for Visitor<V> {
        type Value = Vec<(String, V)>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a table of parameter keys")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut entries = Vec::new();
            while let Some(e) = map.next_entry()? {
                entries.push(e);
            }
            Ok(entries)
        }
    }
    d.deserialize_map(Visitor(std::marker::PhantomData))
}

/// A parameter as sweep messages name it: `grid.temperature (β/sd(R))`.
fn grid_name(p: &Parameter) -> String {
    format!("grid.{p}")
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
    /// A grid key that names no parameter.
    #[error("unknown field `{key}` in the grid (known: {known}; the paper's symbols beta, sigma, alpha, K, E too)")]
    UnknownKey { key: String, known: String },
    /// Two keys of the grid name the same parameter (`beta` and `temperature`).
    #[error("`{key}` is given under two names")]
    TwoKeys { key: String },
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

/// Every registry parameter's value in one configuration (the defaults
/// included), in registry order; in JSON a map of key → value.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters(Vec<(&'static Parameter, Value)>);

impl Parameters {
    /// The values of `registry`'s parameters `protocol` runs with.
    pub fn of(protocol: &Protocol, registry: &[&'static Parameter]) -> Self {
        let setup = Setup {
            task: protocol.task,
            config: protocol.config.clone(),
            demonstration_noise: protocol.demonstration_noise,
        };
        Self(registry.iter().map(|p| (*p, (p.get)(&setup))).collect())
    }

    /// The value of `p` (`None`: not a parameter of this sweep's registry).
    pub fn get(&self, p: &Parameter) -> Option<Value> {
        self.0.iter().find(|(q, _)| *q == p).map(|(_, v)| *v)
    }

    /// The parameters, in registry order.
    pub fn parameters(&self) -> impl Iterator<Item = &'static Parameter> + '_ {
        self.0.iter().map(|(p, _)| *p)
    }

    /// `β/sd(R) = 0.5`, `σ = 0.3 m`: a parameter's value as the tables write it.
    fn assignment(&self, p: &Parameter) -> String {
        let v = self.get(p).map_or_else(|| "–".to_string(), |v| v.to_string());
        format!("{} = {v}{}", p.symbol, p.unit())
    }
}

impl Serialize for Parameters {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(p, v)| (p.key, v)))
    }
}

impl<'de> Deserialize<'de> for Parameters {
    /// Keys of [`PARAMETERS`], each value of its parameter's kind.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let map: Vec<(String, Value)> = ordered_map(d)?;
        let mut out = Vec::with_capacity(map.len());
        for (k, v) in map {
            let p =
                find(&PARAMETERS, &k).ok_or_else(|| serde::de::Error::custom(format!("unknown parameter `{k}`")))?;
            out.push((p, p.check(v).map_err(serde::de::Error::custom)?));
        }
        Ok(Parameters(out))
    }
}

/// One point of the grid: its key, parameters and protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// `name=value` of each swept parameter (more than one value in the
    /// grid), `_`-separated in the registry's order ([`tawdi::parameter::PARAMETERS`]), e.g.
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
    /// The values listed for `p` under any of its names (`None`: not in the file).
    pub fn values(&self, p: &Parameter) -> Option<&[Value]> {
        self.0.iter().find(|(k, _)| p.is_named(k)).map(|(_, v)| v.as_slice())
    }
}

impl Sweep {
    /// Check `spec` and expand its grid over the parameter registry
    /// ([`Sweep::with_registry`] of [`PARAMETERS`]).
    pub fn new(spec: SweepSpec) -> Result<Self, SweepError> {
        Self::with_registry(spec, &PARAMETERS)
    }

    /// Check `spec` and expand its grid over the parameters of `registry`.
    /// In this order, so that nothing is sized by an unchecked number: each
    /// grid key names one parameter, empty lists, the seeds, the number of
    /// runs (≤ [`MAX_JOBS`]), duplicates, each value's domain (the
    /// parameter's [`tawdi::parameter::Range`]). The grid is kept in
    /// registry order under each parameter's key.
    pub fn with_registry(mut spec: SweepSpec, registry: &[&'static Parameter]) -> Result<Self, SweepError> {
        if spec.methods.as_ref().is_some_and(Vec::is_empty) {
            return Err(SweepError::EmptyList("methods".into()));
        }
        let mut lists: Vec<(&'static Parameter, Vec<Value>)> = Vec::new();
        for (key, values) in &spec.grid.0 {
            let Some(p) = find(registry, key) else {
                let known: Vec<&str> = registry.iter().map(|p| p.key).collect();
                return Err(SweepError::UnknownKey { key: key.clone(), known: known.join(", ") });
            };
            if lists.iter().any(|(q, _)| *q == p) {
                return Err(SweepError::TwoKeys { key: grid_name(p) });
            }
            if values.is_empty() {
                return Err(SweepError::EmptyList(grid_name(p)));
            }
            lists.push((p, values.clone()));
        }
        lists.sort_by_key(|(p, _)| registry.iter().position(|q| q == p));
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
        let configurations = lists.iter().try_fold(1usize, |n, (_, v)| n.checked_mul(v.len()));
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
        for (p, values) in &mut lists {
            for i in 0..values.len() {
                let v = values[i];
                // Of the parameter's kind, in its domain; −0 is 0 (the same
                // protocol, and the key "0", not "-0").
                values[i] = p.check(v).map_err(|e| SweepError::OutOfDomain {
                    key: grid_name(p),
                    value: v.to_string(),
                    reason: e.to_string(),
                })?;
                if values[..i].contains(&values[i]) {
                    return Err(SweepError::Duplicate { key: grid_name(p), value: values[i].to_string() });
                }
            }
        }
        let seeds: Vec<u64> = (spec.first_seed..=spec.first_seed + (spec.seeds - 1)).collect();
        let swept: Vec<&Parameter> = lists.iter().filter(|(_, v)| v.len() > 1).map(|(p, _)| *p).collect();
        let mut points: Vec<Vec<(&'static Parameter, Value)>> = vec![Vec::new()];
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
                o.values.set(p, v);
            }
            let protocol =
                Protocol::new(spec.task, &o, methods.clone(), seeds.clone()).map_err(|e: ProtocolError| {
                    SweepError::OutOfDomain { key: "grid".into(), value: format!("{point:?}"), reason: e.to_string() }
                })?;
            let key = point
                .iter()
                .filter(|(p, _)| swept.contains(p))
                .map(|(p, v)| format!("{}={v}", p.short))
                .collect::<Vec<_>>()
                .join("_");
            let key = if key.is_empty() { SINGLE_KEY.to_string() } else { key };
            out.push(Configuration { key, parameters: Parameters::of(&protocol, registry), protocol });
        }
        spec.grid = Grid(lists.into_iter().map(|(p, v)| (p.key.to_string(), v)).collect());
        Ok(Sweep { spec, configurations: out })
    }

    /// The parameters with more than one value, in registry order.
    pub fn swept(&self) -> Vec<&'static Parameter> {
        let Some(first) = self.configurations.first() else { return Vec::new() };
        first.parameters.parameters().filter(|p| self.spec.grid.values(p).is_some_and(|v| v.len() > 1)).collect()
    }

    /// The parameters of the sweep's registry, in order.
    pub fn parameters(&self) -> Vec<&'static Parameter> {
        self.configurations.first().map(|c| c.parameters.parameters().collect()).unwrap_or_default()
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
            swept: sweep.swept().into_iter().map(|p| p.key).collect(),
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
            sweep.parameters().into_iter().filter(|q| !swept.contains(q)).map(|q| c.parameters.assignment(q)).collect();
        md.push_str(&format!("Fixed: {} (optimal threshold {}). ", fixed.join(", "), p.config.optimal_threshold));
    }
    if swept.is_empty() {
        md.push_str("Nothing is swept.\n\n");
    } else {
        let lists: Vec<String> = swept
            .iter()
            .map(|q| {
                let values = spec.grid.values(q).unwrap_or_default();
                let values = values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ");
                format!("{} ∈ {{{values}}}{}", q.symbol, q.unit())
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
        md.push_str(&format!(" {} |", q.symbol));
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
            md.push_str(&format!(" {} |", c.parameters.get(q).map_or_else(|| "–".to_string(), |v| v.to_string())));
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
        let params: Vec<String> = c.parameters.parameters().map(|q| c.parameters.assignment(q)).collect();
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
    use tawdi::parameter::{DEMONSTRATION_NOISE, DISTURBANCE_SCALE, EPOCHS, ITERATIONS, TEMPERATURE, TESTS};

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
        assert_eq!(s.configurations[2].parameters.get(&DEMONSTRATION_NOISE), Some(Value::Real(0.3)));
        assert_eq!(c.demonstration_noise, None, "σ not listed: the task's own scenario");
        assert_eq!(s.swept(), [&TEMPERATURE, &DISTURBANCE_SCALE]);
        // Stable: the same file expands to the same configurations.
        assert_eq!(sweep(&serde_json::to_string(&s.spec).unwrap()).unwrap(), s);
    }

    #[test]
    fn a_parameter_added_to_the_registry_is_a_grid_key_a_configuration_key_and_a_setting() {
        static BATCH_SIZE: Parameter = tawdi::parameter::UNLISTED_BATCH_SIZE;
        let registry: Vec<&'static Parameter> = PARAMETERS.iter().copied().chain([&BATCH_SIZE]).collect();
        let spec = spec(r#"{"task": "reaching", "seeds": 1, "grid": {"B": [16, 64], "K": [2]}}"#);
        let s = Sweep::with_registry(spec.clone(), &registry).unwrap();
        let keys: Vec<&str> = s.configurations.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(keys, ["B=16", "B=64"]);
        assert_eq!(s.swept(), [&BATCH_SIZE]);
        assert_eq!(s.configurations[1].parameters.get(&BATCH_SIZE), Some(Value::Count(64)));
        assert_eq!(s.spec.grid.0[1].0, "batch_size", "kept under its key, after K in registry order");
        let json = serde_json::to_value(&s.configurations[1].parameters).unwrap();
        assert_eq!(json["batch_size"], 64);
        let e = Sweep::with_registry(spec.clone(), &registry[..1]).unwrap_err().to_string();
        assert!(e.starts_with("unknown field `B` in the grid"), "{e}");
        let mut big = spec;
        big.grid.0[0].1 = vec![Value::Count(5000)];
        let e = Sweep::with_registry(big, &registry).unwrap_err().to_string();
        assert!(e.contains("larger than any demonstration set here"), "its domain is checked: {e}");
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
        let o = Overrides::new().with(&DISTURBANCE_SCALE, 2.0);
        assert_eq!(one.configurations[0].protocol, Protocol::new(TaskKind::Reaching, &o, vec![], vec![0]).unwrap());
    }

    #[test]
    fn unknown_keys_are_refused_and_the_papers_symbols_accepted() {
        for bad in [
            r#"{"task": "reaching", "seeds": 1, "gird": {}}"#,
            r#"{"task": "reaching", "methods": ["TAW-DI", "NOPE"]}"#,
            r#"{"task": "digging"}"#,
            r#"{"task": "reaching", "grid": {"K": ["three"]}}"#,
        ] {
            assert!(serde_json::from_str::<SweepSpec>(bad).is_err(), "{bad}");
        }
        for (bad, why) in [
            (r#"{"task": "reaching", "seeds": 1, "grid": {"temprature": [1]}}"#, "unknown field `temprature`"),
            (r#"{"task": "reaching", "seeds": 1, "grid": {"beta": [1], "temperature": [2]}}"#, "two names"),
            (r#"{"task": "reaching", "grid": {"K": [-1]}}"#, "\"-1\" is not a whole number"),
            (r#"{"task": "reaching", "grid": {"K": [1.5]}}"#, "\"1.5\" is not a whole number"),
        ] {
            let e = sweep(bad).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let s = sweep(r#"{"task": "reaching", "methods": ["DARTo", "DART*"], "grid": {"E": [3], "alpha": [1]}}"#)
            .unwrap()
            .spec;
        assert_eq!(s.methods, Some(vec![Method::DartAll, Method::DartStar]));
        assert_eq!((s.seeds, s.first_seed), (DEFAULT_SEEDS, 0));
        let grid = vec![
            ("disturbance_scale".to_string(), vec![Value::Real(1.0)]),
            ("episodes".to_string(), vec![Value::Count(3)]),
        ];
        assert_eq!(s.grid, Grid(grid), "registry order, each parameter's key and kind");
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
        refused(
            r#"{"task": "reaching", "grid": {"alpha": [-1]}}"#,
            "value -1 is out of its domain: -1 is out of range",
        );
        refused(r#"{"task": "reaching", "grid": {"sigma": [0.3, -0.1]}}"#, "(σ)` value -0.1 is out of its domain");
        refused(
            r#"{"task": "reaching", "grid": {"tests": [0]}}"#,
            "`grid.tests` value 0 is out of its domain: 0 is out of range: at least 1",
        );
        refused(r#"{"task": "reaching", "seeds": 0}"#, "at least one seed");
        refused(r#"{"task": "reaching", "seeds": 2, "first_seed": 18446744073709551615}"#, "beyond 2^64");
        refused(
            r#"{"task": "reaching", "grid": {"epochs": [10, 200000]}}"#,
            "`grid.epochs` value 200000 is out of its domain: 200000 is out of range: at most 100000, a thousand \
             times the default of 100 (training would not end)",
        );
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
        let o = Overrides::new()
            .with(&ITERATIONS, 1)
            .with(&EPOCHS, 1)
            .with(&TESTS, 1)
            .with(&DISTURBANCE_SCALE, 2.0)
            .with(&DEMONSTRATION_NOISE, 0.05);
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
