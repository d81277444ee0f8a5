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
    /// Create `<dir>/<name>.jsonl.partial` and write the header line.
    pub fn create(dir: &Path, name: &str, header: &EpisodeHeader) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let final_path = dir.join(format!("{name}.jsonl"));
        let partial = dir.join(format!("{name}.jsonl.partial"));
        let file = OpenOptions::new().write(true).create(true).truncate(true).open(&partial).map_err(io(&partial))?;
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

    /// Write the end line, fsync, rename to `.jsonl`, fsync the directory.
    pub fn finish(mut self, footer: &EpisodeFooter) -> Result<PathBuf, RecordError> {
        let mut f = footer.clone();
        f.steps = self.steps;
        self.write_line(f.to_line().as_bytes())?;
        self.file.sync_all().map_err(io(&self.partial))?;
        std::fs::rename(&self.partial, &self.final_path).map_err(io(&self.final_path))?;
        if let Some(dir) = self.final_path.parent()
            && let Ok(d) = File::open(dir)
        {
            let _ = d.sync_all();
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
    pub errors: Vec<(PathBuf, String)>,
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

/// Read an episode directory.
pub fn read_dir(dir: &Path) -> Result<EpisodeDir, RecordError> {
    let mut out = EpisodeDir::default();
    let mut paths: Vec<PathBuf> =
        std::fs::read_dir(dir).map_err(io(dir))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if name.ends_with(".jsonl") {
            match std::fs::read(&p) {
                Ok(bytes) => match Dataset::from_jsonl(&bytes) {
                    Ok(ds) => out.complete.extend(ds.trajectories.into_iter().map(|t| (p.clone(), t))),
                    Err(e) => out.errors.push((p, e.to_string())),
                },
                Err(e) => out.errors.push((p, e.to_string())),
            }
        } else if name.ends_with(".jsonl.partial") {
            match std::fs::read(&p) {
                Ok(bytes) => out.partial.push((p, Dataset::recover_jsonl(&bytes))),
                Err(e) => out.errors.push((p, e.to_string())),
            }
        }
    }
    Ok(out)
}

/// Read one episode file (complete or partial).
pub fn read_episode(path: &Path) -> Result<Trajectory, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let rec = Dataset::recover_jsonl(&bytes);
    if let Some(t) = rec.complete.into_iter().next() {
        return Ok(t);
    }
    match rec.partial {
        Some(t) => Ok(t),
        None => Err(format!("{}: no episode ({:?})", path.display(), rec.error)),
    }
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
        let mut r = EpisodeRecorder::create(&dir, "ep", &h).unwrap();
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
}
