//! Recording that never loses data.
//!
//! One JSON Lines file per episode in the core's trajectory format
//! (`tawdi::dataset`): written as `<name>.jsonl.partial`, one `write` of each
//! complete line followed by a flush (so a crash of the process — even
//! `kill -9` — leaves every step written so far in the file: the data is in
//! the kernel's page cache), `fsync`ed at the end, then renamed to
//! `<name>.jsonl` and the directory `fsync`ed. A `.partial` file left behind
//! by a crash is read back up to its last complete line with
//! `Dataset::recover_jsonl`.
//!
//! Nothing is overwritten by accident: [`EpisodeRecorder::create`] never
//! truncates an existing `.partial` (another run's, or a crash's: it is
//! refused and named), and `tawdi record` refuses to replace complete
//! episodes of the same iteration and index unless `--overwrite`
//! ([`existing_episodes`]). Readers bound one line's length
//! ([`crate::fsio::read_lines_bounded`], 16 MiB).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use tawdi::dataset::{Dataset, EpisodeFooter, EpisodeHeader, Recovered, StepRecord, Trajectory};

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("step {0}: {1}")]
    Step(usize, tawdi::dataset::DatasetError),
    #[error(
        "{0} already exists (another run's recording, or one a crash left behind); it is not touched: recover it \
         (`tawdi replay`/`export` read it) and move it away before recording this episode again"
    )]
    PartialExists(PathBuf),
    #[error(
        "{0} is already recorded; it is not replaced: record into another folder, move it away, or ask for it to be \
         replaced"
    )]
    CompleteExists(PathBuf),
}

/// Why the lines of one episode file cannot all be used. It does not name
/// the file: [`EpisodeFileError`] does, or the path next to it in
/// [`EpisodeDir::errors`].
#[derive(Debug, thiserror::Error)]
pub enum EpisodeProblem {
    /// The file could not be read.
    #[error(transparent)]
    Io(std::io::Error),
    /// A line is over the limit ([`crate::fsio::MAX_LINE_BYTES`]).
    #[error("line {line} is longer than the limit of {limit} bytes")]
    LineTooLong { line: usize, limit: usize },
    /// A line that does not parse, or an episode that breaks the format
    /// (the error names the line).
    #[error(transparent)]
    Corrupt(tawdi::dataset::DatasetError),
    /// A complete `.jsonl` whose last episode has no end line.
    #[error("the end line is missing (a complete .jsonl must have one)")]
    MissingEndLine,
    /// No episode starts in the file.
    #[error("no episode header")]
    NoHeader,
}

/// Errors of reading one episode file ([`read_file`], [`read_episode`]).
#[derive(Debug, thiserror::Error)]
pub enum EpisodeFileError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// A problem stops the reading and the valid prefix was not asked for
    /// ([`read_file`]'s `allow_partial`; the command line's `--partial`).
    #[error("{path}: {problem}; refusing to use the {steps} steps before it unless a partial read is asked for")]
    Refused { path: PathBuf, problem: EpisodeProblem, steps: usize },
    /// Not one episode could be read (`problem` says why).
    #[error("{path}: no episode ({problem})")]
    NoEpisode { path: PathBuf, problem: EpisodeProblem },
    /// The file holds no episode.
    #[error("{path}: no episode")]
    Empty { path: PathBuf },
}

/// The name of an episode file (without `.jsonl`), the one scheme of the
/// bridge's recordings: `k<iteration>_e<episode>_<actor>` for the
/// demonstrations of Alg. 1's iteration k (`record`, `teleop --record`), and
/// `deploy_e<episode>` for a deployed policy's episodes (`deploy --record`).
/// The iteration has at least two digits and the episode at least three
/// (`k00_e007_optimal`, `deploy_e012`), so the files sort by iteration,
/// then episode. [`Display`](std::fmt::Display) writes it and
/// [`FromStr`](std::str::FromStr) reads it back, refusing any other spelling
/// (no sign, no extra leading zero, an actor of letters, digits, `_` and
/// `-` only: a file name, never a path).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum EpisodeName {
    /// A demonstration of iteration `iteration` by `actor` (a demonstrator's
    /// name, or `teleop`).
    Collection { iteration: usize, episode: usize, actor: String },
    /// An episode of a deployed policy.
    Deploy { episode: usize },
}

/// Why a text is not an [`EpisodeName`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EpisodeNameError {
    /// Neither `k<iteration>_e<episode>_<actor>` nor `deploy_e<episode>`.
    #[error("{0:?} is not an episode name (k<iteration>_e<episode>_<actor> or deploy_e<episode>)")]
    Scheme(String),
    /// A number that is not written as the scheme writes it (a sign, a
    /// missing digit, an extra leading zero, a value beyond `usize`).
    #[error("{name:?}: {field} {text:?} is not written as {width} or more digits without extra leading zeros")]
    Number { name: String, field: &'static str, text: String, width: usize },
    /// An empty actor, or one with a character other than an ASCII letter,
    /// a digit, `_` or `-`.
    #[error("{name:?}: the actor {actor:?} must be letters, digits, `_` or `-` (a file name)")]
    Actor { name: String, actor: String },
}

impl EpisodeName {
    /// The name of demonstration `episode` of iteration `iteration` by
    /// `actor`; an actor that cannot be part of a file name is an error.
    pub fn collection(iteration: usize, episode: usize, actor: &str) -> Result<Self, EpisodeNameError> {
        let name = Self::Collection { iteration, episode, actor: actor.to_string() };
        if !valid_actor(actor) {
            return Err(EpisodeNameError::Actor { name: name.to_string(), actor: actor.to_string() });
        }
        Ok(name)
    }

    /// The name of a deployed policy's episode `episode`.
    pub fn deploy(episode: usize) -> Self {
        Self::Deploy { episode }
    }

    /// The iteration of a demonstration (`None` for a deployment).
    pub fn iteration(&self) -> Option<usize> {
        match self {
            Self::Collection { iteration, .. } => Some(*iteration),
            Self::Deploy { .. } => None,
        }
    }

    /// The episode index.
    pub fn episode(&self) -> usize {
        match self {
            Self::Collection { episode, .. } | Self::Deploy { episode } => *episode,
        }
    }

    /// The name of an episode file (`<name>.jsonl` or
    /// `<name>.jsonl.partial`), if it follows the scheme.
    pub fn of_file(path: &Path) -> Option<Self> {
        let file = path.file_name()?.to_str()?;
        let stem = file.strip_suffix(".jsonl.partial").or_else(|| file.strip_suffix(".jsonl"))?;
        stem.parse().ok()
    }
}

fn valid_actor(actor: &str) -> bool {
    !actor.is_empty() && actor.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl std::fmt::Display for EpisodeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Collection { iteration, episode, actor } => write!(f, "k{iteration:02}_e{episode:03}_{actor}"),
            Self::Deploy { episode } => write!(f, "deploy_e{episode:03}"),
        }
    }
}

impl std::str::FromStr for EpisodeName {
    type Err = EpisodeNameError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        let scheme = || EpisodeNameError::Scheme(name.to_string());
        // A number as `{:0width$}` writes it: all digits, at least `width`
        // of them, a leading zero only to reach `width`.
        let number = |field: &'static str, text: &str, width: usize| {
            let bad = || EpisodeNameError::Number { name: name.to_string(), field, text: text.to_string(), width };
            let canonical = text.len() >= width
                && text.bytes().all(|b| b.is_ascii_digit())
                && (text.len() == width || !text.starts_with('0'));
            if !canonical {
                return Err(bad());
            }
            text.parse::<usize>().map_err(|_| bad())
        };
        if let Some(rest) = name.strip_prefix("deploy_e") {
            return Ok(Self::Deploy { episode: number("episode", rest, 3)? });
        }
        let rest = name.strip_prefix('k').ok_or_else(scheme)?;
        let (k, rest) = rest.split_once("_e").ok_or_else(scheme)?;
        let (e, actor) = rest.split_once('_').ok_or_else(scheme)?;
        let (iteration, episode) = (number("iteration", k, 2)?, number("episode", e, 3)?);
        if !valid_actor(actor) {
            return Err(EpisodeNameError::Actor { name: name.to_string(), actor: actor.to_string() });
        }
        Ok(Self::Collection { iteration, episode, actor: actor.to_string() })
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io { path: path.to_path_buf(), source }
}

/// An episode being written.
#[derive(Debug)]
pub struct EpisodeRecorder {
    file: File,
    partial: PathBuf,
    final_path: PathBuf,
    steps: usize,
}

impl EpisodeRecorder {
    /// Create `<dir>/<name>.jsonl.partial` and write the header line. A
    /// complete `<name>.jsonl` already there is an error unless `replace`
    /// (then it is replaced when this episode finishes, not before).
    pub fn create(dir: &Path, name: &str, header: &EpisodeHeader, replace: bool) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let final_path = dir.join(format!("{name}.jsonl"));
        let partial = dir.join(format!("{name}.jsonl.partial"));
        if !replace && final_path.exists() {
            return Err(RecordError::CompleteExists(final_path));
        }
        // create_new: never truncate a `.partial` that is already there.
        let file = match OpenOptions::new().write(true).create_new(true).open(&partial) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(RecordError::PartialExists(partial)),
            Err(e) => return Err(RecordError::Io { path: partial, source: e }),
        };
        let mut rec = Self { file, partial, final_path, steps: 0 };
        rec.write_line(header.to_line().as_bytes())?;
        Ok(rec)
    }

    fn write_line(&mut self, line: &[u8]) -> Result<(), RecordError> {
        self.file.write_all(line).map_err(io(&self.partial))?;
        self.file.flush().map_err(io(&self.partial))
    }

    /// Append one step (written and flushed before returning).
    pub fn step(&mut self, record: &StepRecord) -> Result<(), RecordError> {
        let line = record.to_line().map_err(|e| RecordError::Step(record.t, e))?;
        self.write_line(line.as_bytes())?;
        self.steps += 1;
        Ok(())
    }

    pub fn steps(&self) -> usize {
        self.steps
    }

    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    /// Remove the `.partial` of an episode that recorded no step (only its
    /// header): there is nothing to keep, and an empty episode must not be
    /// saved as complete. Refused (the file kept) once a step is written.
    pub fn discard_empty(self) -> Result<(), RecordError> {
        if self.steps > 0 {
            return Err(RecordError::Io {
                path: self.partial.clone(),
                source: std::io::Error::other(format!("{} steps recorded: not discarded", self.steps)),
            });
        }
        drop(self.file);
        std::fs::remove_file(&self.partial).map_err(io(&self.partial))
    }

    /// Write the end line, fsync, rename to `.jsonl`, fsync the directory.
    pub fn finish(mut self, footer: &EpisodeFooter) -> Result<PathBuf, RecordError> {
        let mut f = footer.clone();
        f.steps = self.steps;
        self.write_line(f.to_line().as_bytes())?;
        self.file.sync_all().map_err(io(&self.partial))?;
        std::fs::rename(&self.partial, &self.final_path).map_err(io(&self.final_path))?;
        if let Some(dir) = self.final_path.parent() {
            crate::fsio::sync_dir(dir);
        }
        Ok(self.final_path)
    }
}

/// Every episode in a directory: complete `.jsonl` files, and what could be
/// recovered from `.partial` files.
#[derive(Debug, Default)]
pub struct EpisodeDir {
    pub complete: Vec<(PathBuf, Trajectory)>,
    /// `.partial` files: their recoverable steps (not used for training).
    pub partial: Vec<(PathBuf, Recovered)>,
    /// Files that could not be read or parsed.
    pub errors: Vec<(PathBuf, EpisodeProblem)>,
}

impl EpisodeDir {
    /// The complete, non-aborted trajectories as a data set (sorted by
    /// iteration, then episode).
    pub fn dataset(&self) -> Dataset {
        let mut t: Vec<Trajectory> = self
            .complete
            .iter()
            .filter(|(_, t)| !t.footer.extra.get("aborted").and_then(|v| v.as_bool()).unwrap_or(false))
            .map(|(_, t)| t.clone())
            .collect();
        t.sort_by_key(|t| (t.header.iteration, t.header.episode));
        Dataset { trajectories: t }
    }
}

/// Read a file of episodes with the line limit (16 MiB): its bytes, or an
/// error naming the first line over the limit.
fn read_bounded(path: &Path) -> Result<Vec<u8>, EpisodeProblem> {
    let r = crate::fsio::read_lines_bounded(path, crate::fsio::MAX_LINE_BYTES).map_err(EpisodeProblem::Io)?;
    match r.line_too_long {
        Some(line) => Err(EpisodeProblem::LineTooLong { line, limit: crate::fsio::MAX_LINE_BYTES }),
        None => Ok(r.bytes),
    }
}

/// The episode files of a directory (`.jsonl` and `.jsonl.partial`), sorted.
pub fn episode_files(dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            name.ends_with(".jsonl") || name.ends_with(".jsonl.partial")
        })
        .collect();
    paths.sort();
    Ok(paths)
}

/// Read an episode directory.
pub fn read_dir(dir: &Path) -> Result<EpisodeDir, RecordError> {
    let mut out = EpisodeDir::default();
    for p in episode_files(dir)? {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        let bytes = match read_bounded(&p) {
            Ok(b) => b,
            Err(e) => {
                out.errors.push((p, e));
                continue;
            }
        };
        if name.ends_with(".jsonl") {
            match Dataset::from_jsonl(&bytes) {
                Ok(ds) => out.complete.extend(ds.trajectories.into_iter().map(|t| (p.clone(), t))),
                Err(e) => out.errors.push((p, EpisodeProblem::Corrupt(e))),
            }
        } else {
            out.partial.push((p, Dataset::recover_jsonl(&bytes)));
        }
    }
    Ok(out)
}

/// The episodes of one file, as `replay` and `export` use them.
#[derive(Debug)]
pub struct FileEpisodes {
    pub path: PathBuf,
    /// Complete episodes, then the steps of an episode cut short.
    pub trajectories: Vec<Trajectory>,
    /// Steps in `trajectories`.
    pub steps: usize,
    /// What is missing or was left out (a crash's missing end line, or, in
    /// a partial read, the corrupt line and everything after it).
    pub note: Option<String>,
}

/// Read one episode file (complete `.jsonl` or a crash's `.jsonl.partial`).
///
/// A `.partial` file may lack its end line and may end in a torn line (a
/// crash mid-write): its complete lines are used. Anything else that stops
/// the reading — a corrupt line, a line over the limit, a `.jsonl` without
/// its end line — is an error unless `allow_partial`, which takes the valid
/// prefix and says so in `note`.
pub fn read_file(path: &Path, allow_partial: bool) -> Result<FileEpisodes, EpisodeFileError> {
    let r = crate::fsio::read_lines_bounded(path, crate::fsio::MAX_LINE_BYTES)
        .map_err(|source| EpisodeFileError::Io { path: path.to_path_buf(), source })?;
    let is_partial_file = path.to_string_lossy().ends_with(".partial");
    let rec = Dataset::recover_jsonl(&r.bytes);
    // The number of the file's last line, if it has no newline (a torn write).
    let torn_last_line = (r.line_too_long.is_none() && !r.bytes.is_empty() && !r.bytes.ends_with(b"\n"))
        .then(|| r.bytes.iter().filter(|b| **b == b'\n').count() + 1);
    let problem: Option<EpisodeProblem> = match (rec.error, r.line_too_long) {
        (_, Some(line)) => Some(EpisodeProblem::LineTooLong { line, limit: crate::fsio::MAX_LINE_BYTES }),
        (Some(tawdi::dataset::DatasetError::Parse { line, .. }), None)
            if is_partial_file && torn_last_line == Some(line) =>
        {
            None
        }
        (Some(e), None) => Some(EpisodeProblem::Corrupt(e)),
        (None, None) if rec.partial.is_some() && !is_partial_file => Some(EpisodeProblem::MissingEndLine),
        (None, None) => None,
    };
    let mut trajectories = rec.complete;
    let cut_short = rec.partial.is_some();
    trajectories.extend(rec.partial);
    let steps = trajectories.iter().map(|t| t.len()).sum();
    if !allow_partial && let Some(problem) = problem {
        return Err(EpisodeFileError::Refused { path: path.to_path_buf(), problem, steps });
    }
    if trajectories.is_empty() {
        let problem = problem.unwrap_or(EpisodeProblem::NoHeader);
        return Err(EpisodeFileError::NoEpisode { path: path.to_path_buf(), problem });
    }
    let note = match (problem, cut_short) {
        (Some(p), _) => Some(format!("{p}: used the {steps} steps before it (a partial read, as asked)")),
        (None, true) => Some(format!("no end line (a crash): used its {steps} complete steps")),
        (None, false) => None,
    };
    Ok(FileEpisodes { path: path.to_path_buf(), trajectories, steps, note })
}

/// Read one episode file (complete or a crash's `.partial`): its first
/// episode. Corrupt files are refused (see [`read_file`]).
pub fn read_episode(path: &Path) -> Result<Trajectory, EpisodeFileError> {
    read_file(path, false)
        .map(|f| f.trajectories.into_iter().next())
        .and_then(|t| t.ok_or_else(|| EpisodeFileError::Empty { path: path.to_path_buf() }))
}

/// Episode files in `dir` that a recording of iteration `k`, episodes
/// `episodes`, would collide with: complete files `k<k>_e<e>_*.jsonl` (any
/// demonstrator) and `.partial` files of the same names.
#[derive(Debug, Default, PartialEq)]
pub struct Collisions {
    pub complete: Vec<PathBuf>,
    pub partial: Vec<PathBuf>,
}

pub fn existing_episodes(dir: &Path, k: usize, episodes: std::ops::Range<usize>) -> Collisions {
    let mut out = Collisions::default();
    let Ok(files) = episode_files(dir) else { return out };
    for p in files {
        let hit = EpisodeName::of_file(&p).is_some_and(|n| n.iteration() == Some(k) && episodes.contains(&n.episode()));
        if !hit {
            continue;
        }
        if p.to_string_lossy().ends_with(".partial") {
            out.partial.push(p);
        } else {
            out.complete.push(p);
        }
    }
    out
}

/// The first episode index after every episode of iteration `k` recorded in
/// `dir` (complete or `.partial`), 0 when there is none: where a further
/// `record` of iteration `k` starts without a collision.
pub fn next_free_episode(dir: &Path, k: usize) -> usize {
    episode_files(dir)
        .unwrap_or_default()
        .iter()
        .filter_map(|p| EpisodeName::of_file(p))
        .filter(|n| n.iteration() == Some(k))
        .map(|n| n.episode() + 1)
        .max()
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::dataset::Rollout;

    #[test]
    fn partial_then_renamed() {
        let dir = std::env::temp_dir().join(format!("tawdi-rec-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let h = EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2);
        let mut r = EpisodeRecorder::create(&dir, "ep", &h, false).unwrap();
        for t in 0..3 {
            r.step(&StepRecord {
                t,
                obs: vec![t as f32, 0.0],
                label: vec![1.0, 0.0],
                executed: vec![1.1, 0.0],
                flags: 0,
            })
            .unwrap();
        }
        // Before finishing, the partial file already holds every step.
        let rec = Dataset::recover_jsonl(&std::fs::read(r.partial_path()).unwrap());
        assert_eq!(rec.partial.unwrap().len(), 3);
        let path = r.finish(&EpisodeFooter { steps: 0, achievement: -0.5, extra: Default::default() }).unwrap();
        assert!(path.ends_with("ep.jsonl"));
        assert!(!dir.join("ep.jsonl.partial").exists());
        let d = read_dir(&dir).unwrap();
        assert_eq!(d.complete.len(), 1);
        assert_eq!(d.complete[0].1.len(), 3);
        assert_eq!(d.complete[0].1.achievement(), -0.5);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn step(t: usize) -> StepRecord {
        StepRecord { t, obs: vec![t as f32, 0.0], label: vec![1.0, 0.0], executed: vec![1.1, 0.0], flags: 0 }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tawdi-rec-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_complete_recording_is_never_replaced_unless_asked() {
        // `teleop --record` and `deploy --record` name their episodes by
        // index only, so running one twice into a folder used to replace
        // the first run's files.
        let dir = scratch("complete");
        let h = EpisodeHeader::new("reaching", "teleop", Rollout::Demonstrator, 2, 2);
        let mut r = EpisodeRecorder::create(&dir, "deploy_e000", &h, false).unwrap();
        r.step(&step(0)).unwrap();
        let done = r.finish(&EpisodeFooter { steps: 0, achievement: 1.0, extra: Default::default() }).unwrap();
        let before = std::fs::read(&done).unwrap();
        let e = EpisodeRecorder::create(&dir, "deploy_e000", &h, false).unwrap_err();
        assert!(matches!(&e, RecordError::CompleteExists(p) if *p == done), "{e}");
        assert!(!e.to_string().contains("--"), "a library message names no flag: {e}");
        assert_eq!(std::fs::read(&done).unwrap(), before, "untouched");
        assert!(!dir.join("deploy_e000.jsonl.partial").exists(), "nothing was started");
        // Asked to replace (record --overwrite): replaced when the new episode finishes.
        let r = EpisodeRecorder::create(&dir, "deploy_e000", &h, true).unwrap();
        assert_eq!(std::fs::read(&done).unwrap(), before, "not before the new one is complete");
        r.finish(&EpisodeFooter { steps: 0, achievement: 2.0, extra: Default::default() }).unwrap();
        assert_ne!(std::fs::read(&done).unwrap(), before);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn another_runs_partial_is_never_truncated() {
        let dir = scratch("other-partial");
        let h = EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2);
        let mut first = EpisodeRecorder::create(&dir, "k00_e000_optimal", &h, false).unwrap();
        first.step(&step(0)).unwrap();
        let before = std::fs::read(first.partial_path()).unwrap();
        let e = EpisodeRecorder::create(&dir, "k00_e000_optimal", &h, false).unwrap_err();
        assert!(matches!(&e, RecordError::PartialExists(p) if p.ends_with("k00_e000_optimal.jsonl.partial")), "{e}");
        assert!(e.to_string().contains("k00_e000_optimal.jsonl.partial"), "the error names it: {e}");
        assert_eq!(std::fs::read(first.partial_path()).unwrap(), before, "untouched");
        let c = existing_episodes(&dir, 0, 0..2);
        assert_eq!(c.partial.len(), 1);
        assert!(c.complete.is_empty());
        first.finish(&EpisodeFooter { steps: 0, achievement: 1.0, extra: Default::default() }).unwrap();
        let c = existing_episodes(&dir, 0, 0..2);
        assert_eq!((c.complete.len(), c.partial.len()), (1, 0));
        assert!(existing_episodes(&dir, 1, 0..2).complete.is_empty(), "another iteration");
        assert!(existing_episodes(&dir, 0, 1..3).complete.is_empty(), "other episodes");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn episode_names_round_trip_through_their_text() {
        let names = [
            (EpisodeName::collection(0, 0, "optimal").unwrap(), "k00_e000_optimal"),
            (EpisodeName::collection(3, 17, "sub_optimal").unwrap(), "k03_e017_sub_optimal"),
            (EpisodeName::collection(12, 1234, "teleop").unwrap(), "k12_e1234_teleop"),
            (EpisodeName::collection(100, 5, "a-b_9").unwrap(), "k100_e005_a-b_9"),
            (EpisodeName::deploy(0), "deploy_e000"),
            (EpisodeName::deploy(4321), "deploy_e4321"),
        ];
        for (name, text) in names {
            assert_eq!(name.to_string(), text);
            assert_eq!(text.parse::<EpisodeName>().unwrap(), name, "{text}");
            for file in [format!("eps/{text}.jsonl"), format!("eps/{text}.jsonl.partial")] {
                assert_eq!(EpisodeName::of_file(Path::new(&file)), Some(name.clone()), "{file}");
            }
        }
        let n = EpisodeName::collection(2, 9, "optimal").unwrap();
        assert_eq!((n.iteration(), n.episode()), (Some(2), 9));
        assert_eq!((EpisodeName::deploy(7).iteration(), EpisodeName::deploy(7).episode()), (None, 7));
    }

    #[test]
    fn malformed_episode_names_are_refused_with_the_reason() {
        for text in ["", "ep", "k00", "k00_e000", "x00_e000_optimal", "deploy", "k00e000_optimal"] {
            let e = text.parse::<EpisodeName>().unwrap_err();
            assert!(matches!(e, EpisodeNameError::Scheme(_)), "{text}: {e}");
        }
        for (text, field) in [
            ("k0_e000_optimal", "iteration"),
            ("k000_e000_optimal", "iteration"),
            ("k-1_e000_optimal", "iteration"),
            ("k+01_e000_optimal", "iteration"),
            ("k00_e00_optimal", "episode"),
            ("k00_e0001_optimal", "episode"),
            ("k00_e 01_optimal", "episode"),
            ("k99999999999999999999999_e000_optimal", "iteration"),
            ("deploy_e01", "episode"),
            ("deploy_e0001", "episode"),
            ("deploy_e000_x", "episode"),
        ] {
            let e = text.parse::<EpisodeName>().unwrap_err();
            assert!(matches!(&e, EpisodeNameError::Number { field: f, .. } if *f == field), "{text}: {e}");
        }
        for text in ["k00_e000_", "k00_e000_a/b", "k00_e000_..", "k00_e000_teleop:keyboard", "k00_e000_é"] {
            let e = text.parse::<EpisodeName>().unwrap_err();
            assert!(matches!(e, EpisodeNameError::Actor { .. }), "{text}: {e}");
        }
        assert!(matches!(EpisodeName::collection(0, 0, "../x"), Err(EpisodeNameError::Actor { .. })));
        assert_eq!(EpisodeName::of_file(Path::new("eps/k00_e000_optimal.json")), None);
        assert_eq!(EpisodeName::of_file(Path::new("eps/notes.jsonl")), None);
    }

    #[test]
    fn the_next_free_episode_follows_every_file_of_the_iteration() {
        let dir = scratch("next-free");
        assert_eq!(next_free_episode(&dir, 0), 0, "an empty folder");
        for name in ["k00_e000_optimal.jsonl", "k00_e004_sub_optimal.jsonl.partial", "k01_e009_optimal.jsonl"] {
            std::fs::write(dir.join(name), "").unwrap();
        }
        std::fs::write(dir.join("deploy_e020.jsonl"), "").unwrap();
        std::fs::write(dir.join("k00_e0100_bad.jsonl"), "").unwrap();
        assert_eq!(next_free_episode(&dir, 0), 5);
        assert_eq!(next_free_episode(&dir, 1), 10);
        assert_eq!(next_free_episode(&dir, 2), 0);
        let c = existing_episodes(&dir, 0, 3..5);
        assert_eq!((c.complete.len(), c.partial.len()), (0, 1));
        assert_eq!(existing_episodes(&dir, 0, 0..1).complete, vec![dir.join("k00_e000_optimal.jsonl")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A corrupt line in the middle of a file: refused without
    /// `allow_partial`, its prefix used (and counted) with it.
    #[test]
    fn a_corrupt_line_is_refused_unless_partial_is_asked_for() {
        let dir = scratch("corrupt");
        let mut tau = Trajectory::new(EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2));
        for t in 0..5 {
            tau.push(&[t as f32, 0.0], &[1.0, 0.0], &[1.0, 0.0], 0);
        }
        tau.footer.achievement = -1.0;
        let text = tawdi::dataset::trajectory_to_jsonl(&tau).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        lines[4] = "{\"kind\":\"step\",garbage".into(); // step t = 3
        let corrupt = dir.join("k00_e000_optimal.jsonl");
        std::fs::write(&corrupt, lines.join("\n") + "\n").unwrap();
        let e = read_file(&corrupt, false).unwrap_err();
        assert!(matches!(&e, EpisodeFileError::Refused { steps: 3, .. }), "{e}");
        let e = e.to_string();
        assert!(e.contains("line 5") && e.contains("3 steps"), "{e}");
        assert!(!e.contains("--"), "a library message names no flag: {e}");
        assert!(read_episode(&corrupt).is_err());
        let f = read_file(&corrupt, true).unwrap();
        assert_eq!(f.steps, 3);
        assert!(f.note.as_deref().unwrap_or_default().contains("3 steps"), "{:?}", f.note);
        // A complete file without its end line is corrupt too.
        let no_end = dir.join("k00_e001_optimal.jsonl");
        std::fs::write(&no_end, text.lines().take(6).collect::<Vec<_>>().join("\n") + "\n").unwrap();
        assert!(read_file(&no_end, false).is_err());
        // A crash's .partial (torn last line, no end line) is read as it is.
        let torn = dir.join("k00_e002_optimal.jsonl.partial");
        std::fs::write(&torn, text.lines().take(4).collect::<Vec<_>>().join("\n") + "\n{\"kind\":\"st").unwrap();
        let f = read_file(&torn, false).unwrap();
        assert_eq!(f.steps, 3);
        assert!(f.note.unwrap().contains("no end line"));
        // …but a corrupt line inside a .partial is not a crash's doing.
        let bad_partial = dir.join("k00_e003_optimal.jsonl.partial");
        std::fs::write(&bad_partial, lines[..6].join("\n") + "\n").unwrap();
        assert!(read_file(&bad_partial, false).is_err());
        assert_eq!(read_file(&bad_partial, true).unwrap().steps, 3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The typed errors read as the messages they replace did (the command
    /// line prints them, and scripts may look for them).
    #[test]
    fn episode_file_errors_keep_their_words() {
        let limit = crate::fsio::MAX_LINE_BYTES;
        let path = PathBuf::from("eps/k00_e000_optimal.jsonl");
        let too_long = || EpisodeProblem::LineTooLong { line: 7, limit };
        assert_eq!(too_long().to_string(), format!("line 7 is longer than the limit of {limit} bytes"));
        let refused = EpisodeFileError::Refused { path: path.clone(), problem: too_long(), steps: 3 };
        assert_eq!(
            refused.to_string(),
            format!(
                "eps/k00_e000_optimal.jsonl: line 7 is longer than the limit of {limit} bytes; refusing to use the 3 \
                 steps before it unless a partial read is asked for"
            )
        );
        let no_end =
            EpisodeFileError::Refused { path: path.clone(), problem: EpisodeProblem::MissingEndLine, steps: 2 };
        assert_eq!(
            no_end.to_string(),
            "eps/k00_e000_optimal.jsonl: the end line is missing (a complete .jsonl must have one); refusing to use \
             the 2 steps before it unless a partial read is asked for"
        );
        let none = EpisodeFileError::NoEpisode { path: path.clone(), problem: EpisodeProblem::NoHeader };
        assert_eq!(none.to_string(), "eps/k00_e000_optimal.jsonl: no episode (no episode header)");
        assert_eq!(EpisodeFileError::Empty { path }.to_string(), "eps/k00_e000_optimal.jsonl: no episode");
        // From the files themselves: an empty file, a missing one.
        let dir = scratch("words");
        let empty = dir.join("k00_e000_optimal.jsonl");
        std::fs::write(&empty, "").unwrap();
        let e = read_file(&empty, true).unwrap_err();
        assert!(matches!(e, EpisodeFileError::NoEpisode { problem: EpisodeProblem::NoHeader, .. }), "{e}");
        assert_eq!(e.to_string(), format!("{}: no episode (no episode header)", empty.display()));
        let missing = dir.join("missing.jsonl");
        let e = read_episode(&missing).unwrap_err();
        let EpisodeFileError::Io { source, .. } = &e else { panic!("{e}") };
        assert_eq!(e.to_string(), format!("{}: {source}", missing.display()));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
