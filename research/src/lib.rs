//! `tawdi_research`: the paper's protocol and its report, as a pure library.
//!
//! What `tawdi reproduce` does, minus the threads and the files, so that the
//! CLI, the tests and (later) the app share one implementation:
//!
//! - [`protocol`]: the protocol parameters and the job grid over
//!   methods × seeds ([`Protocol::jobs`]); each [`Job`] is one run of Alg. 1,
//!   a pure function of the task, the configuration and the seed; the runs
//!   assemble into [`tawdi::experiment::Results`] ([`Protocol::results`]).
//! - [`findings`](mod@findings): each of the paper's findings checked against the numbers,
//!   as data ([`Finding`]: claim, [`Verdict`], evidence).
//! - [`markdown`]: `results.md` (protocol, table, findings, diagnostics).
//! - [`paired`]: paired differences over seeds, the interquartile mean
//!   with stratified-bootstrap intervals and the probability of improvement.
//! - [`plots`]: the report's four SVG plots; [`svg`]: the plot primitives.
//! - [`shard`]: a slice of the job grid run elsewhere ([`Shard`], the
//!   `shard.json` format) and the merge of all slices back into one report.
//! - [`sweep`]: sweeps as data — a grid of parameters ([`SweepSpec`], read
//!   from a TOML file by the CLI), its configurations ([`Sweep`]: one
//!   protocol each, keyed), the job grid configuration × method × seed, and
//!   the report across configurations (`sweep.json`, the top `results.md`).
//! - [`report`]: the results and every file of a report, from the jobs' outputs.
//!
//! No I/O, no clock, no threads: it builds for `wasm32-unknown-unknown`
//! and gives the same bytes on every platform.

pub mod findings;
pub mod markdown;
pub mod paired;
pub mod plots;
pub mod protocol;
pub mod shard;
pub mod svg;
pub mod sweep;

pub use findings::{Evidence, Finding, Verdict, findings};
pub use protocol::{DemoPath, Job, JobOutput, Overrides, Protocol, ProtocolError};
pub use shard::{AnyShardFile, MergeError, Merged, Shard, ShardFile, SweepShardFile, merge, merge_any, merge_sweep};
pub use sweep::{Configuration, Sweep, SweepError, SweepJob, SweepOutput, SweepReport, SweepSpec, sweep_report};

/// A report: the results and its files.
#[derive(Clone, Debug)]
pub struct Report {
    /// The summary over seeds.
    pub results: tawdi::experiment::Results,
    /// `(name, contents)`: `results.json`, the plots ([`plots::FILES`]) and
    /// `results.md`, in the order a writer should write them.
    pub files: Vec<(&'static str, String)>,
}

/// The report of the jobs' outputs (any order). The same outputs give the
/// same bytes, however and wherever the jobs ran.
pub fn report(protocol: &Protocol, outputs: &[JobOutput]) -> Result<Report, serde_json::Error> {
    let results = protocol.results(outputs);
    let mut files = vec![("results.json", results_json(&results)?)];
    files.extend(plots::plots(protocol.task, &results, outputs));
    files.push(("results.md", markdown::findings_markdown_with_noise(&results, protocol.demonstration_noise)));
    Ok(Report { results, files })
}

/// `results.json`: the results as pretty-printed JSON with a final newline.
pub fn results_json(results: &tawdi::experiment::Results) -> Result<String, serde_json::Error> {
    Ok(serde_json::to_string_pretty(results)? + "\n")
}
