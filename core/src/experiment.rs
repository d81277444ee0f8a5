//! The paper's protocol over many seeds, and its summary (`results.json`).
//!
//! Pure: the caller runs [`crate::alg1::run`] for each (method, seed) however
//! it likes (the native CLI uses one thread per core) and hands the records
//! to [`aggregate`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::alg1::{EpisodeKind, EpisodeSeeds, IterationRecord, Method, MethodConfig, RunRecord, run_episode};
use crate::disturbance::Disturbance;
use crate::stats::{Summary, summarize};
use crate::task::Scenario;

/// Per-iteration statistics over seeds. The floats are written losslessly
/// ([`crate::lossless`]): an iteration with no finite value (NaN) reads back
/// as it was written instead of refusing the file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeriesSummary {
    #[serde(with = "crate::lossless")]
    pub mean: Vec<f64>,
    #[serde(with = "crate::lossless")]
    pub std: Vec<f64>,
    #[serde(with = "crate::lossless")]
    pub ci95: Vec<[f64; 2]>,
}

impl SeriesSummary {
    /// `per_seed[s][k]` → statistics over `s` for each `k`.
    pub fn over_seeds(per_seed: &[Vec<f64>]) -> Self {
        let k_max = per_seed.iter().map(|v| v.len()).max().unwrap_or(0);
        let mut out = Self::default();
        for k in 0..k_max {
            let xs: Vec<f64> = per_seed.iter().filter_map(|v| v.get(k).copied()).collect();
            let s = summarize(&xs);
            out.mean.push(s.mean);
            out.std.push(s.std);
            out.ci95.push(s.ci95);
        }
        out
    }
}

/// One method's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodResults {
    /// Test task achievement of π^k (per seed: the mean of its tests).
    pub achievement: SeriesSummary,
    /// tr(Σ_k), the disturbance level in force during iteration k.
    pub disturbance_trace: SeriesSummary,
    /// Training samples with non-zero weight.
    pub samples: SeriesSummary,
    /// Effective number of trajectories behind π^k.
    pub effective_trajectories: SeriesSummary,
    /// Last epoch's training loss.
    pub final_train_loss: SeriesSummary,
    /// The last iteration's achievement per seed, in seed order.
    #[serde(with = "crate::lossless")]
    pub final_achievement_per_seed: Vec<f64>,
    pub final_achievement: Summary,
    /// Mean test achievement over the last three iterations (fewer if the
    /// run is shorter), per seed, summarised over seeds.
    #[serde(default = "nan_summary")]
    pub last_three_achievement: Summary,
    /// Per iteration, the mean over each seed's tests of each of the task's
    /// episode metrics ([`crate::task::Task::episode_metrics`]): for the
    /// excavation, `depth_violation` (the violation rate: the fraction of
    /// tests deeper than 1.5 m) and `deepest_cut_m`.
    #[serde(default)]
    pub test_metrics: BTreeMap<String, SeriesSummary>,
    /// The final policy's mean squared residual `‖π(s_t) − a_t^D‖²` over the
    /// steps of its own run's trajectories of each demonstrator, summarised
    /// over seeds: how well it imitates each.
    #[serde(default)]
    pub residual_by_demonstrator: BTreeMap<String, Summary>,
    /// Per seed, `max_k tr Σ_k / median_k tr Σ_k` over the iterations with
    /// `Σ_k ≠ 0`, summarised over seeds, and the largest (the Σ jump check);
    /// `None` for methods that never injected a disturbance.
    #[serde(default)]
    pub sigma_jump: Option<Summary>,
    #[serde(default)]
    pub sigma_jump_max: Option<f64>,
    /// Per seed (in seed order), each iteration's mean test achievement: the
    /// data behind `achievement`, for the per-seed diagnostics of results.md.
    /// Empty in files from before the field.
    #[serde(default, with = "crate::lossless")]
    pub achievement_by_seed: Vec<Vec<f64>>,
    /// Per seed (in seed order), `tr Σ_k` of each iteration: the data behind
    /// `disturbance_trace` and `sigma_jump`. Empty for a method that never
    /// injected a disturbance, and in files from before the field.
    #[serde(default, with = "crate::lossless")]
    pub disturbance_trace_by_seed: Vec<Vec<f64>>,
    /// Per seed (in seed order), what each iteration did ([`IterationLog`]:
    /// tr Σ_k, the raw estimate α Σ̂ before any cap, β, each collected
    /// episode's R, measurements and weight, the weights' effective sample
    /// size and each demonstrator's share, the optimiser's steps, the
    /// residuals in sample and held out). Empty in files from before the
    /// field.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub iterations_by_seed: Vec<Vec<IterationLog>>,
    /// The final policy's residual on each demonstrator's training states
    /// where the other demonstrator's trajectories pass and elsewhere
    /// ([`SharedStates`]), summarised over seeds. Empty in older files.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub shared_states: BTreeMap<String, SharedStatesSummary>,
}

/// What one iteration of one run did, as `results.json` keeps it: the
/// parts of its [`IterationRecord`] that say how the experiment was run
/// (the test episodes are in the method's series; the per-epoch losses and
/// the weights of every earlier trajectory are left out for size).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationLog {
    pub iteration: usize,
    /// tr Σ_k, in force while this iteration's demonstrations were collected.
    #[serde(with = "crate::lossless")]
    pub sigma_trace: f64,
    /// α Σ̂ made after this iteration, before any cap (empty: none made).
    #[serde(default, skip_serializing_if = "Vec::is_empty", with = "crate::lossless")]
    pub next_sigma_raw: Vec<Vec<f64>>,
    /// tr Σ_{k+1} as it will be injected.
    #[serde(with = "crate::lossless")]
    pub next_sigma_trace: f64,
    #[serde(default, skip_serializing_if = "Option::is_none", with = "crate::lossless")]
    pub beta: Option<f64>,
    pub collected: Vec<crate::alg1::CollectedEpisode>,
    #[serde(with = "crate::lossless")]
    pub effective_trajectories: f64,
    #[serde(with = "crate::lossless")]
    pub weight_shares: BTreeMap<String, f64>,
    pub num_samples: usize,
    pub optimizer_steps: usize,
    pub residuals: BTreeMap<String, crate::alg1::SplitResidual>,
}

impl IterationLog {
    /// The log of `it`.
    pub fn of(it: &IterationRecord) -> Self {
        Self {
            iteration: it.iteration,
            sigma_trace: it.sigma_trace,
            next_sigma_raw: it.next_sigma_raw.clone(),
            next_sigma_trace: it.next_sigma_trace,
            beta: it.beta,
            collected: it.collected.clone(),
            effective_trajectories: it.effective_trajectories,
            weight_shares: it.weight_shares.clone(),
            num_samples: it.num_samples,
            optimizer_steps: it.optimizer_steps,
            residuals: it.residuals.clone(),
        }
    }

    /// `tr(α Σ̂)` when an estimate was made.
    pub fn next_sigma_raw_trace(&self) -> Option<f64> {
        crate::alg1::trace_of_rows(&self.next_sigma_raw)
    }
}

impl MethodResults {
    /// The mean over seeds of `f` of iteration `k`'s [`IterationLog`]
    /// (non-finite values left out; NaN when none is left, or for a file
    /// without the logs).
    pub fn logged_mean(&self, k: usize, f: impl Fn(&IterationLog) -> f64) -> f64 {
        let xs: Vec<f64> =
            self.iterations_by_seed.iter().filter_map(|s| s.get(k)).map(f).filter(|x| x.is_finite()).collect();
        if xs.is_empty() { f64::NAN } else { xs.iter().sum::<f64>() / xs.len() as f64 }
    }
}

/// [`SharedStates`] over seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SharedStatesSummary {
    pub shared: Summary,
    pub elsewhere: Summary,
    pub shared_fraction: Summary,
}

/// Where two demonstrators' behaviour can conflict: the final policy's
/// mean squared residual per action component on one demonstrator's
/// training states whose nearest state of another demonstrator is at least
/// as close as its nearest state on another trajectory of its own
/// (`shared`: states "both pass"), and on its other states (`elsewhere`),
/// in the policy's whitened observation space, on every
/// [`SHARED_STATE_STRIDE`]-th step. A policy that averages two
/// demonstrators who act differently in the same states misses both there:
/// its residual on shared states stands above its residual elsewhere.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SharedStates {
    #[serde(with = "crate::lossless")]
    pub shared: f64,
    #[serde(with = "crate::lossless")]
    pub elsewhere: f64,
    /// The share of the demonstrator's (sampled) states that are shared.
    #[serde(with = "crate::lossless")]
    pub shared_fraction: f64,
}

/// Every this many steps of a trajectory enter [`SharedStates`].
pub const SHARED_STATE_STRIDE: usize = 4;

/// [`SharedStates`] of the final policy of `run`, by demonstrator.
pub fn shared_states(run: &RunRecord) -> BTreeMap<String, SharedStates> {
    let Some(policy) = &run.policy else { return BTreeMap::new() };
    let od = policy.obs_dim();
    // (trajectory index, demonstrator, whitened state, squared residual per component)
    let mut points: Vec<(usize, &str, Vec<f32>, f64)> = Vec::new();
    for (i, tau) in run.dataset.trajectories.iter().enumerate() {
        if tau.is_empty() {
            continue;
        }
        let r = crate::alg1::residuals(policy, tau);
        let d = r.dim;
        for t in (0..tau.len()).step_by(SHARED_STATE_STRIDE).filter(|&t| !crate::alg1::is_held_out(tau, t)) {
            let s: Vec<f32> = tau
                .obs_at(t)
                .iter()
                .enumerate()
                .map(|(j, x)| {
                    let sd = policy.input_std[j];
                    if sd > 0.0 && sd.is_finite() { (x - policy.input_mean[j]) / sd } else { 0.0 }
                })
                .collect();
            let sq = r.values[t * d..(t + 1) * d].iter().map(|v| v * v).sum::<f64>() / d as f64;
            points.push((i, tau.header.demonstrator.as_str(), s, sq));
        }
    }
    let dist = |a: &[f32], b: &[f32]| -> f32 { (0..od).map(|j| (a[j] - b[j]) * (a[j] - b[j])).sum() };
    // (shared sum, shared n, elsewhere sum, elsewhere n)
    let mut acc: BTreeMap<&str, [f64; 4]> = BTreeMap::new();
    for (i, name, s, sq) in &points {
        let (mut own, mut other) = (f32::INFINITY, f32::INFINITY);
        for (j, n2, s2, _) in &points {
            if j == i {
                continue;
            }
            let d2 = dist(s, s2);
            if n2 == name { own = own.min(d2) } else { other = other.min(d2) }
        }
        let a = acc.entry(name).or_insert([0.0; 4]);
        let slot = if other <= own { 0 } else { 2 };
        a[slot] += sq;
        a[slot + 1] += 1.0;
    }
    let mean = |s: f64, n: f64| if n > 0.0 { s / n } else { f64::NAN };
    acc.into_iter()
        .map(|(name, a)| {
            let shared = SharedStates {
                shared: mean(a[0], a[1]),
                elsewhere: mean(a[2], a[3]),
                shared_fraction: a[1] / (a[1] + a[3]),
            };
            (name.to_string(), shared)
        })
        .collect()
}

fn nan_summary() -> Summary {
    summarize(&[])
}

/// `max / median` of the positive values of `xs` (NaN if none).
pub fn max_over_median(xs: &[f64]) -> f64 {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| *x > 0.0 && x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    v[n - 1] / median
}

/// The largest `x_k / max(x_{k−1}, x_{k+1})` over the `k` whose value and
/// both neighbours are positive (NaN if there is none): how far one
/// iteration's `tr Σ_k` stands above both of its neighbours. A single
/// iteration out of line (what one failed demonstration makes) gives a large
/// value; a level that rises or falls steadily gives at most its largest step.
/// Reported beside [`max_over_median`], which also counts a steady fall from
/// an early high level.
pub fn max_over_neighbours(xs: &[f64]) -> f64 {
    let ok = |x: f64| x > 0.0 && x.is_finite();
    xs.windows(3)
        .filter(|w| w.iter().all(|x| ok(*x)))
        .map(|w| w[1] / w[0].max(w[2]))
        .reduce(f64::max)
        .unwrap_or(f64::NAN)
}

/// The final policy's mean squared residual per step on each demonstrator's
/// trajectories of `run`.
fn residuals_by_demonstrator(run: &RunRecord) -> BTreeMap<String, f64> {
    let mut acc: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let Some(policy) = &run.policy else { return BTreeMap::new() };
    for tau in &run.dataset.trajectories {
        if tau.is_empty() {
            continue;
        }
        let r = crate::alg1::residuals(policy, tau);
        let sq: f64 = r.values.iter().map(|v| v * v).sum();
        let e = acc.entry(tau.header.demonstrator.clone()).or_insert((0.0, 0));
        e.0 += sq;
        e.1 += r.len();
    }
    acc.into_iter().map(|(k, (s, n))| (k, s / n.max(1) as f64)).collect()
}

/// `results.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    pub task: String,
    pub seeds: Vec<u64>,
    pub iterations: usize,
    pub episodes_per_iteration: usize,
    pub tests_per_iteration: usize,
    pub config: MethodConfig,
    /// Achievement of each demonstrator without disturbance.
    pub demonstrators: BTreeMap<String, Summary>,
    /// Keyed by the paper's method names.
    pub methods: BTreeMap<String, MethodResults>,
}

impl Results {
    pub fn method(&self, m: Method) -> Option<&MethodResults> {
        self.methods.get(m.name())
    }
}

/// Each demonstrator's achievement without disturbance: `episodes` episodes
/// for each seed, on episodes drawn like the test episodes.
pub fn demonstrator_levels(scenario: &mut Scenario, seeds: &[u64], episodes: usize) -> BTreeMap<String, Summary> {
    let mut out = BTreeMap::new();
    let zero = Disturbance::zero(scenario.task.info().action_dim);
    for d in scenario.demonstrators.iter_mut() {
        let mut xs = Vec::new();
        for &seed in seeds {
            for j in 0..episodes {
                let seeds = EpisodeSeeds::test(crate::rng::derive_seed(seed, "demonstrator-level", &[]), 0, j);
                let tau = run_episode(
                    EpisodeKind::Demonstration,
                    scenario.task.as_mut(),
                    Some(d.as_mut()),
                    None,
                    &zero,
                    seeds,
                );
                xs.push(tau.achievement());
            }
        }
        out.insert(d.name().to_string(), summarize(&xs));
    }
    out
}

/// What [`aggregate`] needs of one run: its method and seed, its iteration
/// records and the policy's residual on each demonstrator's trajectories.
/// Much smaller than a [`RunRecord`] (no data set, no policy) and exact in
/// JSON ([`crate::lossless`]), so runs made elsewhere (shards of a sweep)
/// aggregate to the same bits as runs made here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub method: Method,
    pub seed: u64,
    pub iterations: Vec<crate::alg1::IterationRecord>,
    /// Mean squared residual `‖π(s) − a^D‖²` per action component of the
    /// final policy on each demonstrator's trajectories (by demonstrator name).
    #[serde(with = "crate::lossless")]
    pub residual_by_demonstrator: BTreeMap<String, f64>,
    /// The final policy's [`SharedStates`] (absent from older shard files).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub shared_states: BTreeMap<String, SharedStates>,
}

impl RunSummary {
    /// The summary of `run`.
    pub fn of(run: &RunRecord) -> Self {
        Self {
            method: run.method,
            seed: run.seed,
            iterations: run.iterations.clone(),
            residual_by_demonstrator: residuals_by_demonstrator(run),
            shared_states: shared_states(run),
        }
    }
}

/// Summarise runs (any order) into [`Results`].
pub fn aggregate(
    task: &str,
    config: &MethodConfig,
    seeds: &[u64],
    runs: &[RunRecord],
    demonstrators: BTreeMap<String, Summary>,
) -> Results {
    let summaries: Vec<RunSummary> = runs.iter().map(RunSummary::of).collect();
    aggregate_summaries(task, config, seeds, &summaries, demonstrators)
}

/// [`aggregate`] over run summaries (any order).
pub fn aggregate_summaries(
    task: &str,
    config: &MethodConfig,
    seeds: &[u64],
    runs: &[RunSummary],
    demonstrators: BTreeMap<String, Summary>,
) -> Results {
    let mut methods = BTreeMap::new();
    for method in Method::ALL {
        let mut mine: Vec<&RunSummary> = runs.iter().filter(|r| r.method == method).collect();
        if mine.is_empty() {
            continue;
        }
        mine.sort_by_key(|r| seeds.iter().position(|s| *s == r.seed));
        let by_seed = |f: &dyn Fn(&crate::alg1::IterationRecord) -> f64| -> Vec<Vec<f64>> {
            mine.iter().map(|r| r.iterations.iter().map(f).collect()).collect()
        };
        let series = |f: &dyn Fn(&crate::alg1::IterationRecord) -> f64| SeriesSummary::over_seeds(&by_seed(f));
        let mean_test = |it: &crate::alg1::IterationRecord| summarize(&it.test_achievements).mean;
        let final_per_seed: Vec<f64> =
            mine.iter().map(|r| r.iterations.last().map(mean_test).unwrap_or(f64::NAN)).collect();
        let last_three: Vec<f64> = mine
            .iter()
            .map(|r| {
                let n = r.iterations.len();
                let tail: Vec<f64> = r.iterations[n.saturating_sub(3)..].iter().map(mean_test).collect();
                summarize(&tail).mean
            })
            .collect();
        let mut metric_names: Vec<String> =
            mine.iter().flat_map(|r| r.iterations.iter().flat_map(|it| it.test_metrics.keys().cloned())).collect();
        metric_names.sort();
        metric_names.dedup();
        let test_metrics = metric_names
            .into_iter()
            .map(|name| {
                let s = series(&|it| it.test_metrics.get(&name).map_or(f64::NAN, |v| summarize(v).mean));
                (name, s)
            })
            .collect();
        let per_run_residuals: Vec<&BTreeMap<String, f64>> = mine.iter().map(|r| &r.residual_by_demonstrator).collect();
        let mut demo_names: Vec<String> = per_run_residuals.iter().flat_map(|m| m.keys().cloned()).collect();
        demo_names.sort();
        demo_names.dedup();
        let residual_by_demonstrator = demo_names
            .into_iter()
            .map(|d| {
                let xs: Vec<f64> = per_run_residuals.iter().map(|m| m.get(&d).copied().unwrap_or(f64::NAN)).collect();
                (d, summarize(&xs))
            })
            .collect();
        let mut shared_names: Vec<&String> = mine.iter().flat_map(|r| r.shared_states.keys()).collect();
        shared_names.sort();
        shared_names.dedup();
        let shared_states = shared_names
            .into_iter()
            .map(|d| {
                let of = |f: &dyn Fn(&SharedStates) -> f64| {
                    summarize(&mine.iter().map(|r| r.shared_states.get(d).map_or(f64::NAN, f)).collect::<Vec<_>>())
                };
                let summary = SharedStatesSummary {
                    shared: of(&|s| s.shared),
                    elsewhere: of(&|s| s.elsewhere),
                    shared_fraction: of(&|s| s.shared_fraction),
                };
                (d.clone(), summary)
            })
            .collect();
        let iterations_by_seed = mine.iter().map(|r| r.iterations.iter().map(IterationLog::of).collect()).collect();
        let traces = by_seed(&|it| it.sigma_trace);
        let jumps: Vec<f64> = traces.iter().map(|tr| max_over_median(tr)).collect();
        let disturbed = traces.iter().flatten().any(|t| *t != 0.0);
        methods.insert(
            method.name().to_string(),
            MethodResults {
                last_three_achievement: summarize(&last_three),
                test_metrics,
                residual_by_demonstrator,
                sigma_jump: jumps.iter().any(|j| j.is_finite()).then(|| summarize(&jumps)),
                sigma_jump_max: jumps.iter().copied().filter(|j| j.is_finite()).reduce(f64::max),
                achievement: series(&mean_test),
                disturbance_trace: series(&|it| it.sigma_trace),
                samples: series(&|it| it.num_samples as f64),
                effective_trajectories: series(&|it| it.effective_trajectories),
                final_train_loss: series(&|it| it.train_losses.last().copied().unwrap_or(f64::NAN)),
                final_achievement: summarize(&final_per_seed),
                final_achievement_per_seed: final_per_seed,
                achievement_by_seed: by_seed(&mean_test),
                disturbance_trace_by_seed: if disturbed { traces } else { Vec::new() },
                iterations_by_seed,
                shared_states,
            },
        );
    }
    Results {
        task: task.to_string(),
        seeds: seeds.to_vec(),
        iterations: config.iterations,
        episodes_per_iteration: config.episodes_per_iteration,
        tests_per_iteration: config.tests_per_iteration,
        config: config.clone(),
        demonstrators,
        methods,
    }
}

/// The first iteration whose mean achievement is at least `level`.
pub fn first_iteration_reaching(series: &SeriesSummary, level: f64) -> Option<usize> {
    series.mean.iter().position(|m| *m >= level)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::TaskKind;

    fn taw_runs_records(runs: &[RunRecord]) -> Vec<&RunRecord> {
        runs.iter().filter(|run| run.method == Method::TawDi).collect()
    }

    #[test]
    fn aggregate_has_every_method_and_iteration() {
        let defaults = TaskKind::Reaching.scenario().defaults;
        let config = MethodConfig {
            iterations: 2,
            tests_per_iteration: 1,
            policy: crate::PolicyConfig { epochs: 3, ..Default::default() },
            ..MethodConfig::for_task(&defaults)
        };
        let seeds = [0u64, 1];
        let mut runs = Vec::new();
        for m in [Method::TawDi, Method::BcAll] {
            for &s in &seeds {
                runs.push(crate::alg1::run(&mut TaskKind::Reaching.scenario(), m, &config, s));
            }
        }
        let levels = demonstrator_levels(&mut TaskKind::Reaching.scenario(), &seeds, 2);
        let r = aggregate("reaching", &config, &seeds, &runs, levels);
        assert_eq!(r.methods.len(), 2);
        let taw = r.method(Method::TawDi).unwrap();
        assert_eq!(taw.achievement.mean.len(), 2);
        assert_eq!(taw.final_achievement.n, 2);
        assert!(r.demonstrators["optimal"].mean > r.demonstrators["sub_optimal"].mean);
        // The last-three window of a 2-iteration run is both iterations.
        let both: Vec<f64> = runs
            .iter()
            .filter(|run| run.method == Method::TawDi)
            .map(|run| {
                summarize(&run.iterations.iter().map(|it| summarize(&it.test_achievements).mean).collect::<Vec<_>>())
                    .mean
            })
            .collect();
        assert!((taw.last_three_achievement.mean - summarize(&both).mean).abs() < 1e-12);
        // Residuals were measured on both demonstrators' trajectories.
        assert_eq!(taw.residual_by_demonstrator.len(), 2);
        assert_eq!(taw.shared_states.len(), 2);
        // Every iteration's record, per seed, without the epoch losses.
        assert_eq!(taw.iterations_by_seed.len(), 2);
        let rec = &taw.iterations_by_seed[1][1];
        assert_eq!(rec, &IterationLog::of(&taw_runs_records(&runs)[1].iterations[1]));
        assert_eq!(rec.collected.len(), 2);
        assert!(rec.optimizer_steps > 0 && rec.next_sigma_raw_trace().is_some());
        assert!(taw.residual_by_demonstrator.values().all(|s| s.mean.is_finite() && s.mean >= 0.0));
        // The per-seed series are each run's own numbers, in seed order, and
        // the summaries are their means; BC° never disturbs, so it has none.
        let taw_runs: Vec<&RunRecord> = runs.iter().filter(|run| run.method == Method::TawDi).collect();
        let traces: Vec<Vec<f64>> =
            taw_runs.iter().map(|run| run.iterations.iter().map(|it| it.sigma_trace).collect()).collect();
        assert_eq!(taw.disturbance_trace_by_seed, traces);
        assert!(traces.iter().flatten().any(|t| *t > 0.0), "TAW-DI disturbed");
        assert_eq!(taw.achievement_by_seed.len(), 2);
        for k in 0..2 {
            let mean = 0.5 * (taw.achievement_by_seed[0][k] + taw.achievement_by_seed[1][k]);
            assert!((taw.achievement.mean[k] - mean).abs() < 1e-12);
        }
        assert_eq!(taw.achievement_by_seed[1][1], summarize(&taw_runs[1].iterations[1].test_achievements).mean);
        let bc = r.method(Method::BcAll).unwrap();
        assert!(bc.disturbance_trace_by_seed.is_empty());
        assert_eq!(bc.achievement_by_seed.len(), 2);
        let json = serde_json::to_string(&r).unwrap();
        let back: Results = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r, "results.json reads back as written");
    }

    /// Files written before the per-seed series read with them empty.
    #[test]
    fn results_without_the_per_seed_series_still_read() {
        let summary = serde_json::json!({"mean": [1.0], "std": [0.0], "ci95": [[1.0, 1.0]]});
        let one = serde_json::json!({"n": 1, "mean": 1.0, "std": 0.0, "ci95": [1.0, 1.0]});
        let method = serde_json::json!({
            "achievement": summary, "disturbance_trace": summary, "samples": summary,
            "effective_trajectories": summary, "final_train_loss": summary,
            "final_achievement_per_seed": [1.0], "final_achievement": one,
        });
        let defaults = TaskKind::Reaching.scenario().defaults;
        let json = serde_json::json!({
            "task": "reaching", "seeds": [0], "iterations": 1, "episodes_per_iteration": 2,
            "tests_per_iteration": 3, "config": MethodConfig::for_task(&defaults),
            "demonstrators": {}, "methods": {"TAW-DI": method},
        });
        let r: Results = serde_json::from_value(json).expect("a results.json from before the per-seed series reads");
        let taw = r.method(Method::TawDi).unwrap();
        assert!(taw.achievement_by_seed.is_empty() && taw.disturbance_trace_by_seed.is_empty());
        assert_eq!(taw.final_achievement_per_seed, [1.0]);
    }

    /// Two demonstrators on a line who act oppositely where their paths
    /// overlap: the averaging policy misses both there, and the measure
    /// finds the overlap and the conflict in it.
    #[test]
    fn shared_states_find_where_two_demonstrators_pass_and_conflict() {
        use crate::dataset::{Dataset, EpisodeHeader, Rollout, Trajectory};
        let mut trajectories = Vec::new();
        for (e, (name, from, label)) in
            [("a", 0.0f32, 1.0f32), ("b", 0.5, -1.0), ("a", 0.01, 1.0), ("b", 0.51, -1.0)].into_iter().enumerate()
        {
            let mut h = EpisodeHeader::new("line", name, Rollout::Demonstrator, 1, 1);
            h.episode = e;
            h.seed = e as u64;
            let mut tau = Trajectory::new(h);
            for t in 0..200 {
                // a on [0, 1): +1 everywhere; b on [0.5, 1.5): −1 everywhere.
                let x = from + t as f32 / 200.0;
                tau.push(&[x], &[label], &[label], 0);
            }
            trajectories.push(tau);
        }
        let dataset = Dataset { trajectories };
        let mut data = crate::policy::TrainingData::new(1, 1);
        for tau in &dataset.trajectories {
            data.obs.extend_from_slice(&tau.obs);
            data.labels.extend_from_slice(&tau.labels);
        }
        let config = crate::PolicyConfig { epochs: 60, ..Default::default() };
        let (policy, _) = crate::policy::train(&config, data, 1).unwrap();
        let run = RunRecord {
            method: Method::BcAll,
            seed: 0,
            iterations: Vec::new(),
            dataset,
            policy: Some(policy),
            last_tests: Vec::new(),
        };
        let s = shared_states(&run);
        for name in ["a", "b"] {
            let m = s[name];
            assert!((0.3..0.7).contains(&m.shared_fraction), "{name}: {m:?}");
            assert!(m.shared > 0.3 && m.shared > 5.0 * m.elsewhere, "{name}: {m:?}");
        }
    }

    #[test]
    fn max_over_neighbours_sees_one_iteration_out_of_line_not_a_steady_fall() {
        // One iteration at 3× its neighbours.
        assert_eq!(max_over_neighbours(&[0.0, 1.0, 3.0, 1.0, 1.5]), 3.0);
        // A fall from an early high level: max / median is 4, no spike.
        let falling = [0.0, 0.5, 4.0, 4.0, 2.0, 1.0, 1.0, 1.0];
        assert_eq!(max_over_median(&falling), 4.0);
        assert_eq!(max_over_neighbours(&falling), 1.0);
        // The undisturbed first iteration is nobody's neighbour.
        assert_eq!(max_over_neighbours(&[0.0, 5.0, 1.0, 1.0, 1.0]), 1.0);
        assert!(max_over_neighbours(&[0.0, 1.0]).is_nan());
    }

    #[test]
    fn max_over_median_ignores_the_zero_first_sigma() {
        assert_eq!(max_over_median(&[0.0, 1.0, 2.0, 6.0]), 3.0);
        assert_eq!(max_over_median(&[0.0, 1.0, 1.0]), 1.0);
        assert!(max_over_median(&[0.0, 0.0]).is_nan());
    }
}
