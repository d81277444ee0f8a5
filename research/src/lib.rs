//! `tawdi_research`: the paper's protocol and its report, as a pure library.
//!
//! What `tawdi reproduce` does, minus the threads and the files, so that the
//! CLI, the tests and (later) the app share one implementation:
//!
//! - [`protocol`]: the protocol parameters and the job grid over
//!   methods × seeds ([`Protocol::jobs`]); each [`Job`] is one run of Alg. 1,
//!   a pure function of the task, the configuration and the seed; the runs
//!   assemble into [`tawdi::experiment::Results`] ([`Protocol::results`]).
//! - [`findings`]: each of the paper's findings checked against the numbers,
//!   as data ([`Finding`]: claim, [`Verdict`], evidence).
//! - [`markdown`]: `results.md` (protocol, table, findings, diagnostics).
//! - [`plots`]: the report's four SVG plots; [`svg`]: the plot primitives.
//!
//! No I/O, no clock, no threads: it builds for `wasm32-unknown-unknown`
//! and gives the same bytes on every platform.

pub mod findings;
pub mod markdown;
pub mod plots;
pub mod protocol;
pub mod svg;

pub use findings::{Evidence, Finding, Verdict, findings};
pub use protocol::{Job, Overrides, Protocol, ProtocolError};

/// `results.json`: the results as pretty-printed JSON with a final newline.
pub fn results_json(results: &tawdi::experiment::Results) -> Result<String, serde_json::Error> {
    Ok(serde_json::to_string_pretty(results)? + "\n")
}
