//! Trajectories and data sets, serialised as JSON Lines.
//!
//! A trajectory `τ = (s_1, a_1, …, s_T)` is stored with the demonstrator's
//! label actions `a_t^D`, the executed actions `a_t^D + ε_t`, the disturbance
//! `Σ` in force, its task achievement and where it came from. The core does
//! no file I/O: it turns data sets into bytes and back. The format (one JSON
//! object per line, readable from Python with nothing but `json`):
//!
//! ```text
//! {"kind":"episode","format":"tawdi-trajectory","version":1,"task":"reaching",
//!  "demonstrator":"optimal","rollout":"demonstrator","iteration":0,"episode":0,
//!  "seed":42,"obs_dim":2,"action_dim":2,"sigma":[[0.0,0.0],[0.0,0.0]]}
//! {"kind":"step","t":0,"obs":[…],"label":[…],"executed":[…],"flags":0}
//! …
//! {"kind":"end","steps":60,"achievement":-0.021}
//! ```
//!
//! Header and end lines may carry extra fields (`extra`), kept on read. A
//! recorder writes the header, then one step line at a time, then the end
//! line; a log cut short (a crash) is read back up to its last complete line
//! by [`Dataset::recover_jsonl`]. Full reference: `docs/formats.md`.

use serde::{Deserialize, Serialize};

use crate::linalg::Matrix;

pub const TRAJECTORY_FORMAT: &str = "tawdi-trajectory";
pub const TRAJECTORY_VERSION: u32 = 1;

/// The longest line the reader accepts (16 MiB, newline excluded). An
/// excavation step is about 1 KiB; the limit keeps memory bounded on a
/// hostile file (a 1 GiB line is an error, not 20 GB of parsing).
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// Who chose the executed actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rollout {
    /// The demonstrator acted (plus the injected disturbance).
    Demonstrator,
    /// The learned policy acted and the demonstrator only labelled (DAgger).
    Learner,
}

/// One episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub header: EpisodeHeader,
    /// `(T, obs_dim)` row-major: `s_t`.
    pub obs: Vec<f32>,
    /// `(T, action_dim)`: the demonstrator's clean actions `a_t^D` (labels).
    pub labels: Vec<f32>,
    /// `(T, action_dim)`: the commanded actions (label + disturbance, or the
    /// learner's action for DAgger), before actuator clamping.
    pub executed: Vec<f32>,
    /// Per-step flags (bit field, meaning defined by the producer; 0 = none).
    pub flags: Vec<u32>,
    pub footer: EpisodeFooter,
}

/// The first line of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeHeader {
    pub format: String,
    pub version: u32,
    pub task: String,
    pub demonstrator: String,
    pub rollout: Rollout,
    pub iteration: usize,
    pub episode: usize,
    pub seed: u64,
    pub obs_dim: usize,
    pub action_dim: usize,
    /// Σ in force during the episode, as rows.
    pub sigma: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty", flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// The last line of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeFooter {
    pub steps: usize,
    /// Task achievement `R(τ)`.
    pub achievement: f64,
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty", flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// One step line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub t: usize,
    pub obs: Vec<f32>,
    pub label: Vec<f32>,
    pub executed: Vec<f32>,
    #[serde(default)]
    pub flags: u32,
}

#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum Line {
    Episode(EpisodeHeader),
    Step(StepRecord),
    End(EpisodeFooter),
}

/// Errors reading or writing data sets.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DatasetError {
    #[error("line {line}: {message}")]
    Parse { line: usize, message: String },
    #[error("line {line}: expected {expected}")]
    Structure { line: usize, expected: &'static str },
    #[error("line {line}: unsupported format {format:?} version {version}")]
    Format { line: usize, format: String, version: u32 },
    #[error("line {line}: {field} has {got} values, expected {expected}")]
    Dimension { line: usize, field: &'static str, expected: usize, got: usize },
    #[error("line {line}: non-finite value in {field}")]
    NonFinite { line: usize, field: &'static str },
    #[error("the data ends inside an episode (after line {line})")]
    Incomplete { line: usize },
    #[error("episode {episode}: {message}")]
    Invalid { episode: usize, message: String },
}

impl EpisodeHeader {
    pub fn new(task: &str, demonstrator: &str, rollout: Rollout, obs_dim: usize, action_dim: usize) -> Self {
        Self {
            format: TRAJECTORY_FORMAT.into(),
            version: TRAJECTORY_VERSION,
            task: task.into(),
            demonstrator: demonstrator.into(),
            rollout,
            iteration: 0,
            episode: 0,
            seed: 0,
            obs_dim,
            action_dim,
            sigma: Matrix::zeros(action_dim).rows(),
            extra: Default::default(),
        }
    }

    /// The header as one JSON line (with the trailing newline).
    pub fn to_line(&self) -> String {
        line_string(&Line::Episode(self.clone()))
    }

    pub fn sigma_matrix(&self) -> Matrix {
        Matrix::from_rows(&self.sigma)
    }
}

impl StepRecord {
    /// The step as one JSON line. Non-finite values cannot be written (JSON
    /// has no NaN): they are an error, so that no log holds a `null` where a
    /// number belongs.
    pub fn to_line(&self) -> Result<String, DatasetError> {
        for (field, v) in [("obs", &self.obs), ("label", &self.label), ("executed", &self.executed)] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(DatasetError::NonFinite { line: self.t, field });
            }
        }
        Ok(line_string(&Line::Step(self.clone())))
    }
}

impl EpisodeFooter {
    pub fn to_line(&self) -> String {
        let mut f = self.clone();
        if !f.achievement.is_finite() {
            // JSON has no NaN: a failed score is recorded as the lowest number.
            f.achievement = f64::MIN;
        }
        line_string(&Line::End(f))
    }
}

fn line_string(line: &Line) -> String {
    let mut s = serde_json::to_string(line).expect("records serialise");
    s.push('\n');
    s
}

impl Trajectory {
    pub fn new(header: EpisodeHeader) -> Self {
        Self {
            header,
            obs: Vec::new(),
            labels: Vec::new(),
            executed: Vec::new(),
            flags: Vec::new(),
            footer: EpisodeFooter { steps: 0, achievement: f64::NAN, extra: Default::default() },
        }
    }

    pub fn len(&self) -> usize {
        self.flags.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flags.is_empty()
    }

    pub fn achievement(&self) -> f64 {
        self.footer.achievement
    }

    pub fn push(&mut self, obs: &[f32], label: &[f32], executed: &[f32], flags: u32) {
        debug_assert_eq!(obs.len(), self.header.obs_dim);
        debug_assert_eq!(label.len(), self.header.action_dim);
        self.obs.extend_from_slice(obs);
        self.labels.extend_from_slice(label);
        self.executed.extend_from_slice(executed);
        self.flags.push(flags);
        self.footer.steps = self.flags.len();
    }

    pub fn obs_at(&self, t: usize) -> &[f32] {
        let d = self.header.obs_dim;
        &self.obs[t * d..(t + 1) * d]
    }

    pub fn label_at(&self, t: usize) -> &[f32] {
        let d = self.header.action_dim;
        &self.labels[t * d..(t + 1) * d]
    }

    pub fn executed_at(&self, t: usize) -> &[f32] {
        let d = self.header.action_dim;
        &self.executed[t * d..(t + 1) * d]
    }

    pub fn step_record(&self, t: usize) -> StepRecord {
        StepRecord {
            t,
            obs: self.obs_at(t).to_vec(),
            label: self.label_at(t).to_vec(),
            executed: self.executed_at(t).to_vec(),
            flags: self.flags[t],
        }
    }
}

/// An ordered collection of trajectories.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    pub trajectories: Vec<Trajectory>,
}

/// Serde writes a data set as one string, its JSON Lines
/// ([`Dataset::to_jsonl`], every number to the bit), and reads it with
/// [`Dataset::from_jsonl`]'s checks: a learner's state sent to a Web
/// Worker and back (`app/src/workers.rs`).
impl Serialize for Dataset {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_jsonl().map_err(serde::ser::Error::custom)?)
    }
}

impl<'de> Deserialize<'de> for Dataset {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Dataset::from_jsonl(text.as_bytes()).map_err(serde::de::Error::custom)
    }
}

/// A trajectory as one string, its JSON Lines ([`trajectory_to_jsonl`]),
/// read back with [`Dataset::from_jsonl`]'s checks (exactly one episode).
impl Serialize for Trajectory {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&trajectory_to_jsonl(self).map_err(serde::ser::Error::custom)?)
    }
}

impl<'de> Deserialize<'de> for Trajectory {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        let mut set = Dataset::from_jsonl(text.as_bytes()).map_err(serde::de::Error::custom)?;
        match (set.trajectories.pop(), set.trajectories.is_empty()) {
            (Some(tau), true) => Ok(tau),
            _ => Err(serde::de::Error::custom("expected exactly one episode")),
        }
    }
}

/// What [`Dataset::recover_jsonl`] salvages from a log.
#[derive(Debug, Default)]
pub struct Recovered {
    /// Episodes with an end line.
    pub complete: Vec<Trajectory>,
    /// An episode whose end line is missing: every complete step line.
    pub partial: Option<Trajectory>,
    /// What stopped the reading, if anything other than a clean end of data.
    pub error: Option<DatasetError>,
}

impl Dataset {
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }

    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    /// Serialise to JSON Lines.
    pub fn to_jsonl(&self) -> Result<String, DatasetError> {
        let mut out = String::new();
        for tau in &self.trajectories {
            out.push_str(&trajectory_to_jsonl(tau)?);
        }
        Ok(out)
    }

    /// Parse JSON Lines strictly: any malformed line, a missing end line or a
    /// wrong dimension is an error naming the line.
    pub fn from_jsonl(bytes: &[u8]) -> Result<Dataset, DatasetError> {
        let rec = parse(bytes);
        if let Some(e) = rec.error {
            return Err(e);
        }
        if let Some(p) = rec.partial {
            return Err(DatasetError::Incomplete { line: p.len() });
        }
        Ok(Dataset { trajectories: rec.complete })
    }

    /// Parse as much as possible: every complete episode, the complete steps
    /// of a trailing episode without an end line, and the first error (a torn
    /// last line, a corrupt line) without losing what came before it.
    pub fn recover_jsonl(bytes: &[u8]) -> Recovered {
        parse(bytes)
    }
}

/// One trajectory as JSON Lines (header, steps, end).
pub fn trajectory_to_jsonl(tau: &Trajectory) -> Result<String, DatasetError> {
    let mut out = tau.header.to_line();
    for t in 0..tau.len() {
        out.push_str(&tau.step_record(t).to_line()?);
    }
    let mut footer = tau.footer.clone();
    footer.steps = tau.len();
    out.push_str(&footer.to_line());
    Ok(out)
}

fn parse(bytes: &[u8]) -> Recovered {
    let mut rec = Recovered::default();
    let mut current: Option<Trajectory> = None;
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            // Keep the valid prefix.
            let valid = &bytes[..e.valid_up_to()];
            rec.error =
                Some(DatasetError::Parse { line: 0, message: format!("invalid UTF-8 at byte {}", e.valid_up_to()) });
            let mut inner = parse(valid);
            if inner.error.is_none() {
                inner.error = rec.error;
            }
            return inner;
        }
    };
    let ends_with_newline = text.ends_with('\n');
    let lines: Vec<&str> = text.split('\n').collect();
    let n_lines = lines.len();
    for (i, raw) in lines.into_iter().enumerate() {
        let line_no = i + 1;
        let is_last = i + 1 == n_lines;
        let raw = raw.trim_end_matches('\r');
        if raw.len() > MAX_LINE_BYTES {
            rec.error = Some(DatasetError::Parse {
                line: line_no,
                message: format!("line of {} bytes is longer than the limit of {MAX_LINE_BYTES} bytes", raw.len()),
            });
            break;
        }
        if raw.trim().is_empty() {
            continue;
        }
        let parsed: Line = match serde_json::from_str(raw) {
            Ok(l) => l,
            Err(e) => {
                // A torn last line (no newline after it) is the expected
                // result of a crash mid-write: report it, keep the rest.
                let message =
                    if is_last && !ends_with_newline { format!("torn last line ({e})") } else { e.to_string() };
                rec.error = Some(DatasetError::Parse { line: line_no, message });
                break;
            }
        };
        match parsed {
            Line::Episode(h) => {
                if current.is_some() {
                    rec.error =
                        Some(DatasetError::Structure { line: line_no, expected: "an end line before a new episode" });
                    break;
                }
                if h.format != TRAJECTORY_FORMAT || h.version != TRAJECTORY_VERSION {
                    rec.error = Some(DatasetError::Format { line: line_no, format: h.format, version: h.version });
                    break;
                }
                if h.sigma.len() != h.action_dim || h.sigma.iter().any(|r| r.len() != h.action_dim) {
                    rec.error = Some(DatasetError::Dimension {
                        line: line_no,
                        field: "sigma",
                        expected: h.action_dim,
                        got: h.sigma.len(),
                    });
                    break;
                }
                current = Some(Trajectory::new(h));
            }
            Line::Step(s) => {
                let Some(tau) = current.as_mut() else {
                    rec.error = Some(DatasetError::Structure { line: line_no, expected: "an episode line first" });
                    break;
                };
                let (od, ad) = (tau.header.obs_dim, tau.header.action_dim);
                let checks =
                    [("obs", s.obs.len(), od), ("label", s.label.len(), ad), ("executed", s.executed.len(), ad)];
                if let Some(&(field, got, expected)) = checks.iter().find(|(_, g, e)| g != e) {
                    rec.error = Some(DatasetError::Dimension { line: line_no, field, expected, got });
                    break;
                }
                // JSON numbers beyond f32's range (1e39) parse as ±∞: as
                // non-finite as a NaN, and refused the same way.
                let fields = [("obs", &s.obs), ("label", &s.label), ("executed", &s.executed)];
                if let Some((field, _)) = fields.iter().find(|(_, v)| v.iter().any(|x| !x.is_finite())) {
                    rec.error = Some(DatasetError::NonFinite { line: line_no, field });
                    break;
                }
                if s.t != tau.len() {
                    rec.error = Some(DatasetError::Structure { line: line_no, expected: "consecutive step indices" });
                    break;
                }
                tau.push(&s.obs, &s.label, &s.executed, s.flags);
            }
            Line::End(f) => {
                let Some(mut tau) = current.take() else {
                    rec.error = Some(DatasetError::Structure { line: line_no, expected: "an episode line first" });
                    break;
                };
                if f.steps != tau.len() {
                    rec.error = Some(DatasetError::Invalid {
                        episode: rec.complete.len(),
                        message: format!("end line says {} steps, found {}", f.steps, tau.len()),
                    });
                    current = Some(tau);
                    break;
                }
                tau.footer = f;
                rec.complete.push(tau);
            }
        }
    }
    rec.partial = current;
    rec
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_trajectory(steps: usize, seed: u64) -> Trajectory {
        let mut h = EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2);
        h.seed = seed;
        h.iteration = 3;
        h.sigma = vec![vec![0.1, 0.01], vec![0.01, 0.2]];
        h.extra.insert("operator".into(), "alice".into());
        let mut tau = Trajectory::new(h);
        for t in 0..steps {
            let x = t as f32 * 0.1 + seed as f32;
            tau.push(&[x, -x], &[0.5, 0.25], &[0.55, 0.2], (t % 2) as u32);
        }
        tau.footer.achievement = -0.125;
        tau.footer.extra.insert("moved_mass_kg".into(), 12.5.into());
        tau
    }

    #[test]
    fn round_trip() {
        let ds = Dataset { trajectories: vec![sample_trajectory(5, 1), sample_trajectory(3, 2)] };
        let text = ds.to_jsonl().unwrap();
        assert_eq!(text.lines().count(), 5 + 2 + 3 + 2);
        let back = Dataset::from_jsonl(text.as_bytes()).unwrap();
        assert_eq!(ds, back);
        // Every line is plain JSON with a kind.
        for line in text.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            assert!(v.get("kind").is_some());
        }
    }

    #[test]
    fn every_f64_reads_back_bit_for_bit() {
        // Found by the fuzzer: serde_json's default float parser is not
        // correctly rounded, so 5.000000000000001e-46 came back as
        // 5.0000000000000015e-46 (the workspace enables `float_roundtrip`).
        let mut tau = sample_trajectory(2, 1);
        let mut rng = crate::rng::rng_from_seed(3);
        let values: Vec<f64> = [5.000000000000001e-46, 2308.8607594936707, 0.1 + 0.2, f64::MIN_POSITIVE, 1e308]
            .into_iter()
            .chain((0..200).map(|_| {
                use rand::Rng;
                f64::from_bits(rng.random::<u64>() >> 2) // finite, positive
            }))
            .collect();
        tau.header.sigma = vec![vec![values[0], 0.0], vec![0.0, values[1]]];
        tau.footer.achievement = values[1];
        tau.footer.extra.insert("values".into(), values.clone().into());
        let ds = Dataset { trajectories: vec![tau] };
        let back = Dataset::from_jsonl(ds.to_jsonl().unwrap().as_bytes()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let t = &back.trajectories[0];
        let read: Vec<f64> = t.footer.extra["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(bits(&read), bits(&values));
        assert_eq!(bits(&[t.header.sigma[0][0], t.header.sigma[1][1]]), bits(&values[..2]));
        assert_eq!(t.footer.achievement.to_bits(), values[1].to_bits());
    }

    #[test]
    fn truncated_log_is_recovered_up_to_the_last_complete_step() {
        let ds = Dataset { trajectories: vec![sample_trajectory(4, 1), sample_trajectory(6, 2)] };
        let text = ds.to_jsonl().unwrap();
        // Cut in the middle of the 4th step line of the second episode.
        let lines: Vec<&str> = text.lines().collect();
        let keep = 6 + 1 + 3; // first episode (6 lines), header, 3 steps
        let mut cut: String = lines[..keep].iter().map(|l| format!("{l}\n")).collect();
        cut.push_str(&lines[keep][..10]);
        let strict = Dataset::from_jsonl(cut.as_bytes());
        assert!(matches!(strict, Err(DatasetError::Parse { .. })), "{strict:?}");
        let rec = Dataset::recover_jsonl(cut.as_bytes());
        assert_eq!(rec.complete.len(), 1);
        assert_eq!(rec.complete[0], ds.trajectories[0]);
        let partial = rec.partial.unwrap();
        assert_eq!(partial.len(), 3);
        assert_eq!(partial.obs, ds.trajectories[1].obs[..6]);
        assert!(matches!(rec.error, Some(DatasetError::Parse { line: 11, .. })));
    }

    #[test]
    fn missing_end_line_is_incomplete() {
        let text = trajectory_to_jsonl(&sample_trajectory(3, 1)).unwrap();
        let without_end: String = text.lines().take(4).map(|l| format!("{l}\n")).collect();
        assert_eq!(Dataset::from_jsonl(without_end.as_bytes()), Err(DatasetError::Incomplete { line: 3 }));
    }

    #[test]
    fn malformed_input_names_the_line() {
        let good = trajectory_to_jsonl(&sample_trajectory(2, 1)).unwrap();
        let bad_dim = good.replacen("\"obs\":[1.0,-1.0]", "\"obs\":[1.0]", 1);
        assert!(matches!(
            Dataset::from_jsonl(bad_dim.as_bytes()),
            Err(DatasetError::Dimension { line: 2, field: "obs", .. })
        ));
        let foreign = good.replacen("tawdi-trajectory", "something-else", 1);
        assert!(matches!(Dataset::from_jsonl(foreign.as_bytes()), Err(DatasetError::Format { line: 1, .. })));
        let nan = good.replacen("0.55", "NaN", 1);
        assert!(matches!(Dataset::from_jsonl(nan.as_bytes()), Err(DatasetError::Parse { line: 2, .. })));
        assert!(matches!(Dataset::from_jsonl(b"{\"kind\":\"step\"}\n"), Err(DatasetError::Parse { .. })));
        assert!(Dataset::from_jsonl(&[0xff, 0xfe, 0x00]).is_err());
        assert_eq!(Dataset::from_jsonl(b"").unwrap(), Dataset::default());
    }

    /// `1e39` is a valid JSON number but above f32::MAX: it used to become
    /// ∞ and make training panic.
    #[test]
    fn values_beyond_f32_range_are_rejected_as_non_finite() {
        let good = trajectory_to_jsonl(&sample_trajectory(2, 1)).unwrap();
        for (from, to, field) in
            [("0.55", "1e39", "executed"), ("0.55", "-3.5e38", "executed"), ("\"obs\":[1.0", "\"obs\":[1e300", "obs")]
        {
            let bad = good.replacen(from, to, 1);
            assert_ne!(bad, good);
            assert_eq!(Dataset::from_jsonl(bad.as_bytes()), Err(DatasetError::NonFinite { line: 2, field }), "{to}");
            let rec = Dataset::recover_jsonl(bad.as_bytes());
            assert_eq!(rec.error, Some(DatasetError::NonFinite { line: 2, field }));
            assert_eq!(rec.partial.map(|t| t.len()), Some(0), "nothing after the bad line is used");
        }
        // f32::MAX itself is finite and accepted.
        let max = good.replacen("0.55", "3.4028235e38", 1);
        assert!(Dataset::from_jsonl(max.as_bytes()).is_ok());
    }

    #[test]
    fn a_line_longer_than_the_limit_is_an_error() {
        let mut text = trajectory_to_jsonl(&sample_trajectory(1, 1)).unwrap();
        text.push_str(&" ".repeat(MAX_LINE_BYTES + 1));
        text.push('\n');
        let e = Dataset::from_jsonl(text.as_bytes()).unwrap_err();
        assert!(matches!(&e, DatasetError::Parse { line: 4, message } if message.contains("limit")), "{e}");
    }

    #[test]
    fn non_finite_steps_cannot_be_written() {
        let mut tau = sample_trajectory(2, 1);
        tau.executed[1] = f32::INFINITY;
        assert!(matches!(trajectory_to_jsonl(&tau), Err(DatasetError::NonFinite { field: "executed", .. })));
    }
}
