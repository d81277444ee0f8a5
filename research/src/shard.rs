//! A reproduction split over machines: shards of the job grid and their merge.
//!
//! Shard `I/N` holds the jobs whose position `j` in [`Protocol::jobs`] has
//! `j mod N = I` (round robin, so every shard gets a share of every
//! method). A shard writes a [`ShardFile`] (`shard.json`): the protocol, its
//! place in the split, and the outputs of its jobs. [`merge`] checks that
//! the files belong together — one protocol, one code version, every shard
//! of the split exactly once, each with exactly its own jobs, and every
//! output of the shape its protocol produces ([`output_problem`]: K
//! iteration records of E episodes and `tests` tests …) — and returns
//! the protocol and every output in grid order, from which
//! [`crate::report`] writes the same bytes as one unsharded run.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::protocol::{Job, JobOutput, Protocol};
use crate::sweep::{Sweep, SweepOutput};

/// The `format` of a shard file.
pub const FORMAT: &str = "tawdi-shard";
/// The `format` of a sweep's shard file ([`SweepShardFile`]).
pub const SWEEP_FORMAT: &str = "tawdi-sweep-shard";
/// The `version` of the shard format this code writes and reads.
pub const VERSION: u32 = 1;
/// The code version written into shard files: shards of different
/// versions are not merged (their numbers may differ). The workspace's
/// version, not a commit: shards built from different commits of one
/// version are the user's responsibility.
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Shard `index` of `count` (written `I/N`, `0 ≤ I < N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// A shard that is not `I/N` with `0 ≤ I < N`, `1 ≤ N ≤` [`Shard::MAX_COUNT`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("shard {0:?} is not I/N with 0 ≤ I < N ≤ {max} (e.g. 0/4)", max = Shard::MAX_COUNT)]
pub struct BadShard(pub String);

impl Shard {
    /// More shards than this is a typo, not a cluster.
    pub const MAX_COUNT: usize = 100_000;

    /// The whole grid as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether the job at grid position `j` is this shard's.
    pub fn owns(self, j: usize) -> bool {
        j % self.count == self.index
    }

    /// This shard's jobs of `protocol`, in grid order.
    pub fn jobs(self, protocol: &Protocol) -> Vec<Job> {
        self.slice(protocol.jobs())
    }

    /// This shard's items of a grid (`j mod N = I`), in grid order.
    pub fn slice<T>(self, grid: Vec<T>) -> Vec<T> {
        grid.into_iter().enumerate().filter(|(j, _)| self.owns(*j)).map(|(_, job)| job).collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = BadShard;

    fn from_str(s: &str) -> Result<Self, BadShard> {
        let bad = || BadShard(s.to_owned());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || count > Self::MAX_COUNT || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// `shard.json`: one shard's part of a reproduction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// [`CODE_VERSION`] of the code that ran the jobs.
    pub code_version: String,
    /// The whole protocol (every shard of a split holds the same).
    pub protocol: Protocol,
    /// Which shard this is.
    pub shard: Shard,
    /// The outputs of the shard's jobs, in grid order.
    pub outputs: Vec<JobOutput>,
}

impl ShardFile {
    /// A shard file of `outputs`, the results of `shard`'s jobs.
    pub fn new(protocol: Protocol, shard: Shard, outputs: Vec<JobOutput>) -> Self {
        Self { format: FORMAT.into(), version: VERSION, code_version: CODE_VERSION.into(), protocol, shard, outputs }
    }

    /// The file's text (JSON, numbers exact, final newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        Ok(serde_json::to_string(self)? + "\n")
    }

    /// Parse a shard file; a foreign JSON or another format version is an error.
    pub fn from_json(text: &str) -> Result<Self, MergeError> {
        match AnyShardFile::from_json(text)? {
            AnyShardFile::Protocol(f) => Ok(f),
            AnyShardFile::Sweep(_) => Err(MergeError::NotAShard(SWEEP_FORMAT.into())),
        }
    }
}

/// `shard.json` of a sweep: one shard's part of the sweep's job grid
/// (configuration × method × seed, [`Sweep::jobs`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepShardFile {
    /// [`SWEEP_FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// [`CODE_VERSION`] of the code that ran the jobs.
    pub code_version: String,
    /// The whole sweep (every shard of a split holds the same).
    pub sweep: Sweep,
    /// Which shard this is.
    pub shard: Shard,
    /// The outputs of the shard's jobs, in grid order.
    pub outputs: Vec<SweepOutput>,
}

impl SweepShardFile {
    /// A shard file of `outputs`, the results of `shard`'s jobs of `sweep`.
    pub fn new(sweep: Sweep, shard: Shard, outputs: Vec<SweepOutput>) -> Self {
        Self { format: SWEEP_FORMAT.into(), version: VERSION, code_version: CODE_VERSION.into(), sweep, shard, outputs }
    }

    /// The file's text (JSON, numbers exact, final newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        Ok(serde_json::to_string(self)? + "\n")
    }
}

/// A shard file of either kind.
#[derive(Clone, Debug, PartialEq)]
pub enum AnyShardFile {
    /// A single protocol's shard (`tawdi reproduce --shard`).
    Protocol(ShardFile),
    /// A sweep's shard (`tawdi reproduce --sweep FILE --shard`).
    Sweep(SweepShardFile),
}

impl AnyShardFile {
    /// Parse a shard file of either format; a foreign JSON or another
    /// format version is an error.
    pub fn from_json(text: &str) -> Result<Self, MergeError> {
        #[derive(Deserialize)]
        struct Head {
            format: Option<String>,
            version: Option<u32>,
        }
        let head: Head = serde_json::from_str(text).map_err(|e| MergeError::Parse(e.to_string()))?;
        let sweep = match head.format.as_deref() {
            Some(FORMAT) => false,
            Some(SWEEP_FORMAT) => true,
            _ => return Err(MergeError::NotAShard(head.format.unwrap_or_else(|| "none".into()))),
        };
        if head.version != Some(VERSION) {
            return Err(MergeError::Version { found: head.version.unwrap_or(0), want: VERSION });
        }
        let parse = |e: serde_json::Error| MergeError::Parse(e.to_string());
        Ok(if sweep {
            AnyShardFile::Sweep(serde_json::from_str(text).map_err(parse)?)
        } else {
            AnyShardFile::Protocol(serde_json::from_str(text).map_err(parse)?)
        })
    }
}

/// What merged shards hold: a protocol's or a sweep's outputs in grid order.
#[derive(Clone, Debug, PartialEq)]
pub enum Merged {
    /// The protocol and its jobs' outputs ([`merge`]).
    Protocol(Protocol, Vec<JobOutput>),
    /// The sweep and its jobs' outputs ([`merge_sweep`]).
    Sweep(Sweep, Vec<SweepOutput>),
}

/// Merge named shard files of either kind; mixing the kinds is an error.
pub fn merge_any(files: Vec<(String, AnyShardFile)>) -> Result<Merged, MergeError> {
    let Some((first_name, first)) = files.first() else { return Err(MergeError::Empty) };
    let (first_name, sweep) = (first_name.clone(), matches!(first, AnyShardFile::Sweep(_)));
    if sweep {
        let mut out = Vec::with_capacity(files.len());
        for (name, f) in files {
            match f {
                AnyShardFile::Sweep(f) => out.push((name, f)),
                AnyShardFile::Protocol(_) => {
                    return Err(MergeError::MixedKinds { source_name: name, first: first_name });
                }
            }
        }
        let (s, o) = merge_sweep(out)?;
        Ok(Merged::Sweep(s, o))
    } else {
        let mut out = Vec::with_capacity(files.len());
        for (name, f) in files {
            match f {
                AnyShardFile::Protocol(f) => out.push((name, f)),
                AnyShardFile::Sweep(_) => return Err(MergeError::MixedKinds { source_name: name, first: first_name }),
            }
        }
        let (p, o) = merge(out)?;
        Ok(Merged::Protocol(p, o))
    }
}

/// Why shard files cannot be merged.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MergeError {
    #[error("no shard files to merge")]
    Empty,
    #[error("not JSON of a shard file: {0}")]
    Parse(String),
    #[error("not a tawdi shard file (format {0:?})")]
    NotAShard(String),
    #[error("shard format version {found}, this tawdi reads {want}")]
    Version { found: u32, want: u32 },
    #[error(
        "{source_name} was written by tawdi {found}, {first} by {want}: shards of one run must come from one version"
    )]
    CodeVersion { source_name: String, found: String, first: String, want: String },
    #[error("{source_name} belongs to another protocol than {first} (different {what})")]
    MixedProtocols { source_name: String, first: String, what: &'static str },
    /// Shards of two different sweeps.
    #[error("{source_name} belongs to another sweep than {first} (different {what})")]
    MixedSweeps { source_name: String, first: String, what: &'static str },
    /// A sweep's shard with a single protocol's.
    #[error(
        "{source_name} and {first} are not shards of the same kind of run: one is a sweep's, the other a single protocol's"
    )]
    MixedKinds { source_name: String, first: String },
    /// A sweep shard whose configurations are not its own grid's expansion.
    #[error("{source_name} holds a sweep whose configurations are not its grid's (a changed or foreign file)")]
    BadSweep { source_name: String },
    #[error("{source_name} is shard {shard}, {first} is of a split into {count}")]
    MixedCounts { source_name: String, first: String, shard: Shard, count: usize },
    #[error("shard {index} appears twice: {a} and {b}")]
    Duplicate { index: usize, a: String, b: String },
    #[error("missing shard(s) {missing:?} of {count}")]
    Missing { missing: Vec<usize>, count: usize },
    #[error("{source_name} claims shard {shard}: not I/N with 0 ≤ I < N ≤ {max}", max = Shard::MAX_COUNT)]
    BadShard { source_name: String, shard: Shard },
    #[error("{source_name} (shard {shard}) does not hold exactly its jobs: {detail}")]
    WrongJobs { source_name: String, shard: Shard, detail: String },
    /// A shard's protocol whose parameters no run could have had (β ≤ 0,
    /// K = 0, no seeds …).
    #[error("{source_name} claims a protocol no run has: {detail}")]
    BadProtocol { source_name: String, detail: String },
    /// An output that is not what its protocol produces: its records do not
    /// match the K, E, tests, epochs or action dimension the shard claims.
    #[error("{source_name} (shard {shard}) holds an output its protocol cannot produce: {detail}")]
    WrongContent { source_name: String, shard: Shard, detail: String },
}

/// Why `p` is no protocol a run could have had, if it is not: the checks of
/// [`crate::protocol::Overrides::config`] and of the command line's counts
/// (K, E, tests, epochs at least 1; some methods and seeds), applied to what
/// a file claims.
pub fn protocol_problem(p: &Protocol) -> Option<String> {
    let c = &p.config;
    if p.methods.is_empty() || p.seeds.is_empty() {
        return Some(format!("{} methods × {} seeds", p.methods.len(), p.seeds.len()));
    }
    for (name, v) in [
        ("K (iterations)", c.iterations),
        ("E (episodes per iteration)", c.episodes_per_iteration),
        ("tests per iteration", c.tests_per_iteration),
        ("epochs", c.policy.epochs),
    ] {
        if v == 0 {
            return Some(format!("{name} = 0"));
        }
    }
    if !(c.temperature > 0.0 && c.temperature.is_finite()) {
        return Some(format!("temperature β = {}", c.temperature));
    }
    if !(c.disturbance_scale >= 0.0 && c.disturbance_scale.is_finite()) {
        return Some(format!("disturbance scale α = {}", c.disturbance_scale));
    }
    if let Some(s) = p.demonstration_noise
        && !(s >= 0.0 && s.is_finite())
    {
        return Some(format!("demonstration noise σ = {s}"));
    }
    None
}

/// Why `o` is not an output of `p`, if it is not: another run's (method,
/// seed), or records of another shape than the protocol claims — per run K
/// iteration records numbered 0..K, each with E collected achievements,
/// `tests` test achievements (and as many values of each test metric),
/// `(k + 1)·E` trajectory weights, at most `epochs` losses and a
/// `action_dim × action_dim` Σ_k; at most E plotted demonstrations of at
/// most `horizon + 1` points each.
pub fn output_problem(p: &Protocol, o: &JobOutput) -> Option<String> {
    let (s, c) = (&o.summary, &p.config);
    let who = format!("{} seed {}", o.job.method, o.job.seed);
    if s.method != o.job.method || s.seed != o.job.seed {
        return Some(format!("the output of {who} is another run's"));
    }
    if s.iterations.len() != c.iterations {
        return Some(format!("{who}: {} iteration records under K = {}", s.iterations.len(), c.iterations));
    }
    let info = p.task.info();
    let (e, tests) = (c.episodes_per_iteration, c.tests_per_iteration);
    for (k, it) in s.iterations.iter().enumerate() {
        let bad = |what: String| Some(format!("{who}, iteration {k}: {what}"));
        if it.iteration != k {
            return bad(format!("numbered {}", it.iteration));
        }
        if it.collected_achievements.len() != e {
            return bad(format!("{} collected episodes under E = {e}", it.collected_achievements.len()));
        }
        if it.test_achievements.len() != tests {
            return bad(format!("{} test episodes under tests = {tests}", it.test_achievements.len()));
        }
        if let Some((name, v)) = it.test_metrics.iter().find(|(_, v)| v.len() != tests) {
            return bad(format!("{} values of test metric {name} under tests = {tests}", v.len()));
        }
        let weights = (k + 1).checked_mul(e);
        if Some(it.policy_weights.len()) != weights || it.num_trajectories > it.policy_weights.len() {
            return bad(format!(
                "{} trajectory weights ({} in scope) for (k + 1)·E = {} trajectories",
                it.policy_weights.len(),
                it.num_trajectories,
                weights.map_or("?".into(), |w| w.to_string())
            ));
        }
        if it.train_losses.len() > c.policy.epochs {
            return bad(format!("{} losses under {} epochs", it.train_losses.len(), c.policy.epochs));
        }
        if it.sigma.len() != info.action_dim || it.sigma.iter().any(|r| r.len() != info.action_dim) {
            return bad(format!("a Σ_k that is not {0} × {0}", info.action_dim));
        }
    }
    if o.paths.len() > e || o.paths.iter().any(|d| d.points.len() > info.horizon + 1) {
        return Some(format!("{who}: {} plotted demonstrations, longer or more than E = {e} episodes", o.paths.len()));
    }
    None
}

/// Which part of two protocols differs, for [`MergeError::MixedProtocols`].
fn difference(a: &Protocol, b: &Protocol) -> &'static str {
    if a.task != b.task {
        "task"
    } else if a.methods != b.methods {
        "methods"
    } else if a.seeds != b.seeds {
        "seeds"
    } else if a.demonstration_noise != b.demonstration_noise {
        "demonstration noise σ"
    } else {
        "protocol parameters"
    }
}

/// Which part of two sweeps differs, for [`MergeError::MixedSweeps`].
fn sweep_difference(a: &Sweep, b: &Sweep) -> &'static str {
    let (x, y) = (&a.spec, &b.spec);
    if x.task != y.task {
        "task"
    } else if x.methods != y.methods {
        "methods"
    } else if (x.seeds, x.first_seed) != (y.seeds, y.first_seed) {
        "seeds"
    } else if x.grid != y.grid {
        "grid"
    } else {
        "configurations"
    }
}

/// One shard file's part, whatever its grid (a protocol's or a sweep's).
struct Part<G, O> {
    name: String,
    code_version: String,
    grid: G,
    shard: Shard,
    outputs: Vec<O>,
}

/// The checks and the reassembly of [`merge`] and [`merge_sweep`]: `jobs`
/// lists a grid's jobs, `job_of` names an output's job, `foreign` says why
/// an output is another run's, `mixed` makes the error of two grids.
fn merge_parts<G: PartialEq + Clone, J: PartialEq, O>(
    parts: Vec<Part<G, O>>,
    grid_problem: impl Fn(&G) -> Option<String>,
    job_count: impl Fn(&G) -> Option<usize>,
    jobs: impl Fn(&G) -> Vec<J>,
    job_of: impl Fn(&O) -> J,
    content: impl Fn(&G, &[O]) -> Option<String>,
    mixed: impl Fn(String, String, &G, &G) -> MergeError,
) -> Result<(G, Vec<O>), MergeError> {
    let Some(first) = parts.first() else { return Err(MergeError::Empty) };
    let (first_name, grid, count) = (first.name.clone(), first.grid.clone(), first.shard.count);
    if let Some(detail) = grid_problem(&grid) {
        return Err(MergeError::BadProtocol { source_name: first_name, detail });
    }
    // A file's counts are outside data: bounded before anything is sized by them.
    if let Some(p) =
        parts.iter().find(|p| p.shard.count == 0 || p.shard.count > Shard::MAX_COUNT || p.shard.index >= p.shard.count)
    {
        return Err(MergeError::BadShard { source_name: p.name.clone(), shard: p.shard });
    }
    let mut by_index: Vec<Option<Part<G, O>>> = (0..count).map(|_| None).collect();
    for part in parts {
        if part.code_version != CODE_VERSION {
            return Err(MergeError::CodeVersion {
                source_name: part.name,
                found: part.code_version,
                first: first_name,
                want: CODE_VERSION.into(),
            });
        }
        if part.grid != grid {
            return Err(mixed(part.name, first_name, &grid, &part.grid));
        }
        if part.shard.count != count || part.shard.index >= count {
            return Err(MergeError::MixedCounts {
                source_name: part.name,
                first: first_name,
                shard: part.shard,
                count,
            });
        }
        let slot = &mut by_index[part.shard.index];
        if let Some(a) = slot {
            return Err(MergeError::Duplicate { index: part.shard.index, a: a.name.clone(), b: part.name });
        }
        *slot = Some(part);
    }
    let missing: Vec<usize> = (0..count).filter(|i| by_index[*i].is_none()).collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing { missing, count });
    }
    // What a file claims sizes nothing before its outputs agree with it: the
    // grid's job count (methods × seeds, without listing the jobs), shard by
    // shard against the outputs each one holds.
    let total = job_count(&grid).ok_or_else(|| MergeError::BadProtocol {
        source_name: first_name.clone(),
        detail: "more jobs than this machine can count".into(),
    })?;
    for part in by_index.iter().flatten() {
        let i = part.shard.index;
        let want = total / count + usize::from(i < total % count);
        if part.outputs.len() != want {
            let detail = format!("{} outputs for {want} jobs of {total}", part.outputs.len());
            return Err(MergeError::WrongJobs { source_name: part.name.clone(), shard: part.shard, detail });
        }
    }
    let all = jobs(&grid);
    let mut want_by_shard: Vec<Vec<J>> = (0..count).map(|_| Vec::new()).collect();
    for (j, job) in all.into_iter().enumerate() {
        want_by_shard[j % count].push(job);
    }
    let mut outputs: Vec<Option<O>> = (0..total).map(|_| None).collect();
    for part in by_index.into_iter().flatten() {
        let want = &want_by_shard[part.shard.index];
        let got: Vec<J> = part.outputs.iter().map(&job_of).collect();
        if &got != want {
            let detail = format!("{} outputs for {} jobs, or in another order", got.len(), want.len());
            return Err(MergeError::WrongJobs { source_name: part.name, shard: part.shard, detail });
        }
        if let Some(detail) = content(&grid, &part.outputs) {
            return Err(MergeError::WrongContent { source_name: part.name, shard: part.shard, detail });
        }
        let positions = (0..total).filter(|j| part.shard.owns(*j));
        for (j, output) in positions.zip(part.outputs) {
            outputs[j] = Some(output);
        }
    }
    Ok((grid, outputs.into_iter().flatten().collect()))
}

/// Merge named sweep shard files (`(name, file)`): the sweep and every
/// run's output in grid order ([`Sweep::jobs`]). The same checks as
/// [`merge`], and the sweep must be its own grid's expansion.
pub fn merge_sweep(files: Vec<(String, SweepShardFile)>) -> Result<(Sweep, Vec<SweepOutput>), MergeError> {
    if let Some((name, f)) = files.first()
        && Sweep::new(f.sweep.spec.clone()).as_ref() != Ok(&f.sweep)
    {
        return Err(MergeError::BadSweep { source_name: name.clone() });
    }
    let parts = files
        .into_iter()
        .map(|(name, f)| Part { name, code_version: f.code_version, grid: f.sweep, shard: f.shard, outputs: f.outputs })
        .collect();
    merge_parts(
        parts,
        |s: &Sweep| {
            s.configurations.iter().find_map(|c| protocol_problem(&c.protocol).map(|d| format!("{}: {d}", c.key)))
        },
        |s: &Sweep| {
            s.configurations.iter().try_fold(0usize, |n, c| {
                c.protocol.methods.len().checked_mul(c.protocol.seeds.len()).and_then(|m| n.checked_add(m))
            })
        },
        |s: &Sweep| {
            s.jobs()
                .into_iter()
                .map(|j| (s.configurations[j.configuration].key.clone(), j.job))
                .collect::<Vec<(String, Job)>>()
        },
        |o: &SweepOutput| (o.configuration.clone(), o.output.job),
        |s: &Sweep, outputs: &[SweepOutput]| {
            let by_key: std::collections::BTreeMap<&str, &Protocol> =
                s.configurations.iter().map(|c| (c.key.as_str(), &c.protocol)).collect();
            outputs.iter().find_map(|o| match by_key.get(o.configuration.as_str()) {
                Some(p) => output_problem(p, &o.output).map(|d| format!("{}: {d}", o.configuration)),
                None => Some(format!("configuration {:?} is not the sweep's", o.configuration)),
            })
        },
        |source_name, first, a, b| MergeError::MixedSweeps { source_name, first, what: sweep_difference(a, b) },
    )
}

/// Merge named shard files (`(name, file)`, the name for messages, e.g. the
/// directory): the protocol and every job's output in grid order.
pub fn merge(files: Vec<(String, ShardFile)>) -> Result<(Protocol, Vec<JobOutput>), MergeError> {
    let parts = files
        .into_iter()
        .map(|(name, f)| Part {
            name,
            code_version: f.code_version,
            grid: f.protocol,
            shard: f.shard,
            outputs: f.outputs,
        })
        .collect();
    merge_parts(
        parts,
        protocol_problem,
        |p: &Protocol| p.methods.len().checked_mul(p.seeds.len()),
        Protocol::jobs,
        |o: &JobOutput| o.job,
        |p: &Protocol, outputs: &[JobOutput]| outputs.iter().find_map(|o| output_problem(p, o)),
        |source_name, first, a, b| MergeError::MixedProtocols { source_name, first, what: difference(a, b) },
    )
}

#[cfg(test)]
mod tests {
    use tawdi::TaskKind;
    use tawdi::alg1::Method;

    use super::*;
    use crate::protocol::Overrides;
    use tawdi::parameter::{EPOCHS, ITERATIONS, TESTS};

    fn protocol(seeds: Vec<u64>) -> Protocol {
        let o = Overrides::new().with(&ITERATIONS, 2).with(&EPOCHS, 2).with(&TESTS, 1);
        Protocol::new(TaskKind::Reaching, &o, vec![Method::TawDi, Method::DartAll, Method::BcAll], seeds).unwrap()
    }

    /// Run `shard`'s jobs and pass its file through its JSON text, as a
    /// shard on another machine would.
    fn shard_file(p: &Protocol, shard: Shard) -> ShardFile {
        let outputs = shard.jobs(p).into_iter().map(|j| p.run_output(j)).collect();
        ShardFile::from_json(&ShardFile::new(p.clone(), shard, outputs).to_json().unwrap()).unwrap()
    }

    fn split(p: &Protocol, count: usize) -> Vec<(String, ShardFile)> {
        (0..count).map(|index| (format!("s{index}"), shard_file(p, Shard { index, count }))).collect()
    }

    #[test]
    fn three_shards_merge_to_the_bytes_of_one_run() {
        let p = protocol(vec![0, 1, 2]);
        let whole: Vec<JobOutput> = p.jobs().into_iter().map(|j| p.run_output(j)).collect();
        let want = crate::report(&p, &whole).unwrap().files;
        for count in [1, 3, 4] {
            let mut files = split(&p, count);
            files.reverse();
            let (merged_protocol, outputs) = merge(files).unwrap();
            assert_eq!(merged_protocol, p);
            // As JSON: a record may hold NaN (no weight in an iteration),
            // which is equal to itself only as bytes.
            let json = |o: &[JobOutput]| serde_json::to_string(o).unwrap();
            assert_eq!(json(&outputs), json(&whole), "{count} shards");
            assert_eq!(crate::report(&merged_protocol, &outputs).unwrap().files, want, "{count} shards");
        }
    }

    #[test]
    fn shards_split_the_grid_round_robin_without_overlap() {
        let p = protocol(vec![0, 1, 2, 3]);
        let all = p.jobs();
        let parts: Vec<Vec<Job>> = (0..5).map(|index| Shard { index, count: 5 }.jobs(&p)).collect();
        let mut seen: Vec<Job> = parts.iter().flatten().copied().collect();
        assert_eq!(seen.len(), all.len());
        seen.sort_by_key(|j| all.iter().position(|a| a == j));
        assert_eq!(seen, all);
        assert!(parts.iter().all(|p| p.len() == 2 || p.len() == 3), "balanced: {parts:?}");
        assert_eq!(Shard::WHOLE.jobs(&p), all);
    }

    #[test]
    fn shard_names_parse_and_absurd_ones_are_refused() {
        assert_eq!("2/5".parse::<Shard>(), Ok(Shard { index: 2, count: 5 }));
        assert_eq!(Shard { index: 2, count: 5 }.to_string(), "2/5");
        for bad in ["5/5", "0/0", "-1/3", "1", "a/b", "1/2/3", "0/100001", ""] {
            let err = bad.parse::<Shard>().unwrap_err();
            assert!(err.to_string().contains("I/N"), "{bad}: {err}");
        }
    }

    #[test]
    fn merge_refuses_missing_duplicate_and_foreign_shards() {
        let p = protocol(vec![0, 1]);
        let files = split(&p, 3);

        let mut missing = files.clone();
        missing.remove(1);
        assert_eq!(merge(missing).unwrap_err(), MergeError::Missing { missing: vec![1], count: 3 });

        let mut twice = files.clone();
        twice.push(("again".into(), files[2].1.clone()));
        assert!(
            matches!(merge(twice).unwrap_err(), MergeError::Duplicate { index: 2, ref a, ref b } if a == "s2" && b == "again")
        );

        let other = protocol(vec![0, 1, 2]);
        let mut mixed = files.clone();
        mixed[1] = ("other".into(), shard_file(&other, Shard { index: 1, count: 3 }));
        let err = merge(mixed).unwrap_err();
        assert!(matches!(err, MergeError::MixedProtocols { what: "seeds", .. }), "{err}");
        assert!(err.to_string().contains("other") && err.to_string().contains("s0"), "{err}");

        let mut config = files.clone();
        config[2].1.protocol.config.temperature *= 2.0;
        assert!(matches!(merge(config).unwrap_err(), MergeError::MixedProtocols { what: "protocol parameters", .. }));

        let mut counts = files.clone();
        counts[0] = ("of-two".into(), shard_file(&p, Shard { index: 0, count: 2 }));
        assert!(matches!(merge(counts).unwrap_err(), MergeError::MixedCounts { .. }));

        let mut short = files.clone();
        short[0].1.outputs.pop();
        assert!(matches!(merge(short).unwrap_err(), MergeError::WrongJobs { .. }));

        let mut absurd = files.clone();
        absurd[0].1.shard = Shard { index: 0, count: usize::MAX };
        assert!(matches!(merge(absurd).unwrap_err(), MergeError::BadShard { .. }));
        let mut beyond = files.clone();
        beyond[1].1.shard = Shard { index: 7, count: 3 };
        assert!(matches!(merge(beyond).unwrap_err(), MergeError::BadShard { .. }));

        let mut version = files;
        version[1].1.code_version = "0.0.0-other".into();
        assert!(matches!(merge(version).unwrap_err(), MergeError::CodeVersion { .. }));
        assert_eq!(merge(Vec::new()).unwrap_err(), MergeError::Empty);
    }

    /// Issue 34, item 7: a shard's content is checked against the protocol
    /// it claims. Shards claiming E = tests = 10⁹ while each job holds 2
    /// episodes and 1 test, a job with 10⁵ iteration records under K = 2,
    /// a protocol of 10¹⁸ seeds (no job list is allocated for it) and a
    /// protocol no run has (β = NaN) are refused, naming the shard.
    #[test]
    fn a_shard_whose_records_do_not_match_its_protocol_is_refused() {
        let p = protocol(vec![0, 1]);
        let files = split(&p, 2);
        assert!(merge(files.clone()).is_ok());
        let claim = |f: &mut ShardFile| {
            f.protocol.config.episodes_per_iteration = 1_000_000_000;
            f.protocol.config.tests_per_iteration = 1_000_000_000;
        };
        let mut big = files.clone();
        big.iter_mut().for_each(|(_, f)| claim(f));
        let err = merge(big).unwrap_err();
        assert!(matches!(err, MergeError::WrongContent { .. }), "{err}");
        assert!(err.to_string().contains("2 collected episodes under E = 1000000000"), "{err}");

        let mut tests = files.clone();
        tests.iter_mut().for_each(|(_, f)| f.protocol.config.tests_per_iteration = 5);
        assert!(merge(tests).unwrap_err().to_string().contains("1 test episodes under tests = 5"));

        let mut long = files.clone();
        let it = long[1].1.outputs[0].summary.iterations[0].clone();
        long[1].1.outputs[0].summary.iterations = vec![it; 100_000];
        let err = merge(long).unwrap_err();
        assert!(err.to_string().contains("100000 iteration records under K = 2"), "{err}");
        assert!(err.to_string().contains("s1"), "names the shard: {err}");

        let mut renumbered = files.clone();
        renumbered[0].1.outputs[1].summary.iterations[1].iteration = 7;
        assert!(merge(renumbered).unwrap_err().to_string().contains("numbered 7"));

        let mut weights = files.clone();
        weights[0].1.outputs[0].summary.iterations[1].policy_weights.push(1.0);
        assert!(matches!(merge(weights).unwrap_err(), MergeError::WrongContent { .. }));

        let mut sigma = files.clone();
        sigma[1].1.outputs[0].summary.iterations[0].sigma = vec![vec![0.0; 3]; 3];
        assert!(merge(sigma).unwrap_err().to_string().contains("not 2 × 2"));

        let mut seeds = files.clone();
        seeds.iter_mut().for_each(|(_, f)| f.protocol.seeds = (0..1_000_000).collect());
        let err = merge(seeds).unwrap_err();
        assert!(matches!(err, MergeError::WrongJobs { .. }), "{err}");
        assert!(err.to_string().contains("for 1500000 jobs of 3000000"), "{err}");

        let mut beta = files.clone();
        beta.iter_mut().for_each(|(_, f)| f.protocol.config.temperature = f64::NAN);
        assert!(matches!(merge(beta).unwrap_err(), MergeError::BadProtocol { .. }));
        let mut none = files.clone();
        none.iter_mut().for_each(|(_, f)| f.protocol.config.iterations = 0);
        assert!(merge(none).unwrap_err().to_string().contains("K (iterations) = 0"));

        let mut stolen = files;
        stolen[0].1.outputs[0].summary.seed = 99;
        assert!(merge(stolen).unwrap_err().to_string().contains("another run's"));
    }

    #[test]
    fn a_foreign_or_newer_file_is_named_as_such() {
        assert!(matches!(ShardFile::from_json("{\"task\": \"reaching\"}"), Err(MergeError::NotAShard(_))));
        assert!(matches!(ShardFile::from_json("not json"), Err(MergeError::Parse(_))));
        let newer = format!("{{\"format\": \"{FORMAT}\", \"version\": 99}}");
        assert_eq!(ShardFile::from_json(&newer).unwrap_err(), MergeError::Version { found: 99, want: VERSION });
    }
}
