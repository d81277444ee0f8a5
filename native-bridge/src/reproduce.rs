//! `tawdi reproduce`: the paper's protocol for every method over many seeds.
//!
//! Each (method, seed) pair is one run of Alg. 1 ([`tawdi::alg1::run`]); runs
//! are spread over the available cores with plain threads. Writes to `--out`:
//! `results.json` ([`tawdi::experiment::Results`]), `results.md` (the paper's
//! findings checked against the numbers, generated, never typed by hand), and
//! SVG plots: `achievement.svg`, `disturbance.svg`, `convergence.svg`,
//! `trajectories.svg`.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use tawdi::TaskKind;
use tawdi::alg1::{Method, MethodConfig, RunRecord, run};
use tawdi::experiment::{Results, aggregate, demonstrator_levels, first_iteration_reaching};
use tawdi::stats::summarize;

use tawdi_bridge::args;

use crate::report::{HLine, Path, Series, line_plot, xy_plot};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task: reaching or excavation.
    #[arg(long, default_value = "reaching")]
    task: String,
    /// Number of seeds (0..N).
    #[arg(long, default_value_t = 10, value_parser = args::seeds)]
    seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Output directory.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Methods to run (comma-separated paper names; ASCII spellings BCo, DARTo accepted). Default: all.
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Iterations K (paper: 10).
    #[arg(long, value_parser = args::iterations)]
    iterations: Option<usize>,
    /// Episodes per iteration E (paper: 2).
    #[arg(long, value_parser = args::per_iteration)]
    episodes: Option<usize>,
    /// Test episodes per iteration (paper: 3).
    #[arg(long, value_parser = args::per_iteration)]
    tests: Option<usize>,
    /// Training epochs per iteration (default 100).
    #[arg(long, value_parser = args::epochs)]
    epochs: Option<usize>,
    /// Temperature β of the weights (task units; default: the task's).
    #[arg(long, value_parser = args::temperature)]
    temperature: Option<f64>,
    /// Multiplier α on the estimated Σ (DART's α; default 1).
    #[arg(long, value_parser = args::disturbance_scale)]
    disturbance_scale: Option<f64>,
    /// Quick mode: K = 4, 30 epochs (a smoke run, not the paper's protocol).
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = args::threads)]
    threads: Option<usize>,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let Some(kind) = (&args.task).parse::<tawdi::TaskKind>().ok() else {
        let names: Vec<_> = TaskKind::ALL.iter().map(|k| k.name()).collect();
        bail!("unknown task {:?}; known: {}", args.task, names.join(", "));
    };
    let methods: Vec<Method> = if args.methods.is_empty() {
        Method::ALL.to_vec()
    } else {
        args.methods
            .iter()
            .map(|n| Method::from_name(n).with_context(|| format!("unknown method {n:?}")))
            .collect::<anyhow::Result<_>>()?
    };
    let scenario = kind.scenario();
    let mut config = MethodConfig::for_task(&scenario.defaults);
    if args.quick {
        config.iterations = 4;
        config.policy.epochs = 30;
    }
    if let Some(k) = args.iterations {
        config.iterations = k;
    }
    if let Some(e) = args.episodes {
        config.episodes_per_iteration = e;
    }
    if let Some(t) = args.tests {
        config.tests_per_iteration = t;
    }
    if let Some(e) = args.epochs {
        config.policy.epochs = e;
    }
    if let Some(b) = args.temperature {
        if b.is_nan() || b <= 0.0 {
            bail!("--temperature must be positive");
        }
        config.temperature = b;
    }
    if let Some(a) = args.disturbance_scale {
        if !(a >= 0.0 && a.is_finite()) {
            bail!("--disturbance-scale must be a finite non-negative number");
        }
        config.disturbance_scale = a;
    }
    let seeds: Vec<u64> = args::seed_range(args.first_seed, args.seeds).map_err(anyhow::Error::msg)?.collect();
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;

    let jobs: Vec<(Method, u64)> = methods.iter().flat_map(|&m| seeds.iter().map(move |&s| (m, s))).collect();
    eprintln!(
        "reproduce: task {} | {} methods × {} seeds = {} runs | K={} E={} tests={} epochs={} β={} | {} threads",
        kind.name(),
        methods.len(),
        seeds.len(),
        jobs.len(),
        config.iterations,
        config.episodes_per_iteration,
        config.tests_per_iteration,
        config.policy.epochs,
        config.temperature,
        threads
    );
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let runs: Mutex<Vec<RunRecord>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(method, seed)) = jobs.get(i) else { break };
                    let t0 = Instant::now();
                    let record = run(&mut kind.scenario(), method, &config, seed);
                    let fin =
                        record.iterations.last().map(|it| summarize(&it.test_achievements).mean).unwrap_or(f64::NAN);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    eprintln!(
                        "[{n:>3}/{}] {:7} seed {seed:>3}: final achievement {fin:>9.4} ({:.1} s, {:.0} s elapsed)",
                        jobs.len(),
                        method.name(),
                        t0.elapsed().as_secs_f64(),
                        started.elapsed().as_secs_f64()
                    );
                    runs.lock().expect("no worker panicked").push(record);
                }
            });
        }
    });
    let runs = runs.into_inner().expect("no worker panicked");
    let levels = demonstrator_levels(&mut kind.scenario(), &seeds, 3);
    let results = aggregate(kind.name(), &config, &seeds, &runs, levels);
    let write = |name: &str, text: String| -> anyhow::Result<()> {
        let path = args.out.join(name);
        tawdi_bridge::fsio::write_atomic(&path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
    };
    write("results.json", serde_json::to_string_pretty(&results)? + "\n")?;
    write_plots(&results, &runs, kind, &write)?;
    write("results.md", findings_markdown(&results))?;
    eprintln!("wrote {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
    println!("{}", summary_table(&results));
    Ok(())
}

/// The method's colour, the same as in the app (`tawdi::palette`).
fn color_of(m: Method) -> &'static str {
    tawdi::palette::of(m).hex
}

fn write_plots(
    results: &Results,
    runs: &[RunRecord],
    kind: TaskKind,
    write: &dyn Fn(&str, String) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let opt_level = results.demonstrators.get("optimal").map(|s| s.mean);
    let sub_level = results.demonstrators.get("sub_optimal").map(|s| s.mean);
    let mut hlines = Vec::new();
    if let Some(y) = opt_level {
        hlines.push(HLine { name: "optimal demo", color: "black", y });
    }
    if let Some(y) = sub_level {
        hlines.push(HLine { name: "sub-optimal demo", color: "#999", y });
    }
    let achievement_plot = |title: &str, methods: &[Method]| -> String {
        let series: Vec<Series<'_>> = methods
            .iter()
            .filter_map(|m| {
                results.method(*m).map(|r| Series {
                    name: m.name(),
                    color: color_of(*m),
                    dash: tawdi::palette::of(*m).dash.svg_dasharray(),
                    mean: &r.achievement.mean,
                    band: Some(&r.achievement.ci95),
                })
            })
            .collect();
        line_plot(title, "iteration k", "test task achievement R", &series, &hlines)
    };
    write(
        "achievement.svg",
        achievement_plot(
            &format!("{}: test performance (mean, 95% CI over seeds)", kind.name()),
            &[Method::TawDi, Method::TawBc, Method::DartAll, Method::BcAll, Method::Dagger],
        ),
    )?;
    write(
        "convergence.svg",
        achievement_plot(
            &format!("{}: weighting all demos vs optimal-only", kind.name()),
            &[Method::TawDi, Method::TawBc, Method::DartStar, Method::BcStar],
        ),
    )?;
    let noise: Vec<Series<'_>> = [Method::TawDi, Method::DartAll, Method::DartStar]
        .iter()
        .filter_map(|m| {
            results.method(*m).map(|r| Series {
                name: m.name(),
                color: color_of(*m),
                dash: tawdi::palette::of(*m).dash.svg_dasharray(),
                mean: &r.disturbance_trace.mean,
                band: Some(&r.disturbance_trace.ci95),
            })
        })
        .collect();
    write(
        "disturbance.svg",
        line_plot(&format!("{}: disturbance level", kind.name()), "iteration k", "tr(Σ_k)", &noise, &[]),
    )?;
    // Last iteration's demonstrations of the first seed, per method.
    let seed0 = results.seeds.first().copied().unwrap_or(0);
    let mut paths_store: Vec<(Method, String, Vec<[f64; 2]>)> = Vec::new();
    for m in [Method::BcAll, Method::DartAll, Method::TawDi] {
        let Some(r) = runs.iter().find(|r| r.method == m && r.seed == seed0) else { continue };
        let last_k = r.iterations.len().saturating_sub(1);
        for tau in r.dataset.trajectories.iter().filter(|t| t.header.iteration == last_k) {
            let pts: Vec<[f64; 2]> = (0..tau.len()).map(|t| plane_point(kind, tau.obs_at(t))).collect();
            paths_store.push((m, format!("{} ({})", m.name(), tau.header.demonstrator), pts));
        }
    }
    let paths: Vec<Path<'_>> = paths_store
        .iter()
        .map(|(m, name, pts)| Path { name: name.as_str(), color: color_of(*m), points: pts })
        .collect();
    let marks = goal_marks(kind);
    let (xl, yl) = plane_labels(kind);
    write(
        "trajectories.svg",
        xy_plot(&format!("{}: last iteration's demonstrations (seed {seed0})", kind.name()), xl, yl, &paths, &marks),
    )?;
    Ok(())
}

/// Where a state is in the plane, for trajectory plots.
fn plane_point(kind: TaskKind, obs: &[f32]) -> [f64; 2] {
    match kind {
        TaskKind::Reaching => [obs[0] as f64, obs[1] as f64],
        TaskKind::Excavation => tawdi::excavation::bucket_tip_from_obs(obs),
    }
}

fn plane_labels(kind: TaskKind) -> (&'static str, &'static str) {
    match kind {
        TaskKind::Reaching => ("x (m)", "y (m)"),
        TaskKind::Excavation => ("bucket tip x (m)", "bucket tip height (m)"),
    }
}

fn goal_marks(kind: TaskKind) -> Vec<([f64; 2], &'static str)> {
    match kind {
        TaskKind::Reaching => {
            let p = tawdi::reaching::ReachingParams::default();
            vec![(p.goal, "goal"), (p.start, "start")]
        }
        TaskKind::Excavation => {
            let p = tawdi::excavation::ExcavationParams::default();
            let [x0, y0, x1, _] = p.dump_area();
            vec![([0.5 * (x0 + x1), y0], "dump area")]
        }
    }
}

fn fmt_ci(s: &tawdi::stats::Summary) -> String {
    format!("{:.4} [{:.4}, {:.4}]", s.mean, s.ci95[0], s.ci95[1])
}

/// The table printed at the end and used in the markdown.
pub fn summary_table(results: &Results) -> String {
    let mut out = String::from(
        "| method | final achievement, mean [95% CI] | last three iterations, mean [95% CI] | tr Σ at last iteration | samples |\n|---|---|---|---|---|\n",
    );
    for m in Method::ALL {
        let Some(r) = results.method(m) else { continue };
        let last = |v: &Vec<f64>| v.last().copied().unwrap_or(f64::NAN);
        out.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.0} |\n",
            m.name(),
            fmt_ci(&r.final_achievement),
            fmt_ci(&r.last_three_achievement),
            last(&r.disturbance_trace.mean),
            last(&r.samples.mean)
        ));
    }
    for (name, s) in &results.demonstrators {
        out.push_str(&format!("| demonstrator: {name} | {} | – | – | – |\n", fmt_ci(s)));
    }
    out
}

/// The diagnostics section of `results.md`: what explains the findings.
pub fn diagnostics_markdown(results: &Results) -> String {
    let mut md = String::from("\n## Diagnostics\n\n");
    let metric_final = |r: &tawdi::experiment::MethodResults, name: &str| {
        r.test_metrics.get(name).and_then(|s| s.mean.last().copied()).unwrap_or(f64::NAN)
    };
    let metric_all = |r: &tawdi::experiment::MethodResults, name: &str| {
        r.test_metrics.get(name).map_or(f64::NAN, |s| s.mean.iter().sum::<f64>() / s.mean.len().max(1) as f64)
    };
    let has_depth = results.methods.values().any(|r| r.test_metrics.contains_key("depth_violation"));
    md.push_str(
        "Residual = the final policy's mean squared error `‖π(s) − a^D‖²` per step on its own run's \
         trajectories of each demonstrator (mean over seeds). Σ jump = `max_k tr Σ_k / median_k tr Σ_k` \
         over the iterations with Σ ≠ 0 (mean over seeds, and the largest seed).",
    );
    if has_depth {
        md.push_str(
            " Violation rate = the fraction of test episodes whose deepest cut exceeded the dangerous \
             depth (1.5 m); deepest cut = mean over tests.",
        );
    }
    md.push_str("\n\n| method | residual on optimal | residual on sub-optimal | Σ jump, mean (max) |");
    if has_depth {
        md.push_str(" violation rate, final (all iterations) | deepest cut, final (m) |");
    }
    md.push_str(if has_depth { "\n|---|---|---|---|---|---|\n" } else { "\n|---|---|---|---|\n" });
    for m in Method::ALL {
        let Some(r) = results.method(m) else { continue };
        let res = |d: &str| r.residual_by_demonstrator.get(d).map_or(f64::NAN, |s| s.mean);
        let jump = match (&r.sigma_jump, r.sigma_jump_max) {
            (Some(j), Some(max)) => format!("{:.2} ({:.2})", j.mean, max),
            _ => "–".to_string(),
        };
        md.push_str(&format!("| {} | {:.5} | {:.5} | {jump} |", m.name(), res("optimal"), res("sub_optimal")));
        if has_depth {
            md.push_str(&format!(
                " {:.2} ({:.2}) | {:.2} |",
                metric_final(r, "depth_violation"),
                metric_all(r, "depth_violation"),
                metric_final(r, "deepest_cut_m")
            ));
        }
        md.push('\n');
    }
    if has_depth {
        md.push_str("\nViolation rate per iteration (fraction of test episodes deeper than 1.5 m):\n\n| method |");
        let k = results.iterations;
        for i in 0..k {
            md.push_str(&format!(" {i} |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(k));
        md.push('\n');
        for m in Method::ALL {
            let Some(r) = results.method(m) else { continue };
            let Some(v) = r.test_metrics.get("depth_violation") else { continue };
            md.push_str(&format!("| {} |", m.name()));
            for x in &v.mean {
                md.push_str(&format!(" {x:.2} |"));
            }
            md.push('\n');
        }
    }
    if let Some(opt) = results.demonstrators.get("optimal") {
        md.push_str("\nFinal achievement as a share of the optimal demonstrator's mean:");
        for m in Method::ALL {
            if let Some(r) = results.method(m) {
                md.push_str(&format!(" {} {:.0} %;", m.name(), 100.0 * r.final_achievement.mean / opt.mean));
            }
        }
        md.push('\n');
    }
    if let Some(r) = results.method(Method::Dagger) {
        let positive = r.final_achievement_per_seed.iter().filter(|x| **x > 0.0).count();
        md.push_str(&format!(
            "\nDAgger's final achievement is above 0 on {positive} of {} seeds (per seed: {}).\n",
            r.final_achievement_per_seed.len(),
            r.final_achievement_per_seed.iter().map(|x| format!("{x:.0}")).collect::<Vec<_>>().join(", ")
        ));
    }
    md
}

/// Least-squares slope of `ys` against their index.
fn slope(ys: &[f64]) -> f64 {
    let n = ys.len() as f64;
    if ys.len() < 2 {
        return f64::NAN;
    }
    let xm = (n - 1.0) / 2.0;
    let ym = ys.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, y) in ys.iter().enumerate() {
        sxy += (i as f64 - xm) * (y - ym);
        sxx += (i as f64 - xm) * (i as f64 - xm);
    }
    sxy / sxx
}

/// `results.md`: each of the paper's findings, checked against the numbers.
pub fn findings_markdown(results: &Results) -> String {
    let mut md = String::new();
    md.push_str(&format!(
        "# Reproduction: {} task\n\nGenerated by `tawdi reproduce` from `results.json`; do not edit by hand.\n\n\
         Protocol: K = {} iterations of E = {} episodes, {} test episodes per iteration, {} seeds ({}), \
         {} epochs per policy update, temperature β = {}, optimal threshold {}, disturbance scale α = {}.\n\n",
        results.task,
        results.iterations,
        results.episodes_per_iteration,
        results.tests_per_iteration,
        results.seeds.len(),
        results.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        results.config.policy.epochs,
        results.config.temperature,
        results.config.optimal_threshold,
        results.config.disturbance_scale,
    ));
    md.push_str("## Final test task achievement\n\n");
    md.push_str(&summary_table(results));
    md.push_str("\nIntervals are 95 % t-intervals of the mean over seeds; each seed's value is the mean of its test episodes.\n\n## Findings\n\n");
    let fin = |m: Method| results.method(m).map(|r| r.final_achievement);
    let beats = |a: Method, b: Method| -> Option<(bool, bool, String)> {
        let (x, y) = (fin(a)?, fin(b)?);
        let holds = x.mean > y.mean;
        let clear = x.ci95[0] > y.ci95[1];
        Some((holds, clear, format!("{} {} vs {} {}", a.name(), fmt_ci(&x), b.name(), fmt_ci(&y))))
    };
    let verdict = |holds: bool, clear: bool| match (holds, clear) {
        (true, true) => "**holds** (intervals separate)",
        (true, false) => "**holds on the means** (intervals overlap)",
        _ => "**does not hold**",
    };
    md.push_str("1. Final achievement TAW-DI > DART° > BC°, and TAW-DI > TAW-BC:\n");
    for (a, b) in [
        (Method::TawDi, Method::DartAll),
        (Method::DartAll, Method::BcAll),
        (Method::TawDi, Method::BcAll),
        (Method::TawDi, Method::TawBc),
    ] {
        if let Some((h, c, text)) = beats(a, b) {
            md.push_str(&format!("   - {} > {}: {} — {}\n", a.name(), b.name(), verdict(h, c), text));
        }
    }
    // Finding 2: disturbance growth.
    md.push_str("2. DART°'s disturbance level keeps growing while TAW-DI's converges:\n");
    for m in [Method::DartAll, Method::TawDi, Method::DartStar] {
        if let Some(r) = results.method(m) {
            let tr = &r.disturbance_trace.mean;
            let half = tr.len() / 2;
            let s = slope(tr.get(half.max(1)..).unwrap_or(&[]));
            md.push_str(&format!(
                "   - {}: tr Σ_k at k = 1, {}, {}: {:.4}, {:.4}, {:.4}; slope over the second half {:+.5} per iteration ({:+.1} % of the final level)\n",
                m.name(),
                half,
                tr.len().saturating_sub(1),
                tr.get(1).copied().unwrap_or(f64::NAN),
                tr.get(half).copied().unwrap_or(f64::NAN),
                tr.last().copied().unwrap_or(f64::NAN),
                s,
                100.0 * s / tr.last().copied().unwrap_or(f64::NAN).abs().max(1e-12),
            ));
        }
    }
    // Findings 3 and 4: relative to the optimal demonstrator.
    if let Some(opt) = results.demonstrators.get("optimal") {
        let tol = 0.1 * opt.mean.abs();
        let level = opt.mean - tol;
        md.push_str(&format!(
            "3. TAW-DI reaches the optimal demonstrator's level (taken as within 10 %: R ≥ {:.4}) in fewer iterations than DART*:\n",
            level
        ));
        for m in [Method::TawDi, Method::DartStar, Method::TawBc, Method::BcStar] {
            if let Some(r) = results.method(m) {
                let k = first_iteration_reaching(&r.achievement, level);
                md.push_str(&format!(
                    "   - {}: {}\n",
                    m.name(),
                    k.map_or("never within the run".to_string(), |k| format!("first at iteration {k}"))
                ));
            }
        }
        if let (Some(taw), Some(dart)) = (results.method(Method::TawDi), results.method(Method::DartStar)) {
            let (a, b) =
                (first_iteration_reaching(&taw.achievement, level), first_iteration_reaching(&dart.achievement, level));
            let holds = match (a, b) {
                (Some(a), Some(b)) => a < b,
                (Some(_), None) => true,
                _ => false,
            };
            md.push_str(&format!("   - verdict: {}\n", if holds { "**holds**" } else { "**does not hold**" }));
        }
        if let Some(taw) = fin(Method::TawDi) {
            let gap = (taw.mean - opt.mean).abs();
            md.push_str(&format!(
                "4. TAW-DI ends within 10 % of the optimal demonstrator ({}): TAW-DI {} — gap {:.4} vs tolerance {:.4}: {}\n",
                fmt_ci(opt),
                fmt_ci(&taw),
                gap,
                tol,
                if taw.mean >= level { "**holds**" } else { "**does not hold**" }
            ));
        }
    }
    md.push_str(&diagnostics_markdown(results));
    md.push_str("\nPlots: `achievement.svg`, `convergence.svg`, `disturbance.svg`, `trajectories.svg`.\n");
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line() {
        assert!((slope(&[1.0, 3.0, 5.0]) - 2.0).abs() < 1e-12);
        assert!(slope(&[1.0]).is_nan());
    }
}
