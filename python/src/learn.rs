//! The learners and the demonstrators' rollouts: `tawdi.run`, `tawdi.rollout`,
//! trajectories from arrays and the project's file formats.
//!
//! A run is the research library's protocol for one method and one seed
//! ([`Protocol::run`]), the very function `tawdi reproduce` runs per job, so
//! its record is the CLI's bit for bit.

use tawdi::TaskKind;
use tawdi::alg1::{EpisodeKind, EpisodeSeeds, Method, RunRecord, SigmaEstimate, run_episode};
use tawdi::dataset::{Dataset, EpisodeHeader, Rollout, Trajectory};
use tawdi::disturbance::Disturbance;
use tawdi::parameter::{self, Kind, PARAMETERS, Parameter};
use tawdi_research::protocol::{Job, Overrides, Protocol};

use crate::error::{Error, Result, check_finite};

/// One protocol keyword's value as Python gave it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `True`/`False`.
    Bool(bool),
    /// An `int` (any size Python allows; checked here).
    Int(i128),
    /// A `float`.
    Float(f64),
    /// A `str`.
    Str(String),
    /// `None`: the task's default.
    None,
    /// Anything else, as Python shows it.
    Other(String),
}

/// The protocol keywords of `tawdi.run` besides the parameter registry's
/// ([`PARAMETERS`]: their keys, e.g. `temperature`, `episodes`, and their
/// other names, e.g. `episodes_per_iteration`).
pub const OTHER_KEYS: &[&str] = &["quick", "sigma_estimate"];

/// A registry parameter's value as Python gave it, of its kind and checked
/// against its domain (`None`: the task's default).
fn parameter_value(p: &Parameter, name: &str, v: &Value) -> Result<Option<parameter::Value>> {
    let domain = |e: parameter::RangeError| Error::Option(format!("{name}: {e}"));
    match (p.kind, v) {
        (_, Value::None) => Ok(None),
        (Kind::Count, Value::Int(n)) if *n >= 0 => {
            let n = u64::try_from(*n).unwrap_or(u64::MAX);
            p.check(parameter::Value::Count(n)).map(Some).map_err(domain)
        }
        (Kind::Real, Value::Int(n)) => p.value(*n as f64).map(Some).map_err(domain),
        (Kind::Real, Value::Float(x)) => p.value(*x).map(Some).map_err(domain),
        (Kind::Count, other) => {
            Err(Error::Option(format!("{name} must be an integer in {}, not {other:?}", p.range.text())))
        }
        (Kind::Real, other) => Err(Error::Option(format!("{name} must be a number, not {other:?}"))),
    }
}

/// The [`Overrides`] named by `tawdi.run`'s keywords: the registry's
/// parameters by any of their names (the flags of `tawdi reproduce` with `_`
/// for `-`), with the same domains, plus [`OTHER_KEYS`]. An unknown keyword,
/// a value of the wrong kind or out of range is an [`Error::Option`]
/// naming it.
pub fn overrides(options: &[(String, Value)]) -> Result<Overrides> {
    let mut o = Overrides::default();
    for (name, v) in options {
        match name.as_str() {
            "quick" => match v {
                Value::Bool(b) => o.quick = *b,
                Value::None => {}
                other => return Err(Error::Option(format!("quick must be True or False, not {other:?}"))),
            },
            "sigma_estimate" => {
                o.sigma_estimate = match v {
                    Value::None => None,
                    Value::Str(s) => Some(SigmaEstimate::from_name(s).ok_or_else(|| {
                        let names: Vec<&str> = SigmaEstimate::ALL.iter().map(|e| e.name()).collect();
                        Error::Option(format!("{s:?} is not a Σ estimate (one of: {})", names.join(", ")))
                    })?),
                    other => return Err(Error::Option(format!("sigma_estimate must be a string, not {other:?}"))),
                }
            }
            _ => match parameter::find(&PARAMETERS, name) {
                Some(p) => {
                    if let Some(x) = parameter_value(p, name, v)? {
                        o.values.set(p, x);
                    }
                }
                None => {
                    let known: Vec<&str> = OTHER_KEYS.iter().copied().chain(PARAMETERS.iter().map(|p| p.key)).collect();
                    return Err(Error::Option(format!(
                        "unknown protocol keyword {name:?} (known: {})",
                        known.join(", ")
                    )));
                }
            },
        }
    }
    Ok(o)
}

/// The protocol of one method on one seed: the task's defaults with
/// `overrides`, checked against each parameter's domain.
pub fn protocol(kind: TaskKind, method: Method, seed: u64, overrides: &Overrides) -> Result<Protocol> {
    Ok(Protocol::new(kind, overrides, vec![method], vec![seed])?)
}

/// Alg. 1 for `protocol`'s one job: [`Protocol::run`], as `tawdi reproduce` runs it.
pub fn run(protocol: &Protocol) -> RunRecord {
    let job = protocol.jobs()[0];
    protocol.run(Job { method: job.method, seed: job.seed })
}

/// The record's iterations as JSON (each number exact, NaN as `"NaN"`:
/// [`tawdi::lossless`]), for the Python side to turn into NumPy arrays.
pub fn iterations_json(record: &RunRecord) -> String {
    serde_json::to_string(&record.iterations).expect("iteration records serialise")
}

/// `episodes` demonstrations of `kind`'s demonstrator `demonstrator`, the
/// way Alg. 1 collects them: episode `e` with the seeds of episode `e` of
/// iteration 0 of a run with `seed` ([`EpisodeSeeds::collection`]), under
/// `N(0, Σ)` with `sigma` (rows; zero when `None`), checked like any Σ from
/// outside ([`Disturbance::checked`]).
pub fn rollout(
    kind: TaskKind,
    demonstrator: &str,
    seed: u64,
    episodes: usize,
    sigma: Option<&[Vec<f64>]>,
    demonstration_noise: Option<f64>,
) -> Result<Vec<Trajectory>> {
    let mut scenario = crate::task::scenario(kind, demonstration_noise)?;
    let index = crate::task::find_demonstrator(kind, &scenario.demonstrators, demonstrator)?;
    let dim = kind.info().action_dim;
    let disturbance = match sigma {
        Some(rows) => Disturbance::checked(rows, Some(dim), None)?,
        None => Disturbance::zero(dim),
    };
    let mut out = Vec::with_capacity(episodes);
    for e in 0..episodes {
        let d = scenario.demonstrators[index].as_mut();
        let mut tau = run_episode(
            EpisodeKind::Demonstration,
            scenario.task.as_mut(),
            Some(d),
            None,
            &disturbance,
            EpisodeSeeds::collection(seed, 0, e),
        );
        tau.header.episode = e;
        out.push(tau);
    }
    Ok(out)
}

/// A trajectory from arrays: `obs` `T × obs_dim`, `labels` and `executed`
/// `T × action_dim` (row-major), the task's dimensions, every value finite
/// (what the trajectory format can hold: docs/formats.md).
pub struct Arrays<'a> {
    /// The task.
    pub kind: TaskKind,
    /// The demonstrator's name (`optimal`, `sub_optimal`, or any other producer).
    pub demonstrator: &'a str,
    /// Who acted.
    pub rollout: Rollout,
    /// `s_t`.
    pub obs: &'a [f32],
    /// `a_t^D`.
    pub labels: &'a [f32],
    /// `a_t^D + ε_t`.
    pub executed: &'a [f32],
    /// Per-step flags (zero when `None`).
    pub flags: Option<&'a [u32]>,
    /// `R(τ)`.
    pub achievement: f64,
    /// The episode's seed.
    pub seed: u64,
    /// Σ in force (rows; zero when `None`).
    pub sigma: Option<Vec<Vec<f64>>>,
}

impl Arrays<'_> {
    /// The checked trajectory.
    pub fn trajectory(&self) -> Result<Trajectory> {
        let info = self.kind.info();
        let (od, ad) = (info.obs_dim, info.action_dim);
        let steps = self.obs.len() / od;
        let shape = |what, len: usize, dim: usize| -> Result<()> {
            if len == steps * dim && self.obs.len() == steps * od {
                Ok(())
            } else {
                Err(Error::Shape {
                    what,
                    got: vec![len / dim.max(1), dim],
                    expected: format!("({steps}, {dim}) for a {} trajectory of {steps} steps", info.name),
                })
            }
        };
        shape("obs", self.obs.len(), od)?;
        shape("labels", self.labels.len(), ad)?;
        shape("executed", self.executed.len(), ad)?;
        check_finite("obs", self.obs)?;
        check_finite("labels", self.labels)?;
        check_finite("executed", self.executed)?;
        if !self.achievement.is_finite() {
            return Err(Error::NonFinite { what: "achievement", index: 0, value: self.achievement });
        }
        let flags = match self.flags {
            Some(f) if f.len() != steps => {
                return Err(Error::Shape { what: "flags", got: vec![f.len()], expected: format!("({steps},)") });
            }
            Some(f) => f.to_vec(),
            None => vec![0; steps],
        };
        let sigma = match &self.sigma {
            Some(rows) => Disturbance::checked(rows, Some(ad), None)?.sigma.rows(),
            None => vec![vec![0.0; ad]; ad],
        };
        let mut header = EpisodeHeader::new(info.name, self.demonstrator, self.rollout, od, ad);
        header.seed = self.seed;
        header.sigma = sigma;
        let mut tau = Trajectory::new(header);
        for t in 0..steps {
            tau.push(
                &self.obs[t * od..(t + 1) * od],
                &self.labels[t * ad..(t + 1) * ad],
                &self.executed[t * ad..(t + 1) * ad],
                flags[t],
            );
        }
        tau.footer.achievement = self.achievement;
        Ok(tau)
    }
}

/// Trajectories as JSON Lines (docs/formats.md).
pub fn to_jsonl(trajectories: Vec<Trajectory>) -> Result<String> {
    Ok(Dataset { trajectories }.to_jsonl()?)
}

/// Trajectories from JSON Lines, strictly (a malformed line, a wrong
/// dimension or a missing end line is an error naming the line).
pub fn from_jsonl(bytes: &[u8]) -> Result<Vec<Trajectory>> {
    Ok(Dataset::from_jsonl(bytes)?.trajectories)
}

#[cfg(test)]
mod tests {
    use super::*;

    use tawdi::parameter::{EPISODES, EPOCHS, ITERATIONS, TEMPERATURE, TESTS};

    fn opts(pairs: &[(&str, Value)]) -> Vec<(String, Value)> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
    }

    #[test]
    fn protocol_keywords_map_to_the_clis_overrides() {
        let o = overrides(&opts(&[
            ("iterations", Value::Int(2)),
            ("epochs", Value::Int(5)),
            ("temperature", Value::Int(2)),
            ("sigma_estimate", Value::Str("in_sample".into())),
            ("demonstration_noise", Value::None),
        ]))
        .unwrap();
        let expected = Overrides {
            sigma_estimate: Some(SigmaEstimate::InSample),
            ..Overrides::new().with(&ITERATIONS, 2).with(&EPOCHS, 5).with(&TEMPERATURE, 2.0)
        };
        assert_eq!(o, expected);
    }

    #[test]
    fn unknown_keywords_and_bad_values_are_named() {
        let e = |pairs: &[(&str, Value)]| overrides(&opts(pairs)).unwrap_err().to_string();
        assert!(
            e(&[("iteration", Value::Int(2))]).starts_with("unknown protocol keyword \"iteration\" (known: quick,")
        );
        assert_eq!(e(&[("iterations", Value::Int(0))]), "iterations: 0 is out of range: at least 1 (range [1, 1000])");
        assert_eq!(e(&[("epochs", Value::Float(2.5))]), "epochs must be an integer in [1, 100000], not Float(2.5)");
        assert!(
            e(&[("episodes_per_iteration", Value::Int(-1))]).starts_with("episodes_per_iteration must be an integer")
        );
        assert!(e(&[("sigma_estimate", Value::Str("median".into()))]).contains("not a Σ estimate"));
        assert_eq!(
            e(&[("temperature", Value::Float(f64::NAN))]),
            "temperature: NaN is not a finite number; expected one in (0, 1000000000000]"
        );
        let o = overrides(&opts(&[("tests_per_iteration", Value::Int(2)), ("E", Value::Int(3))])).unwrap();
        assert_eq!(o, Overrides::new().with(&TESTS, 2).with(&EPISODES, 3), "the registry's other names");
    }

    #[test]
    fn a_run_is_the_protocols_job_on_a_fresh_scenario() {
        let o = overrides(&opts(&[("iterations", Value::Int(2)), ("epochs", Value::Int(3))])).unwrap();
        let p = protocol(TaskKind::Reaching, Method::TawDi, 5, &o).unwrap();
        let record = run(&p);
        let direct = tawdi::alg1::run(&mut TaskKind::Reaching.scenario(), Method::TawDi, &p.config, 5);
        assert_eq!(record.iterations, direct.iterations);
        assert_eq!(record.iterations.len(), 2);
        let back: Vec<tawdi::alg1::IterationRecord> = serde_json::from_str(&iterations_json(&record)).unwrap();
        assert_eq!(back, record.iterations, "the JSON is exact");
    }

    #[test]
    fn a_rollout_is_alg1s_first_demonstration_and_survives_the_file_format() {
        let taus = rollout(TaskKind::Reaching, "sub_optimal", 3, 2, None, None).unwrap();
        let mut sc = TaskKind::Reaching.scenario();
        let expected = run_episode(
            EpisodeKind::Demonstration,
            sc.task.as_mut(),
            Some(sc.demonstrators[1].as_mut()),
            None,
            &Disturbance::zero(2),
            EpisodeSeeds::collection(3, 0, 1),
        );
        assert_eq!(taus[1].obs, expected.obs);
        assert_eq!(taus[1].achievement(), expected.achievement());
        assert_eq!(taus[1].header.episode, 1);
        let back = from_jsonl(to_jsonl(taus.clone()).unwrap().as_bytes()).unwrap();
        assert_eq!(back, taus);
        let e =
            rollout(TaskKind::Reaching, "optimal", 0, 1, Some(&[vec![1.0, 2.0], vec![0.0, 1.0]]), None).unwrap_err();
        assert!(e.to_string().contains("not symmetric"), "{e}");
    }

    #[test]
    fn arrays_of_the_wrong_shape_or_with_nan_are_refused() {
        let obs = [0.0f32; 6];
        let act = [0.0f32; 6];
        let mut a = Arrays {
            kind: TaskKind::Reaching,
            demonstrator: "optimal",
            rollout: Rollout::Demonstrator,
            obs: &obs,
            labels: &act,
            executed: &act,
            flags: None,
            achievement: -0.5,
            seed: 0,
            sigma: None,
        };
        let tau = a.trajectory().unwrap();
        assert_eq!((tau.len(), tau.achievement()), (3, -0.5));
        let short = [0.0f32; 4];
        a.labels = &short;
        let e = a.trajectory().unwrap_err().to_string();
        assert_eq!(e, "labels has shape [2, 2], expected (3, 2) for a reaching trajectory of 3 steps");
        a.labels = &act;
        let nan = [0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0];
        a.executed = &nan;
        assert_eq!(a.trajectory().unwrap_err().to_string(), "executed[2] = NaN is not a finite number");
    }
}
