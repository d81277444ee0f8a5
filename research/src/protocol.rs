//! The protocol parameters and the job grid: every method on every seed.
//!
//! Each (method, seed) pair is one run of Alg. 1 ([`tawdi::alg1::run`]) on a
//! fresh scenario; runs are independent, so a caller may run them in any
//! order and on any number of threads, and [`Protocol::results`] gives the
//! same [`Results`] (the core sorts the runs by seed).

use serde::{Deserialize, Serialize};
use tawdi::TaskKind;
use tawdi::alg1::{Method, MethodConfig, RunRecord, SigmaEstimate, run};
use tawdi::experiment::{Results, RunSummary, aggregate_summaries, demonstrator_levels};
use tawdi::parameter::{Parameter, ParameterError, Setup, Value, Values};

/// Episodes per seed and demonstrator for the demonstrators' reference levels.
pub const DEMONSTRATOR_EPISODES: usize = 3;

/// Changes to a task's protocol defaults ([`MethodConfig::for_task`]).
///
/// Applied in this order: `quick` (K = 4, 30 epochs), then each value of
/// the parameter registry given ([`tawdi::parameter::PARAMETERS`]: β, σ,
/// α, K, E, epochs, tests, each checked against its domain), then the Σ
/// estimate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Quick mode: K = 4 iterations, 30 epochs (a smoke run, not the paper's protocol).
    pub quick: bool,
    /// The registry parameters given.
    pub values: Values,
    /// Whose residuals estimate Σ (default held out, docs/decisions.md §17).
    pub sigma_estimate: Option<SigmaEstimate>,
}

/// A protocol parameter outside its domain.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// A registry parameter's value outside its domain (e.g. β ≤ 0: the
    /// weights of Eq. (distribution_optimality_variable) are undefined).
    #[error(transparent)]
    Parameter(#[from] ParameterError),
}

impl Overrides {
    /// No change: the task's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// These overrides with parameter `p` set to `v`.
    pub fn with(mut self, p: &'static Parameter, v: impl Into<Value>) -> Self {
        self.values.set(p, v.into());
        self
    }

    /// The task's defaults with these overrides applied, checked.
    pub fn setup(&self, task: TaskKind) -> Result<Setup, ProtocolError> {
        let mut setup = Setup::for_task(task);
        if self.quick {
            setup.config.iterations = 4;
            setup.config.policy.epochs = 30;
        }
        self.values.apply(&mut setup)?;
        if let Some(e) = self.sigma_estimate {
            setup.config.sigma_estimate = e;
        }
        Ok(setup)
    }

    /// The task's configuration with these overrides applied (σ is the
    /// scenario's: [`Overrides::setup`]).
    pub fn config(&self, task: TaskKind) -> Result<MethodConfig, ProtocolError> {
        self.setup(task).map(|s| s.config)
    }
}

/// One run of the grid: a method on a seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Job {
    /// The method of Alg. 1.
    pub method: Method,
    /// The run's seed.
    pub seed: u64,
}

impl Job {
    /// Run Alg. 1 for this job on a fresh scenario of `task` with
    /// demonstration noise σ (`None`: the task's default; pure: the same
    /// inputs give the same record on every platform).
    pub fn run(self, task: TaskKind, demonstration_noise: Option<f64>, config: &MethodConfig) -> RunRecord {
        run(&mut task.scenario_with_noise(demonstration_noise), self.method, config, self.seed)
    }
}

/// The paper's protocol: a task, one configuration, methods and seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// The task.
    pub task: TaskKind,
    /// The configuration shared by every run.
    pub config: MethodConfig,
    /// The methods, in the order their jobs are listed.
    pub methods: Vec<Method>,
    /// The seeds of each method.
    pub seeds: Vec<u64>,
    /// The demonstration noise σ (m) when it is not the task's default
    /// ([`TaskKind::scenario_with_noise`]); absent from the JSON when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demonstration_noise: Option<f64>,
}

impl Protocol {
    /// The protocol for `task` with `overrides`; no methods means all of them
    /// ([`Method::ALL`]).
    pub fn new(
        task: TaskKind,
        overrides: &Overrides,
        methods: Vec<Method>,
        seeds: Vec<u64>,
    ) -> Result<Self, ProtocolError> {
        let methods = if methods.is_empty() { Method::ALL.to_vec() } else { methods };
        let Setup { config, demonstration_noise, .. } = overrides.setup(task)?;
        Ok(Self { task, config, methods, seeds, demonstration_noise })
    }

    /// A fresh scenario of the task with this protocol's demonstration noise.
    pub fn scenario(&self) -> tawdi::task::Scenario {
        self.task.scenario_with_noise(self.demonstration_noise)
    }

    /// Every (method, seed) pair, method by method, seeds in order.
    pub fn jobs(&self) -> Vec<Job> {
        self.methods.iter().flat_map(|&method| self.seeds.iter().map(move |&seed| Job { method, seed })).collect()
    }

    /// Run one job with this protocol's task and configuration.
    pub fn run(&self, job: Job) -> RunRecord {
        job.run(self.task, self.demonstration_noise, &self.config)
    }

    /// What the report keeps of a finished run of `job` ([`JobOutput`]):
    /// its summary, and for the first seed the last iteration's
    /// demonstrations in the task's plane (for `trajectories.svg`).
    pub fn output(&self, record: &RunRecord) -> JobOutput {
        let plotted =
            self.seeds.first() == Some(&record.seed) && crate::plots::TRAJECTORY_METHODS.contains(&record.method);
        let mut paths = Vec::new();
        if plotted {
            let plane = self.task.info().plane;
            let last_k = record.iterations.len().saturating_sub(1);
            for tau in record.dataset.trajectories.iter().filter(|t| t.header.iteration == last_k) {
                let points = (0..tau.len()).map(|t| (plane.project)(tau.obs_at(t))).collect();
                paths.push(DemoPath { demonstrator: tau.header.demonstrator.clone(), points });
            }
        }
        JobOutput { job: Job { method: record.method, seed: record.seed }, summary: RunSummary::of(record), paths }
    }

    /// [`Protocol::run`] then [`Protocol::output`].
    pub fn run_output(&self, job: Job) -> JobOutput {
        self.output(&self.run(job))
    }

    /// The summary over seeds of the jobs' outputs (in any order), with the
    /// demonstrators' reference levels ([`DEMONSTRATOR_EPISODES`] episodes
    /// per seed and demonstrator).
    pub fn results(&self, outputs: &[JobOutput]) -> Results {
        let levels = demonstrator_levels(&mut self.scenario(), &self.seeds, DEMONSTRATOR_EPISODES);
        let summaries: Vec<RunSummary> = outputs.iter().map(|o| o.summary.clone()).collect();
        aggregate_summaries(self.task.name(), &self.config, &self.seeds, &summaries, levels)
    }
}

/// What the report needs of one finished job: the run's summary and the
/// paths it draws. Exact in JSON, so a job run on another machine (a shard)
/// reports to the same bytes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobOutput {
    /// The job that produced it.
    pub job: Job,
    /// What the results need of the run.
    pub summary: RunSummary,
    /// The last iteration's demonstrations in the task's plane (first seed
    /// and [`crate::plots::TRAJECTORY_METHODS`] only; empty otherwise).
    pub paths: Vec<DemoPath>,
}

/// One demonstration drawn in the task's plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemoPath {
    /// The demonstrator's name (`optimal`, `sub_optimal`).
    pub demonstrator: String,
    /// The states projected by the task's [`tawdi::task::Plane`].
    #[serde(with = "tawdi::lossless")]
    pub points: Vec<[f64; 2]>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::parameter::{DEMONSTRATION_NOISE, DISTURBANCE_SCALE, EPISODES, EPOCHS, ITERATIONS, TEMPERATURE, TESTS};

    /// One iteration of one epoch and one test: a quick run.
    fn tiny() -> Overrides {
        Overrides::new().with(&ITERATIONS, 1).with(&EPOCHS, 1).with(&TESTS, 1)
    }

    #[test]
    fn the_grid_lists_every_method_on_every_seed_method_by_method() {
        let p = Protocol::new(
            TaskKind::Reaching,
            &Overrides::default(),
            vec![Method::TawDi, Method::BcStar],
            vec![3, 5, 7],
        )
        .unwrap();
        let jobs: Vec<(Method, u64)> = p.jobs().iter().map(|j| (j.method, j.seed)).collect();
        assert_eq!(
            jobs,
            [
                (Method::TawDi, 3),
                (Method::TawDi, 5),
                (Method::TawDi, 7),
                (Method::BcStar, 3),
                (Method::BcStar, 5),
                (Method::BcStar, 7),
            ]
        );
    }

    #[test]
    fn no_methods_means_all_and_no_seeds_means_no_jobs() {
        let p = Protocol::new(TaskKind::Reaching, &Overrides::default(), vec![], vec![0]).unwrap();
        assert_eq!(p.methods, Method::ALL);
        assert_eq!(p.jobs().len(), Method::ALL.len());
        let p = Protocol::new(TaskKind::Reaching, &Overrides::default(), vec![], vec![]).unwrap();
        assert!(p.jobs().is_empty());
    }

    #[test]
    fn overrides_apply_quick_first_then_each_value() {
        let base = MethodConfig::for_task(&TaskKind::Excavation.scenario().defaults);
        assert_eq!(Overrides::default().config(TaskKind::Excavation).unwrap(), base);
        let o = Overrides { quick: true, ..Overrides::new().with(&EPOCHS, 7) };
        let c = o.config(TaskKind::Excavation).unwrap();
        assert_eq!((c.iterations, c.policy.epochs), (4, 7));
        let o = Overrides::new()
            .with(&ITERATIONS, 2)
            .with(&EPISODES, 3)
            .with(&TESTS, 1)
            .with(&TEMPERATURE, 0.5)
            .with(&DISTURBANCE_SCALE, 0.0);
        let c = o.config(TaskKind::Reaching).unwrap();
        assert_eq!((c.iterations, c.episodes_per_iteration, c.tests_per_iteration), (2, 3, 1));
        assert_eq!((c.temperature, c.disturbance_scale), (0.5, 0.0));
    }

    #[test]
    fn a_temperature_or_scale_outside_its_domain_is_an_error() {
        for b in [0.0, -1.0, f64::NAN] {
            let o = Overrides::new().with(&TEMPERATURE, b);
            let e = o.config(TaskKind::Reaching).unwrap_err();
            assert!(e.to_string().starts_with("temperature: "), "{b}: {e}");
        }
        for a in [-1.0, f64::NAN, f64::INFINITY] {
            let o = Overrides::new().with(&DISTURBANCE_SCALE, a);
            let e = o.config(TaskKind::Reaching).unwrap_err();
            assert!(e.to_string().starts_with("disturbance_scale: "), "{a}: {e}");
        }
    }

    #[test]
    fn demonstration_noise_outside_its_domain_is_an_error_and_the_default_is_left_out_of_the_json() {
        for s in [-0.1, f64::NAN, f64::INFINITY] {
            let o = Overrides::new().with(&DEMONSTRATION_NOISE, s);
            let err = Protocol::new(TaskKind::Reaching, &o, vec![], vec![0]).unwrap_err();
            assert!(err.to_string().starts_with("demonstration_noise: "), "{s}: {err}");
        }
        let o = Overrides::new().with(&DEMONSTRATION_NOISE, -0.0);
        let p = Protocol::new(TaskKind::Reaching, &o, vec![], vec![0]).unwrap();
        assert!(p.demonstration_noise.unwrap().is_sign_positive(), "−0 is 0");
        let plain = Protocol::new(TaskKind::Reaching, &Overrides::default(), vec![], vec![0]).unwrap();
        let json = serde_json::to_string(&plain).unwrap();
        assert!(!json.contains("demonstration_noise"), "{json}");
        assert_eq!(serde_json::from_str::<Protocol>(&json).unwrap(), plain);
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.contains("\"demonstration_noise\":0.0"), "{json}");
    }

    #[test]
    fn demonstration_noise_reaches_the_demonstrators() {
        let levels = |sigma: Option<f64>| {
            let o = match sigma {
                Some(s) => tiny().with(&DEMONSTRATION_NOISE, s),
                None => tiny(),
            };
            let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::BcAll], vec![0, 1]).unwrap();
            demonstrator_levels(&mut p.scenario(), &p.seeds, 1)
        };
        let default = TaskKind::Reaching.demonstration_noise();
        assert_eq!(levels(Some(default)), levels(None));
        assert_ne!(levels(Some(4.0 * default)), levels(None));
    }

    #[test]
    fn results_do_not_depend_on_the_order_of_the_runs() {
        let p = Protocol::new(TaskKind::Reaching, &tiny(), vec![Method::BcAll], vec![0, 1]).unwrap();
        let mut runs: Vec<JobOutput> = p.jobs().into_iter().map(|j| p.run_output(j)).collect();
        let a = crate::results_json(&p.results(&runs)).unwrap();
        runs.reverse();
        let b = crate::results_json(&p.results(&runs)).unwrap();
        assert_eq!(a, b);
        assert!(a.contains("\"task\": \"reaching\"") && a.ends_with("}\n"));
    }
}
