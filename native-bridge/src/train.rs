//! Alg. 1's updates from recorded episodes, with the core's own functions.
//!
//! The episodes of iterations `0..=k` (recorded by `tawdi record`) become the
//! learner's data set; the learner's history is rebuilt from them (Σ_i and the
//! achievements of each past iteration), and then exactly the simulator's
//! steps run: [`tawdi::alg1::Learner::update_policy`] (weights and
//! Eq. (rw_dart_policy)) and [`tawdi::alg1::Learner::update_disturbance`]
//! (Eq. (rw_dart_disturbance) via Eq. (loss_dart)), giving π^k and Σ_{k+1}.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tawdi::alg1::{IterationRecord, Learner, Method, MethodConfig};
use tawdi::dataset::Dataset;
use tawdi::disturbance::SigmaError;
use tawdi::linalg::Matrix;
use tawdi::policy::TrainingError;
use tawdi::{Disturbance, Policy};

/// The disturbance file written by `train` and read by `record`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SigmaFile {
    pub format: String,
    /// The iteration this Σ is for (`k + 1` after training on iteration k).
    pub iteration: usize,
    pub sigma: Vec<Vec<f64>>,
    pub trace: f64,
}

impl SigmaFile {
    pub const FORMAT: &'static str = "tawdi-sigma";
    /// The largest `sigma.json` read (a Σ of a handful of actions is < 1 KiB).
    pub const MAX_BYTES: u64 = 1 << 20;

    pub fn new(iteration: usize, d: &Disturbance) -> Self {
        Self { format: Self::FORMAT.into(), iteration, sigma: d.sigma.rows(), trace: d.trace() }
    }

    /// The Σ of the file, checked: square, `dim × dim` (if given), finite,
    /// symmetric, positive semi-definite and within `max_trace`.
    pub fn disturbance(&self, dim: Option<usize>, max_trace: Option<f64>) -> Result<Disturbance, SigmaError> {
        Disturbance::checked(&self.sigma, dim, max_trace)
    }

    /// Parse a `sigma.json`: the format tag, then the checks of
    /// [`SigmaFile::disturbance`].
    pub fn parse(
        bytes: &[u8],
        dim: Option<usize>,
        max_trace: Option<f64>,
    ) -> Result<(Self, Disturbance), SigmaParseError> {
        let f: SigmaFile = serde_json::from_slice(bytes).map_err(SigmaParseError::Json)?;
        if f.format != Self::FORMAT {
            return Err(SigmaParseError::Format { got: f.format });
        }
        let d = f.disturbance(dim, max_trace)?;
        Ok((f, d))
    }

    /// Read the `sigma.json` at `path` for a task of `dim` actions under the
    /// safety layer's cap `max_trace`: a file named like `train`'s output
    /// only as part of a whole unit of its outputs ([`check_output_file`]),
    /// a regular file of at most [`SigmaFile::MAX_BYTES`], then
    /// [`SigmaFile::parse`] (a Σ above the cap is refused, not scaled).
    pub fn read(path: &Path, dim: usize, max_trace: Option<f64>) -> Result<(Self, Disturbance), SigmaFileError> {
        check_output_file(path)?;
        let bytes = crate::fsio::read_regular_bounded(path, Self::MAX_BYTES, "sigma file")?;
        Self::parse(&bytes, Some(dim), max_trace)
            .map_err(|source| SigmaFileError::Parse { path: path.to_path_buf(), source })
    }

    /// Σ_k to inject into the demonstrations of iteration `iteration`: Σ = 0
    /// without a file, else the file's ([`SigmaFile::read`]). A file made
    /// for another iteration is used and said so
    /// ([`InjectedSigma::mismatch`]): recording an iteration again with the
    /// Σ of another is a choice, not an error.
    pub fn injected(
        path: Option<&Path>,
        iteration: usize,
        dim: usize,
        max_trace: Option<f64>,
    ) -> Result<InjectedSigma, SigmaFileError> {
        let Some(path) = path else {
            return Ok(InjectedSigma { disturbance: Disturbance::zero(dim), mismatch: None });
        };
        let (f, disturbance) = Self::read(path, dim, max_trace)?;
        let mismatch = (f.iteration != iteration).then(|| IterationMismatch {
            path: path.to_path_buf(),
            file: f.iteration,
            recording: iteration,
        });
        Ok(InjectedSigma { disturbance, mismatch })
    }
}

/// Why bytes are not a usable `sigma.json` ([`SigmaFile::parse`]).
#[derive(Debug, thiserror::Error)]
pub enum SigmaParseError {
    #[error("not a sigma file: {0}")]
    Json(serde_json::Error),
    #[error("format {got:?} is not {:?}", SigmaFile::FORMAT)]
    Format { got: String },
    /// The Σ fails a check (its shape, finiteness, symmetry, PSD, the cap).
    #[error(transparent)]
    Sigma(#[from] SigmaError),
}

/// Why [`SigmaFile::read`] does not use a file.
#[derive(Debug, thiserror::Error)]
pub enum SigmaFileError {
    /// A `sigma.json` of `train` that is not part of a whole unit of its outputs.
    #[error(transparent)]
    Outputs(#[from] OutputsError),
    /// Not a regular file, too large, or unreadable (the error names it).
    #[error(transparent)]
    Read(#[from] crate::fsio::ReadError),
    #[error("{path}: {source}")]
    Parse { path: PathBuf, source: SigmaParseError },
}

/// The Σ of [`SigmaFile::injected`].
#[derive(Clone, Debug, PartialEq)]
pub struct InjectedSigma {
    pub disturbance: Disturbance,
    /// The file is Σ for another iteration than the one recorded.
    pub mismatch: Option<IterationMismatch>,
}

/// A `sigma.json` of another iteration than the one being recorded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{path} is Σ for iteration {file}, recording iteration {recording}")]
pub struct IterationMismatch {
    pub path: PathBuf,
    /// The iteration the file is for.
    pub file: usize,
    /// The iteration being recorded.
    pub recording: usize,
}

/// What training produced.
#[derive(Debug)]
pub struct TrainOutcome {
    pub iteration: usize,
    pub policy: Option<Policy>,
    /// Σ_{k+1} (capped).
    pub next_sigma: Disturbance,
    pub record: IterationRecord,
    pub num_trajectories: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("no complete episodes to train on")]
    Empty,
    #[error("episodes disagree on dimensions ({0})")]
    Dimensions(String),
    #[error("episode {episode} of iteration {iteration}: {source}")]
    Sigma { iteration: usize, episode: usize, source: SigmaError },
    #[error("the episodes have obs_dim {obs_dim} and action_dim {action_dim}: nothing to learn")]
    EmptyDimensions { obs_dim: usize, action_dim: usize },
    #[error("training failed: {0}")]
    Policy(#[from] TrainingError),
    #[error("no policy was trained: no step of a trajectory with weight > 0 (steps in scope: 0)")]
    NoPolicy,
    #[error("training diverged: loss {loss} at epoch {epoch} is not finite; nothing was written")]
    NonFiniteLoss { epoch: usize, loss: f64 },
    #[error("the estimated Σ_{{k+1}} is not usable: {0}")]
    NextSigma(SigmaError),
}

/// The largest observation and action dimensions `train` accepts from a
/// header (the policy's first layer is `obs_dim × 64`, Σ is `action_dim²`).
pub const MAX_OBS_DIM: usize = 1 << 16;
pub const MAX_ACTION_DIM: usize = 1 << 10;

/// Train π^k and estimate Σ_{k+1} from `dataset` (iterations 0..=k, k the
/// highest iteration present).
pub fn train_iteration(
    dataset: &Dataset,
    method: Method,
    config: &MethodConfig,
    seed: u64,
    max_sigma_trace: Option<f64>,
) -> Result<TrainOutcome, TrainError> {
    train_iteration_with_progress(dataset, method, config, seed, max_sigma_trace, &mut |_, _| {})
}

/// [`train_iteration`], calling `progress(epochs_done, epochs)` after each
/// training epoch (the same result: training in epoch-sized steps is the
/// same sequence of batches).
pub fn train_iteration_with_progress(
    dataset: &Dataset,
    method: Method,
    config: &MethodConfig,
    seed: u64,
    max_sigma_trace: Option<f64>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<TrainOutcome, TrainError> {
    let first = dataset.trajectories.first().ok_or(TrainError::Empty)?;
    let (od, ad) = (first.header.obs_dim, first.header.action_dim);
    if let Some(t) = dataset.trajectories.iter().find(|t| t.header.obs_dim != od || t.header.action_dim != ad) {
        return Err(TrainError::Dimensions(format!("{}x{} vs {}x{}", od, ad, t.header.obs_dim, t.header.action_dim)));
    }
    if od == 0 || ad == 0 {
        return Err(TrainError::EmptyDimensions { obs_dim: od, action_dim: ad });
    }
    if od > MAX_OBS_DIM || ad > MAX_ACTION_DIM {
        return Err(TrainError::Dimensions(format!(
            "{od}x{ad} is beyond {MAX_OBS_DIM}x{MAX_ACTION_DIM} (the bridge's tasks have 31x3 and 2x2)"
        )));
    }
    // Every header's Σ is data from outside: checked before any use.
    let mut sigmas = Vec::with_capacity(dataset.len());
    for t in &dataset.trajectories {
        let d = Disturbance::checked(&t.header.sigma, Some(ad), max_sigma_trace)
            .map_err(|source| TrainError::Sigma { iteration: t.header.iteration, episode: t.header.episode, source })?;
        sigmas.push(d);
    }
    let k = dataset.trajectories.iter().map(|t| t.header.iteration).max().unwrap_or(0);
    // Rebuild the history of iterations 0..k from the logs.
    let mut history = Vec::with_capacity(k);
    for i in 0..k {
        let of_i: Vec<_> = dataset.trajectories.iter().filter(|t| t.header.iteration == i).collect();
        let sigma = dataset
            .trajectories
            .iter()
            .zip(&sigmas)
            .find(|(t, _)| t.header.iteration == i)
            .map(|(_, d)| d.sigma.clone())
            .unwrap_or_else(|| Matrix::zeros(ad));
        let mut record = IterationRecord::new(i, &sigma);
        record.collected_achievements = of_i.iter().map(|t| t.achievement()).collect();
        history.push(record);
    }
    // Σ_k in force for iteration k (recorded in its episodes' headers).
    let sigma_k = match dataset.trajectories.iter().zip(&sigmas).find(|(t, _)| t.header.iteration == k) {
        Some((_, d)) => d.clone(),
        None => Disturbance::zero(ad),
    };
    let mut learner = Learner::new(method, config.clone(), seed, od, ad).resume(history, dataset.clone(), sigma_k);
    let mut trainer = learner.try_start_training()?;
    if let Some(t) = trainer.as_mut() {
        let epochs = config.policy.epochs;
        while !t.step_batches(t.batches_per_epoch().max(1)) {
            progress(t.epoch().min(epochs), epochs);
        }
        progress(epochs, epochs);
    }
    learner.finish_training(trainer);
    if learner.policy().is_none() {
        return Err(TrainError::NoPolicy);
    }
    learner.update_disturbance();
    learner.cap_disturbance(max_sigma_trace);
    let next_sigma = learner.disturbance().clone();
    tawdi::disturbance::validate_sigma(&next_sigma.sigma, max_sigma_trace).map_err(TrainError::NextSigma)?;
    learner.end_iteration();
    let record = learner.history().last().cloned().ok_or(TrainError::Empty)?;
    if let Some((epoch, &loss)) = record.train_losses.iter().enumerate().find(|(_, l)| !l.is_finite()) {
        return Err(TrainError::NonFiniteLoss { epoch, loss });
    }
    let policy = learner.policy().cloned();
    Ok(TrainOutcome { iteration: k, policy, next_sigma, num_trajectories: dataset.len(), record })
}

/// The names of `train`'s outputs in its output directory.
pub const POLICY_FILE: &str = "policy.safetensors";
pub const SIGMA_FILE: &str = "sigma.json";
pub const RECORD_FILE: &str = "train.json";
/// The manifest that makes the three one unit: written last, checked on read.
pub const MANIFEST_FILE: &str = "outputs.json";

/// `outputs.json`: the iteration and the SHA-256 of each output file. It is
/// renamed into place after the three files, so a manifest that matches all
/// three says they are one training's outputs; a reader
/// ([`check_output_file`]) takes none of them otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputsManifest {
    pub format: String,
    /// The iteration k of π^k (`sigma.json` is Σ_{k+1}).
    pub iteration: usize,
    /// File name → SHA-256 of its bytes (lower-case hex).
    pub files: std::collections::BTreeMap<String, String>,
}

impl OutputsManifest {
    pub const FORMAT: &'static str = "tawdi-train-outputs";
    /// A manifest is a few hundred bytes.
    pub const MAX_BYTES: u64 = 64 << 10;
    /// The largest output file checked against it.
    pub const MAX_FILE_BYTES: u64 = 256 << 20;
}

/// Why an output of `train` is not used.
#[derive(Debug, thiserror::Error)]
pub enum OutputsError {
    #[error(
        "{dir}: {name} is one of `tawdi train`'s outputs but there is no {MANIFEST_FILE} beside it: a train was \
         interrupted before its outputs were complete (or the file was copied without it); run `tawdi train` again"
    )]
    NoManifest { dir: String, name: String },
    #[error(
        "{dir}: {name} is not the one {MANIFEST_FILE} names ({why}): a `tawdi train` was interrupted between its \
         renames, so these files are not one training's outputs; run `tawdi train` again"
    )]
    Torn { dir: String, name: String, why: String },
    #[error("{dir}/{MANIFEST_FILE}: {source}")]
    BadManifest {
        dir: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// A step of [`write_outputs_with`], for tests that stop it there (as a
/// kill would): before renaming the file of that name into place, and
/// `"done"` after the last rename.
pub type StepHook<'a> = &'a mut dyn FnMut(&str);

/// Write `policy.safetensors`, `sigma.json` and `train.json` into `out` as
/// one unit: all three and `outputs.json` (their SHA-256s) to temporary
/// files first, `fsync`ed; then the three renamed into place, and the
/// manifest last ([`crate::fsio::write_all_atomic`] in that order). A crash
/// at any point leaves either the previous unit, or files that no longer
/// match the manifest (or no manifest at all), which the readers refuse
/// ([`check_output_file`]): never an older policy used beside a newer Σ.
/// Without a policy nothing is written.
pub fn write_outputs(out: &Path, outcome: &TrainOutcome) -> std::io::Result<()> {
    write_outputs_with(out, outcome, &mut |_| {})
}

/// [`write_outputs`] with a hook called at every step.
pub fn write_outputs_with(out: &Path, outcome: &TrainOutcome, step: StepHook<'_>) -> std::io::Result<()> {
    let Some(p) = &outcome.policy else {
        return Err(std::io::Error::other("no policy to write (nothing written)"));
    };
    let sigma = SigmaFile::new(outcome.iteration + 1, &outcome.next_sigma);
    let mut files = vec![
        (out.join(POLICY_FILE), p.to_safetensors()),
        (out.join(SIGMA_FILE), pretty_json(&sigma)?),
        (out.join(RECORD_FILE), pretty_json(&outcome.record)?),
    ];
    let manifest = OutputsManifest {
        format: OutputsManifest::FORMAT.into(),
        iteration: outcome.iteration,
        files: files
            .iter()
            .map(|(path, bytes)| {
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                (name, sha256_hex(bytes))
            })
            .collect(),
    };
    files.push((out.join(MANIFEST_FILE), pretty_json(&manifest)?));
    std::fs::create_dir_all(out)?;
    crate::fsio::write_all_atomic_with(&files, step)
}

/// Whether `path` may be used as an output of `train`: a file named
/// `policy.safetensors`, `sigma.json` or `train.json` is taken only if the
/// `outputs.json` beside it lists it with its SHA-256 and every other file
/// it lists matches too (the unit is whole); any other name is not train's
/// and is not checked. Used by `record --sigma` and `deploy --policy`.
pub fn check_output_file(path: &Path) -> Result<(), OutputsError> {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else { return Ok(()) };
    if ![POLICY_FILE, SIGMA_FILE, RECORD_FILE].contains(&name) {
        return Ok(());
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let shown = dir.display().to_string();
    let manifest_path = dir.join(MANIFEST_FILE);
    if !manifest_path.exists() {
        return Err(OutputsError::NoManifest { dir: shown, name: name.into() });
    }
    let bad = |e: Box<dyn std::error::Error + Send + Sync>| OutputsError::BadManifest { dir: shown.clone(), source: e };
    let bytes = crate::fsio::read_regular_bounded(&manifest_path, OutputsManifest::MAX_BYTES, "train manifest")
        .map_err(|e| bad(Box::new(e)))?;
    let m: OutputsManifest = serde_json::from_slice(&bytes).map_err(|e| bad(Box::new(e)))?;
    if m.format != OutputsManifest::FORMAT {
        return Err(bad(format!("format {:?} is not {:?}", m.format, OutputsManifest::FORMAT).into()));
    }
    if !m.files.contains_key(name) {
        return Err(OutputsError::Torn { dir: shown, name: name.into(), why: "it does not list it".into() });
    }
    for (file, want) in &m.files {
        let torn = |why: String| OutputsError::Torn { dir: shown.clone(), name: file.clone(), why };
        if file.contains('/') || file.contains('\\') || file == ".." {
            return Err(bad(format!("{file:?} is not a file name").into()));
        }
        let got = crate::fsio::read_regular_bounded(&dir.join(file), OutputsManifest::MAX_FILE_BYTES, "train output")
            .map_err(|e| torn(e.to_string()))?;
        if &sha256_hex(&got) != want {
            return Err(torn("its SHA-256 differs".into()));
        }
    }
    Ok(())
}

/// Pretty JSON with a trailing newline.
fn pretty_json<T: Serialize>(v: &T) -> std::io::Result<Vec<u8>> {
    let mut bytes = serde_json::to_vec_pretty(v).map_err(std::io::Error::other)?;
    bytes.push(b'\n');
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::dataset::{EpisodeFooter, EpisodeHeader, Rollout, Trajectory};

    fn dataset(steps: usize, sigma: Vec<Vec<f64>>, value: f32) -> Dataset {
        let trajectories = (0..2)
            .map(|e| {
                let mut h = EpisodeHeader::new(
                    "reaching",
                    if e == 0 { "optimal" } else { "sub_optimal" },
                    Rollout::Demonstrator,
                    2,
                    2,
                );
                h.episode = e;
                h.sigma = sigma.clone();
                let mut tau = Trajectory::new(h);
                for t in 0..steps {
                    let x = t as f32 * value;
                    tau.push(&[x, -x], &[value, -value], &[value, -value], 0);
                }
                tau.footer = EpisodeFooter { steps, achievement: -(e as f64), extra: Default::default() };
                tau
            })
            .collect();
        Dataset { trajectories }
    }

    fn config(epochs: usize) -> MethodConfig {
        let mut c = MethodConfig::for_task(&tawdi::TaskKind::Reaching.scenario().defaults);
        c.policy.epochs = epochs;
        c
    }

    #[test]
    fn a_huge_sigma_in_a_header_is_an_error_not_a_hang() {
        let ds = dataset(4, vec![vec![1e308, 0.0], vec![0.0, 1e308]], 0.5);
        let e = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap_err();
        assert!(matches!(e, TrainError::Sigma { source: SigmaError::AboveCap { .. }, .. }), "{e}");
        // Without a configured cap the core's limit applies.
        let e = train_iteration(&ds, Method::TawDi, &config(2), 1, None).unwrap_err();
        assert!(matches!(e, TrainError::Sigma { .. }), "{e}");
    }

    fn sigma_json(iteration: usize, rows: &str) -> String {
        format!(r#"{{"format":"tawdi-sigma","iteration":{iteration},"sigma":{rows},"trace":0}}"#)
    }

    /// `record --sigma`'s path through the library: a Σ over the safety
    /// layer's cap is refused (not scaled down), as are a wrong shape, a
    /// wrong format tag, JSON that is not a sigma file and a file too large;
    /// the error names the file and keeps the core's reason.
    #[test]
    fn reading_a_sigma_file_refuses_what_the_safety_layer_would_not_inject() {
        let dir = std::env::temp_dir().join(format!("tawdi-sigma-read-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let ok = write("ok.json", &sigma_json(1, "[[0.1,0],[0,0.2]]"));
        let (f, d) = SigmaFile::read(&ok, 2, Some(0.5)).unwrap();
        assert_eq!((f.iteration, d.trace()), (1, 0.1 + 0.2));
        let above = write("above.json", &sigma_json(1, "[[0.4,0],[0,0.4]]"));
        let e = SigmaFile::read(&above, 2, Some(0.5)).unwrap_err();
        assert!(
            matches!(&e, SigmaFileError::Parse { source: SigmaParseError::Sigma(SigmaError::AboveCap { .. }), .. }),
            "{e}"
        );
        assert!(e.to_string().starts_with(&format!("{}: tr Σ", above.display())), "{e}");
        assert!(SigmaFile::read(&above, 2, Some(1.0)).is_ok(), "under a looser cap");
        let e = SigmaFile::read(&ok, 3, Some(0.5)).unwrap_err();
        assert!(matches!(
            &e,
            SigmaFileError::Parse { source: SigmaParseError::Sigma(SigmaError::Dimension { .. }), .. }
        ));
        let tag = write("tag.json", &sigma_json(1, "[[0.1,0],[0,0.2]]").replace("tawdi-sigma", "other"));
        let e = SigmaFile::read(&tag, 2, Some(0.5)).unwrap_err();
        assert!(matches!(&e, SigmaFileError::Parse { source: SigmaParseError::Format { got }, .. } if got == "other"));
        let e = SigmaFile::read(&write("junk.json", "[1, 2]"), 2, Some(0.5)).unwrap_err();
        assert!(e.to_string().contains("not a sigma file"), "{e}");
        let big = write("big.json", &" ".repeat(SigmaFile::MAX_BYTES as usize + 1));
        let e = SigmaFile::read(&big, 2, Some(0.5)).unwrap_err();
        assert!(matches!(e, SigmaFileError::Read(crate::fsio::ReadError::TooLarge { .. })), "{e}");
        // A lone sigma.json, not part of a unit of train's outputs.
        let lone = write(SIGMA_FILE, &sigma_json(1, "[[0.1,0],[0,0.2]]"));
        assert!(matches!(SigmaFile::read(&lone, 2, Some(0.5)), Err(SigmaFileError::Outputs(_))));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_injected_sigma_is_zero_without_a_file_and_says_when_the_iteration_differs() {
        let none = SigmaFile::injected(None, 3, 2, Some(0.5)).unwrap();
        assert_eq!(none, InjectedSigma { disturbance: Disturbance::zero(2), mismatch: None });
        let dir = std::env::temp_dir().join(format!("tawdi-sigma-injected-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.json");
        std::fs::write(&p, sigma_json(1, "[[0.1,0],[0,0.2]]")).unwrap();
        let same = SigmaFile::injected(Some(&p), 1, 2, Some(0.5)).unwrap();
        assert_eq!((same.disturbance.trace(), same.mismatch), (0.1 + 0.2, None));
        let other = SigmaFile::injected(Some(&p), 2, 2, Some(0.5)).unwrap();
        let m = other.mismatch.unwrap();
        assert_eq!((m.file, m.recording), (1, 2));
        assert_eq!(m.to_string(), format!("{} is Σ for iteration 1, recording iteration 2", p.display()));
        assert!(SigmaFile::injected(Some(&p), 1, 2, Some(0.1)).is_err(), "the cap applies");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn zero_steps_give_no_policy_and_an_error() {
        let ds = dataset(0, vec![vec![0.0; 2]; 2], 0.5);
        assert!(matches!(train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)), Err(TrainError::NoPolicy)));
        // Dimensions from a header: 0 and absurd sizes are errors, not NaN losses or huge allocations.
        let mut ds = dataset(0, vec![], 0.5);
        for t in &mut ds.trajectories {
            t.header.obs_dim = 0;
            t.header.action_dim = 0;
        }
        let e = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap_err();
        assert!(matches!(e, TrainError::EmptyDimensions { .. }), "{e}");
        for t in &mut ds.trajectories {
            t.header.obs_dim = usize::MAX;
            t.header.action_dim = 2;
        }
        let e = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap_err();
        assert!(matches!(e, TrainError::Dimensions(_)), "{e}");
    }

    #[test]
    fn a_diverging_loss_is_an_error() {
        let ds = dataset(8, vec![vec![0.0; 2]; 2], 1e30);
        let mut c = config(3);
        c.policy.learning_rate = 1e30;
        let e = train_iteration(&ds, Method::BcAll, &c, 1, Some(0.5)).unwrap_err();
        assert!(matches!(e, TrainError::NonFiniteLoss { .. }), "{e}");
        // Observations that overflow on the way are refused by the trainer, not a panic.
        let ds = dataset(8, vec![vec![0.0; 2]; 2], 3e38);
        let e = train_iteration(&ds, Method::BcAll, &config(2), 1, Some(0.5)).unwrap_err();
        assert!(matches!(e, TrainError::Policy(_)), "{e}");
    }

    #[test]
    fn good_data_trains_and_writes_all_three_files() {
        let ds = dataset(6, vec![vec![0.01, 0.0], vec![0.0, 0.02]], 0.5);
        let o = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap();
        let dir = std::env::temp_dir().join(format!("tawdi-train-out-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_outputs(&dir, &o).unwrap();
        let mut names: Vec<_> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        names.sort();
        assert_eq!(names, ["outputs.json", "policy.safetensors", "sigma.json", "train.json"]);
        for name in [POLICY_FILE, SIGMA_FILE, RECORD_FILE] {
            check_output_file(&dir.join(name)).unwrap();
        }
        let (f, d) = SigmaFile::parse(&std::fs::read(dir.join("sigma.json")).unwrap(), Some(2), Some(0.5)).unwrap();
        assert_eq!(f.iteration, 1);
        assert_eq!(d, o.next_sigma);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Issue 34: `train`'s outputs are one unit. The writing is stopped (a
    /// panic from the step hook, which runs no clean-up: what a kill leaves)
    /// at every step — before each temporary file, before each rename,
    /// after the last — over an earlier training's outputs and over an
    /// empty folder. After each stop the readers' check takes either the
    /// old unit whole, or the new one whole, or none; never a mix (before,
    /// a kill between the renames left a new policy.safetensors beside an
    /// old sigma.json, and both were used).
    #[test]
    fn outputs_are_all_or_none_when_train_is_killed_at_every_step() {
        let ds = dataset(6, vec![vec![0.01, 0.0], vec![0.0, 0.02]], 0.5);
        let old = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap();
        let new = train_iteration(&ds, Method::TawDi, &config(3), 2, Some(0.5)).unwrap();
        let root = std::env::temp_dir().join(format!("tawdi-train-kill-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let bytes_of = |dir: &Path| -> Vec<Option<Vec<u8>>> {
            [POLICY_FILE, SIGMA_FILE, RECORD_FILE].iter().map(|n| std::fs::read(dir.join(n)).ok()).collect()
        };
        let reference = |o: &TrainOutcome, name: &str| {
            let d = root.join(name);
            write_outputs(&d, o).unwrap();
            bytes_of(&d)
        };
        let (old_bytes, new_bytes) = (reference(&old, "ref-old"), reference(&new, "ref-new"));
        assert_ne!(old_bytes, new_bytes);
        // Every step the writer passes through.
        let mut steps = Vec::new();
        write_outputs_with(&root.join("steps"), &new, &mut |s| steps.push(s.to_string())).unwrap();
        assert_eq!(steps.len(), 4 + 4 + 1, "{steps:?}");
        let mut outcomes = std::collections::BTreeMap::new();
        for start_with_old in [true, false] {
            for (i, stop_at) in steps.iter().enumerate() {
                let dir = root.join(format!("{start_with_old}-{i}"));
                if start_with_old {
                    write_outputs(&dir, &old).unwrap();
                }
                let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let mut n = 0;
                    write_outputs_with(&dir, &new, &mut |_| {
                        if n == i {
                            panic!("killed at step {i} ({stop_at})");
                        }
                        n += 1;
                    })
                }));
                assert!(killed.is_err(), "stopped at step {i}");
                let verdicts: Vec<bool> = [POLICY_FILE, SIGMA_FILE, RECORD_FILE]
                    .iter()
                    .map(|n| check_output_file(&dir.join(n)).is_ok())
                    .collect();
                let seen = bytes_of(&dir);
                let what = if verdicts.iter().all(|v| !v) {
                    "none"
                } else {
                    assert!(verdicts.iter().all(|v| *v), "{stop_at}: some files taken, not all: {verdicts:?}");
                    if seen == old_bytes {
                        "old"
                    } else {
                        assert_eq!(seen, new_bytes, "{stop_at}: the files taken are neither unit");
                        "new"
                    }
                };
                outcomes.insert((start_with_old, i), what);
            }
        }
        println!("{outcomes:?}");
        // The sequence's ends: the old unit until the first rename, the
        // new one once the manifest is in place; from an empty folder,
        // nothing until then.
        assert_eq!(outcomes[&(true, 0)], "old");
        assert_eq!(outcomes[&(true, steps.len() - 1)], "new");
        assert_eq!(outcomes[&(false, 0)], "none");
        assert!(outcomes.iter().filter(|((old, _), _)| !old).all(|(_, w)| *w != "old"));
        // A later train over any of those states writes a whole unit.
        let dir = root.join("true-5");
        write_outputs(&dir, &old).unwrap();
        assert!(check_output_file(&dir.join(SIGMA_FILE)).is_ok());
        // A lone file named like an output, without a manifest, is refused;
        // a file of another name is not train's and not checked.
        let lone = root.join("lone");
        std::fs::create_dir_all(&lone).unwrap();
        std::fs::write(lone.join(SIGMA_FILE), b"{}").unwrap();
        assert!(matches!(check_output_file(&lone.join(SIGMA_FILE)), Err(OutputsError::NoManifest { .. })));
        assert!(check_output_file(&lone.join("my-sigma.json")).is_ok());
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn training_in_epoch_steps_reports_each_epoch_and_trains_the_same_policy() {
        let ds = dataset(6, vec![vec![0.01, 0.0], vec![0.0, 0.02]], 0.5);
        let whole = train_iteration(&ds, Method::TawDi, &config(2), 1, Some(0.5)).unwrap();
        let mut seen = Vec::new();
        let stepped =
            train_iteration_with_progress(&ds, Method::TawDi, &config(2), 1, Some(0.5), &mut |d, n| seen.push((d, n)))
                .unwrap();
        let epochs = config(2).policy.epochs;
        assert_eq!(seen.last(), Some(&(epochs, epochs)));
        assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0) && seen.len() >= epochs, "{seen:?}");
        assert_eq!(stepped.policy, whole.policy);
        assert_eq!(stepped.next_sigma, whole.next_sigma);
        assert_eq!(stepped.record, whole.record);
    }
}
