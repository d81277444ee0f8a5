//! A small mutation fuzzer on stable Rust (no nightly, no libFuzzer): every
//! parser that reads data from outside the process gets millions of inputs
//! derived from valid ones, each run under a time limit, so that a panic, a
//! hang or a broken round trip is found and its input kept.
//!
//! - [`Mutator`] derives inputs from a target's seed corpus (valid inputs made
//!   by the real encoders): bit flips, byte edits, insertions, deletions,
//!   duplication, splicing, truncation, and number tokens swapped for the
//!   values that broke parsers before (`1e39`, `1e308`, `NaN`, `-1`, 2⁶⁴, …).
//! - [`run_target`] feeds them to the target on a worker thread: a panic is
//!   caught and counted, an input that takes longer than the limit is a
//!   hang (the target stops there: a stuck thread cannot be reclaimed), and
//!   a target's own check (a round trip: whatever loads must save and load
//!   again to the same bytes) is a failure.
//! - The first findings of a run are written to the findings folder as
//!   `<target>-<kind>-<n>.bin`.
//!
//! `cargo xtask fuzz [seconds]` runs every target (release build);
//! `cargo xtask test` runs a short pass.
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

pub mod targets;

/// What a target made of one input.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// Parsed, and the properties the target checks hold.
    Accepted,
    /// Refused with an error (the expected outcome for most mutations).
    Refused,
    /// A property broke (e.g. a round trip): a finding.
    Broken(String),
}

/// A target: runs one input through a parser and checks what came out.
pub type Check = fn(&[u8]) -> Verdict;

/// One parser under test.
pub struct Target {
    pub name: &'static str,
    /// Valid inputs the mutations start from.
    pub seeds: Vec<Vec<u8>>,
    pub check: Check,
}

/// The outcome of fuzzing one target.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Report {
    pub target: String,
    pub inputs: u64,
    /// Inputs the parser accepted (the rest were refused with an error).
    pub accepted: u64,
    pub panics: u64,
    pub hangs: u64,
    /// Broken properties (round trips).
    pub failures: u64,
    pub seconds: f64,
    /// The first finding's message, if any.
    pub first_finding: Option<String>,
}

impl Report {
    /// No panic, hang or failure.
    pub fn clean(&self) -> bool {
        self.panics == 0 && self.hangs == 0 && self.failures == 0
    }
}

/// Limits of one fuzzing run of a target.
#[derive(Clone, Debug)]
pub struct Budget {
    /// Stop after this long.
    pub duration: Duration,
    /// Stop after this many inputs.
    pub max_inputs: u64,
    /// An input that takes longer is a hang.
    pub per_input: Duration,
    /// Largest input the mutator makes (bytes).
    pub max_len: usize,
}

impl Default for Budget {
    fn default() -> Self {
        Self {
            duration: Duration::from_secs(5),
            max_inputs: u64::MAX,
            per_input: Duration::from_secs(2),
            max_len: 64 * 1024,
        }
    }
}

/// Number literals that broke or nearly broke parsers: beyond f32, beyond
/// f64, not numbers in JSON, negative, above 2⁵³ and 2⁶⁴, zero and tiny.
const NUMBERS: &[&str] = &[
    "1e39",
    "-1e39",
    "1e308",
    "1e309",
    "NaN",
    "inf",
    "-1",
    "0",
    "-0",
    "1e-45",
    "9007199254740993",
    "18446744073709551615",
    "18446744073709551616",
    "4294967296",
    "65536",
    "100000000",
    "0.5",
];

/// Deterministic input generator from a seed corpus.
pub struct Mutator {
    rng: Pcg64,
    max_len: usize,
}

impl Mutator {
    pub fn new(seed: u64, max_len: usize) -> Self {
        Self { rng: Pcg64::seed_from_u64(seed), max_len: max_len.max(1) }
    }

    /// A new input: a copy of a random seed with 1–8 random mutations.
    pub fn next(&mut self, seeds: &[Vec<u8>]) -> Vec<u8> {
        let mut data = if seeds.is_empty() { Vec::new() } else { seeds[self.rng.random_range(0..seeds.len())].clone() };
        let rounds = self.rng.random_range(1..=8);
        for _ in 0..rounds {
            self.mutate(&mut data, seeds);
        }
        data.truncate(self.max_len);
        data
    }

    fn mutate(&mut self, data: &mut Vec<u8>, seeds: &[Vec<u8>]) {
        let len = data.len();
        let at = |rng: &mut Pcg64, n: usize| if n == 0 { 0 } else { rng.random_range(0..n) };
        match self.rng.random_range(0..10) {
            0 if len > 0 => {
                let i = at(&mut self.rng, len);
                data[i] ^= 1 << self.rng.random_range(0..8);
            }
            1 if len > 0 => {
                let i = at(&mut self.rng, len);
                data[i] = *[0u8, 0xff, 0x7f, 0x80, b'"', b'{', b'}', b'[', b']', b',', b'\n', b'-', b'e']
                    .get(self.rng.random_range(0..13))
                    .unwrap_or(&0);
            }
            2 => {
                let i = at(&mut self.rng, len + 1);
                let n = self.rng.random_range(1..=16);
                let bytes: Vec<u8> = (0..n).map(|_| self.rng.random()).collect();
                data.splice(i..i, bytes);
            }
            3 if len > 0 => {
                let i = at(&mut self.rng, len);
                let n = self.rng.random_range(1..=(len - i).min(64));
                data.drain(i..i + n);
            }
            4 if len > 0 => {
                // Duplicate a stretch (repeated lines, fields, bodies).
                let i = at(&mut self.rng, len);
                let n = self.rng.random_range(1..=(len - i).min(256));
                let piece: Vec<u8> = data[i..i + n].to_vec();
                let j = at(&mut self.rng, len + 1);
                data.splice(j..j, piece);
            }
            5 if !seeds.is_empty() => {
                // Splice the tail of another seed.
                let other = &seeds[self.rng.random_range(0..seeds.len())];
                let i = at(&mut self.rng, len + 1);
                let j = at(&mut self.rng, other.len() + 1);
                data.truncate(i);
                data.extend_from_slice(&other[j..]);
            }
            6 if len > 0 => {
                let i = at(&mut self.rng, len);
                data.truncate(i);
            }
            7 | 8 => self.swap_number(data),
            _ => {
                // An interesting little-endian integer over 4 bytes (lengths, counts).
                if len >= 4 {
                    let i = at(&mut self.rng, len - 3);
                    let v: u32 = *[0u32, 1, 0xffff, 0x7fff_ffff, 0xffff_ffff, 0x8000_0000, 1400, 65535]
                        .get(self.rng.random_range(0..8))
                        .unwrap_or(&0);
                    data[i..i + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
        }
    }

    /// Replace one ASCII number token with an interesting literal.
    fn swap_number(&mut self, data: &mut Vec<u8>) {
        let starts: Vec<usize> = (0..data.len())
            .filter(|&i| {
                (data[i].is_ascii_digit() || data[i] == b'-') && (i == 0 || !data[i - 1].is_ascii_alphanumeric())
            })
            .collect();
        if starts.is_empty() {
            return;
        }
        let s = starts[self.rng.random_range(0..starts.len())];
        let mut e = s + 1;
        while e < data.len() && matches!(data[e], b'0'..=b'9' | b'.' | b'e' | b'E' | b'+' | b'-') {
            e += 1;
        }
        let lit = NUMBERS[self.rng.random_range(0..NUMBERS.len())];
        data.splice(s..e, lit.bytes());
    }
}

/// Inputs kept per target and run.
const MAX_SAVED: u64 = 16;

enum Outcome {
    Handled { accepted: bool },
    Failed(String),
    Panicked(String),
}

fn run_one(check: Check, input: &[u8]) -> Outcome {
    match catch_unwind(AssertUnwindSafe(|| check(input))) {
        Ok(Verdict::Accepted) => Outcome::Handled { accepted: true },
        Ok(Verdict::Refused) => Outcome::Handled { accepted: false },
        Ok(Verdict::Broken(why)) => Outcome::Failed(why),
        Err(p) => Outcome::Panicked(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into()),
        ),
    }
}

/// Fuzz `target` within `budget`, with the mutator seeded by `seed`;
/// findings are written to `findings` (if given).
///
/// The target runs on a worker thread; the caller waits at most
/// `budget.per_input` for each input. A hang ends the target's run (the
/// worker is left behind, still running, and the process should exit soon).
pub fn run_target(target: &Target, budget: &Budget, seed: u64, findings: Option<&Path>) -> Report {
    let started = Instant::now();
    let mut report = Report { target: target.name.to_string(), ..Default::default() };
    let mut mutator = Mutator::new(seed, budget.max_len);
    let (to_worker, inputs) = mpsc::sync_channel::<Vec<u8>>(1);
    let (to_main, outcomes) = mpsc::sync_channel::<Outcome>(1);
    let check = target.check;
    let worker = std::thread::Builder::new().name(format!("fuzz-{}", target.name)).spawn(move || {
        while let Ok(input) = inputs.recv() {
            if to_main.send(run_one(check, &input)).is_err() {
                break;
            }
        }
    });
    if worker.is_err() {
        report.first_finding = Some("could not start the worker thread".into());
        report.failures = 1;
        return report;
    }
    // The seeds themselves first: they must be accepted.
    let mut queue: Vec<Vec<u8>> = target.seeds.clone();
    queue.reverse();
    let mut n_found = 0u64;
    let mut save = |kind: &str, input: &[u8], why: &str, report: &mut Report| {
        if report.first_finding.is_none() {
            report.first_finding = Some(format!("{kind}: {why}"));
        }
        // Keep the first few inputs of each kind: enough to reproduce, not a flood.
        if let Some(dir) = findings.filter(|_| n_found < MAX_SAVED) {
            let _ = std::fs::create_dir_all(dir);
            let path: PathBuf = dir.join(format!("{}-{kind}-{n_found}.bin", target.name));
            let _ = std::fs::write(&path, input);
        }
        n_found += 1;
    };
    while report.inputs < budget.max_inputs && started.elapsed() < budget.duration {
        let input = queue.pop().unwrap_or_else(|| mutator.next(&target.seeds));
        let is_seed = report.inputs < target.seeds.len() as u64;
        if to_worker.send(input.clone()).is_err() {
            break;
        }
        report.inputs += 1;
        match outcomes.recv_timeout(budget.per_input) {
            Ok(Outcome::Handled { accepted }) => {
                report.accepted += u64::from(accepted);
                if is_seed && !accepted {
                    report.failures += 1;
                    save("failure", &input, "a seed input was refused", &mut report);
                }
            }
            Ok(Outcome::Failed(why)) => {
                report.failures += 1;
                save("failure", &input, &why, &mut report);
            }
            Ok(Outcome::Panicked(why)) => {
                report.panics += 1;
                save("panic", &input, &why, &mut report);
            }
            Err(_) => {
                report.hangs += 1;
                let why = format!("no answer within {:?}", budget.per_input);
                save("hang", &input, &why, &mut report);
                break;
            }
        }
    }
    report.seconds = started.elapsed().as_secs_f64();
    report
}

/// Silence the default panic message while fuzzing (panics are counted and
/// their inputs kept instead).
pub fn quiet_panics() {
    std::panic::set_hook(Box::new(|_| {}));
}

/// A markdown table of reports.
pub fn table(reports: &[Report]) -> String {
    let mut s = String::from(
        "| parser | inputs | accepted | panics | hangs | round-trip failures | inputs/s |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.0} |\n",
            r.target,
            r.inputs,
            r.accepted,
            r.panics,
            r.hangs,
            r.failures,
            r.inputs as f64 / r.seconds.max(1e-9)
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fast(inputs: u64) -> Budget {
        Budget {
            duration: Duration::from_secs(20),
            max_inputs: inputs,
            per_input: Duration::from_millis(200),
            max_len: 256,
        }
    }

    fn picky(input: &[u8]) -> Verdict {
        if input.first() == Some(&b'{') { Verdict::Accepted } else { Verdict::Refused }
    }

    #[test]
    fn the_mutator_is_deterministic_and_changes_its_inputs() {
        let seeds = vec![br#"{"a":[1.5,2,-3]}"#.to_vec()];
        let (mut m1, mut m2) = (Mutator::new(5, 256), Mutator::new(5, 256));
        let a: Vec<Vec<u8>> = (0..200).map(|_| m1.next(&seeds)).collect();
        let b: Vec<Vec<u8>> = (0..200).map(|_| m2.next(&seeds)).collect();
        assert_eq!(a, b);
        assert!(a.iter().filter(|x| **x != seeds[0]).count() > 150);
        assert!(a.iter().all(|x| x.len() <= 256));
        // The number swap reaches the literals that broke parsers before.
        assert!(a.iter().any(|x| x.windows(4).any(|w| w == b"1e39" || w == b"1e30" || w == b"NaN,")));
    }

    #[test]
    fn a_clean_target_reports_no_findings() {
        let t = Target { name: "picky", seeds: vec![b"{}".to_vec()], check: picky };
        let r = run_target(&t, &fast(2000), 1, None);
        assert_eq!(r.inputs, 2000);
        assert!(r.clean(), "{r:?}");
        assert!(r.accepted >= 1 && r.accepted < 2000);
    }

    #[test]
    fn panics_hangs_and_broken_round_trips_are_found() {
        fn panicky(input: &[u8]) -> Verdict {
            if input.contains(&0xff) {
                panic!("0xff");
            }
            Verdict::Accepted
        }
        fn sleepy(input: &[u8]) -> Verdict {
            if input.len() != 2 {
                std::thread::sleep(Duration::from_millis(1500));
            }
            Verdict::Accepted
        }
        fn lossy(input: &[u8]) -> Verdict {
            if input.len() > 2 { Verdict::Broken("too long".into()) } else { Verdict::Accepted }
        }
        quiet_panics();
        let dir = std::env::temp_dir().join(format!("tawdi-fuzz-test-{}", std::process::id()));
        let seeds = vec![b"{}".to_vec()];
        let p =
            run_target(&Target { name: "panicky", seeds: seeds.clone(), check: panicky }, &fast(3000), 2, Some(&dir));
        assert!(p.panics > 0 && p.hangs == 0, "{p:?}");
        assert!(dir.join("panicky-panic-0.bin").exists());
        let h = run_target(&Target { name: "sleepy", seeds: seeds.clone(), check: sleepy }, &fast(3000), 3, None);
        assert_eq!(h.hangs, 1, "{h:?}");
        assert!(h.inputs < 3000, "a hang ends the target's run");
        let l = run_target(&Target { name: "lossy", seeds, check: lossy }, &fast(500), 4, None);
        assert!(l.failures > 0 && !l.clean(), "{l:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_seed_the_parser_refuses_is_a_finding() {
        let t = Target { name: "picky", seeds: vec![b"not json".to_vec()], check: picky };
        let r = run_target(&t, &fast(10), 1, None);
        assert!(r.failures >= 1, "{r:?}");
    }
}
