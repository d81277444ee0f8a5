//! `tawdi reproduce`: the paper's protocol for every method over many seeds,
//! and `tawdi merge`: the shards of one split back into one report.
//!
//! The protocol, its job grid, the shards and the report are
//! `tawdi_research`'s; these commands parse the flags, run the jobs on plain
//! threads (one job per (method, seed) pair, spread over the available
//! cores) and write to `--out`: `results.json`
//! ([`tawdi::experiment::Results`]), `results.md` (the paper's findings
//! checked against the numbers, generated, never typed by hand), and SVG
//! plots: `achievement.svg`, `disturbance.svg`, `convergence.svg`,
//! `trajectories.svg`. With `--shard I/N`, `reproduce` runs only shard I's
//! jobs and writes `shard.json` instead (and `shard.started` while it runs:
//! a shard that died leaves that marker and no `shard.json`).
//!
//! With `--sweep FILE` ([`crate::sweep`]), `reproduce` runs every
//! configuration of a grid: the jobs of all configurations on one pool
//! of threads (and `--shard I/N` slices all of them), one folder per
//! configuration holding exactly what a `reproduce` of it writes, and
//! `sweep.json` and a `results.md` across configurations at the top.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use tawdi::TaskKind;
use tawdi::alg1::{Method, SigmaEstimate};
use tawdi::stats::summarize;
use tawdi_bridge::args;
use tawdi_research::{
    AnyShardFile, JobOutput, Merged, Overrides, Protocol, Shard, ShardFile, Sweep, SweepOutput, SweepShardFile,
    markdown,
};

use crate::progress::Meter;

/// The flags a sweep file replaces.
const PROTOCOL_FLAGS: [&str; 13] = [
    "task",
    "seeds",
    "first_seed",
    "methods",
    "iterations",
    "episodes",
    "tests",
    "epochs",
    "temperature",
    "disturbance_scale",
    "demonstration_noise",
    "sigma_estimate",
    "quick",
];

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run every configuration of a sweep file (TOML: task, methods, seeds
    /// and a [grid] of parameter values; docs/reproduce.md, "Sweeps")
    /// instead of one protocol: one folder per configuration in --out.
    #[arg(long, value_name = "FILE", conflicts_with_all = PROTOCOL_FLAGS)]
    sweep: Option<PathBuf>,
    /// Task, by its registry name.
    #[arg(long, default_value = "reaching", value_parser = task_parser())]
    task: TaskKind,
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
    methods: Vec<Method>,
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
    /// Temperature of the weights: β as a multiple of sd(R), the spread of
    /// the achievements in scope (default 1, docs/decisions.md §20).
    #[arg(long, value_parser = args::temperature)]
    temperature: Option<f64>,
    /// Multiplier α on the estimated Σ (DART's α; default 1).
    #[arg(long, value_parser = args::disturbance_scale)]
    disturbance_scale: Option<f64>,
    /// Which states' residuals estimate Σ: held-out (π^k on the states held
    /// out of every training, DART's partition; the default) or in-sample
    /// (π^k on the states it was trained on); docs/decisions.md §20.
    #[arg(long, value_parser = args::sigma_estimate)]
    sigma_estimate: Option<SigmaEstimate>,
    /// Demonstration noise σ in m: the paper's U(−σ, σ) on the excavation's
    /// support points, the reaching's aim (default: the task's, 0.3 and 0.1).
    #[arg(long, value_parser = args::demonstration_noise)]
    demonstration_noise: Option<f64>,
    /// Quick mode: K = 4, 30 epochs (a smoke run, not the paper's protocol).
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = args::threads)]
    threads: Option<usize>,
    /// Run only shard I of N of the job grid (e.g. 0/4) and write shard.json
    /// to --out; `tawdi merge` makes the report from all N.
    #[arg(long)]
    shard: Option<Shard>,
    /// No progress lines.
    #[arg(long)]
    quiet: bool,
}

/// `--task`: one of the core's registry ([`TaskKind::ALL`]), listed in the help.
fn task_parser() -> impl clap::builder::TypedValueParser<Value = TaskKind> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(TaskKind::ALL.iter().map(|k| k.name()))
        .try_map(|name| name.parse::<TaskKind>())
}

/// `tawdi merge`: the shards' `shard.json` files into one report.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The shards' output directories (each holding shard.json).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where the report goes (results.json, results.md, plots).
    #[arg(long)]
    out: PathBuf,
    /// No progress lines.
    #[arg(long)]
    quiet: bool,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    if let Some(path) = &args.sweep {
        let sweep = crate::sweep::load(path)?;
        return run_sweep(&args, sweep);
    }
    let kind = args.task;
    let overrides = Overrides {
        quick: args.quick,
        iterations: args.iterations,
        episodes_per_iteration: args.episodes,
        tests_per_iteration: args.tests,
        epochs: args.epochs,
        temperature: args.temperature,
        disturbance_scale: args.disturbance_scale,
        demonstration_noise: args.demonstration_noise,
        sigma_estimate: args.sigma_estimate,
    };
    let seeds: Vec<u64> = args::seed_range(args.first_seed, args.seeds).map_err(anyhow::Error::msg)?.collect();
    let protocol = Protocol::new(kind, &overrides, args.methods, seeds)?;
    let config = &protocol.config;
    let threads = threads(args.threads);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;

    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let jobs = shard.jobs(&protocol);
    let quiet = args.quiet;
    if !quiet {
        let part = args.shard.map(|s| format!(" | shard {s}: {} of them", jobs.len())).unwrap_or_default();
        eprintln!(
            "reproduce: task {} | {} methods × {} seeds = {} runs{part} | K={} E={} tests={} epochs={} β={} | {} threads",
            kind.name(),
            protocol.methods.len(),
            protocol.seeds.len(),
            protocol.jobs().len(),
            config.iterations,
            config.episodes_per_iteration,
            config.tests_per_iteration,
            config.policy.epochs,
            config.temperature,
            threads
        );
    }
    if let Some(s) = args.shard {
        begin_shard(&args.out, &format!("shard {s}"))?;
    }
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let meter = Meter::new("reproduce", jobs.len() as u64, "runs", quiet);
    let outputs = run_jobs(&jobs, threads, |job| {
        let t0 = Instant::now();
        let output = protocol.run_output(job);
        let fin = output.summary.iterations.last().map(|it| summarize(&it.test_achievements).mean).unwrap_or(f64::NAN);
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        meter.note(&format!(
            "[{n:>3}/{}] {:7} seed {:>3}: final achievement {fin:>9.4} ({:.1} s, {:.0} s elapsed)",
            jobs.len(),
            job.method.name(),
            job.seed,
            t0.elapsed().as_secs_f64(),
            started.elapsed().as_secs_f64()
        ));
        meter.set(n as u64);
        output
    });
    meter.finish();
    if let Some(s) = args.shard {
        finish_shard(&args.out, ShardFile::new(protocol, s, outputs).to_json()?)?;
        if !quiet {
            eprintln!("wrote shard {s} to {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
        }
        return Ok(());
    }
    write_report(&protocol, &outputs, &args.out)?;
    if !quiet {
        eprintln!("wrote {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
    }
    Ok(())
}

/// A shard starts in `out`: any old `shard.json` goes and the
/// `shard.started` marker is written, so a shard that dies leaves the marker
/// and no `shard.json` (what `merge` reports as unfinished).
fn begin_shard(out: &std::path::Path, what: &str) -> anyhow::Result<()> {
    let _ = std::fs::remove_file(out.join("shard.json"));
    write_file(&out.join("shard.started"), format!("{what} started; shard.json is written when it finishes\n"))
}

/// A shard ends in `out`: its `shard.json` is written (atomically), then
/// the `shard.started` marker is removed.
fn finish_shard(out: &std::path::Path, json: String) -> anyhow::Result<()> {
    write_file(&out.join("shard.json"), json)?;
    let marker = out.join("shard.started");
    std::fs::remove_file(&marker).with_context(|| format!("removing {}", marker.display()))
}

/// The worker threads: `--threads`, or the available cores.
fn threads(flag: Option<usize>) -> usize {
    flag.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1)
}

/// `reproduce --sweep`: every configuration's jobs (or `--shard`'s slice of
/// them) on one pool of threads, then the sweep's report or `shard.json`.
fn run_sweep(args: &Args, sweep: Sweep) -> anyhow::Result<()> {
    let threads = threads(args.threads);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let all = sweep.jobs();
    let total = all.len();
    let jobs = shard.slice(all);
    let quiet = args.quiet;
    if !quiet {
        let part = args.shard.map(|s| format!(" | shard {s}: {} of them", jobs.len())).unwrap_or_default();
        let swept: Vec<&str> = sweep.swept().into_iter().map(|p| p.symbol()).collect();
        eprintln!(
            "reproduce --sweep: task {} | {} configurations (swept: {}) × {} methods × {} seeds = {total} runs{part} | {threads} threads",
            sweep.spec.task,
            sweep.configurations.len(),
            if swept.is_empty() { "nothing".to_string() } else { swept.join(", ") },
            sweep.configurations.first().map_or(0, |c| c.protocol.methods.len()),
            sweep.spec.seeds,
        );
    }
    if let Some(s) = args.shard {
        begin_shard(&args.out, &format!("sweep shard {s}"))?;
    }
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let meter = Meter::new("reproduce --sweep", jobs.len() as u64, "runs", quiet);
    let outputs = run_jobs(&jobs, threads, |job| {
        let t0 = Instant::now();
        let output = sweep.run_output(job);
        let fin = output.output.summary.iterations.last().map(|it| summarize(&it.test_achievements).mean);
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        meter.note(&format!(
            "[{n:>4}/{}] {} {:7} seed {:>3}: final achievement {:>9.4} ({:.1} s, {:.0} s elapsed)",
            jobs.len(),
            output.configuration,
            job.job.method.name(),
            job.job.seed,
            fin.unwrap_or(f64::NAN),
            t0.elapsed().as_secs_f64(),
            started.elapsed().as_secs_f64()
        ));
        meter.set(n as u64);
        output
    });
    meter.finish();
    if let Some(s) = args.shard {
        finish_shard(&args.out, SweepShardFile::new(sweep, s, outputs).to_json()?)?;
        if !quiet {
            eprintln!("wrote sweep shard {s} to {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
        }
        return Ok(());
    }
    write_sweep_report(&sweep, &outputs, &args.out, threads, quiet)?;
    if !quiet {
        eprintln!("wrote {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
    }
    Ok(())
}

/// Write a sweep's report into `out`: each configuration's report in its
/// folder (made on `threads` threads: each recomputes its demonstrators'
/// levels), then `sweep.json` and `results.md`; print the findings table.
fn write_sweep_report(
    sweep: &Sweep,
    outputs: &[SweepOutput],
    out: &std::path::Path,
    threads: usize,
    quiet: bool,
) -> anyhow::Result<()> {
    let groups = sweep.group(outputs);
    let meter = Meter::new("report", groups.len() as u64, "configurations", quiet);
    let done = AtomicUsize::new(0);
    let indices: Vec<usize> = (0..groups.len()).collect();
    let reports = run_jobs(&indices, threads, |i| {
        let (c, outs) = &groups[i];
        let report = tawdi_research::report(&c.protocol, outs);
        meter.set(done.fetch_add(1, Ordering::Relaxed) as u64 + 1);
        report
    });
    meter.finish();
    let mut results = Vec::with_capacity(reports.len());
    for ((c, _), report) in groups.iter().zip(reports) {
        let report = report?;
        let dir = out.join(&c.key);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        for (name, text) in report.files {
            write_file(&dir.join(name), text)?;
        }
        results.push(report.results);
    }
    let refs: Vec<&tawdi::experiment::Results> = results.iter().collect();
    for (name, text) in tawdi_research::sweep::summary_files(sweep, &refs)? {
        if name == "results.md"
            && let Some(table) = text.split("## Findings across configurations\n\n").nth(1)
            && let Some(table) = table.split("\n\n").next()
        {
            println!("{table}\n");
        }
        write_file(&out.join(name), text)?;
    }
    Ok(())
}

/// Write `text` to `path` atomically.
fn write_file(path: &std::path::Path, text: String) -> anyhow::Result<()> {
    tawdi_bridge::fsio::write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// Write the report of `outputs` into `out` and print its table.
fn write_report(protocol: &Protocol, outputs: &[JobOutput], out: &std::path::Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let report = tawdi_research::report(protocol, outputs)?;
    for (name, text) in report.files {
        write_file(&out.join(name), text)?;
    }
    println!("{}", markdown::summary_table(&report.results));
    Ok(())
}

/// `tawdi merge DIR... --out DIR`.
pub fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let mut files = Vec::with_capacity(args.dirs.len());
    let meter = Meter::new("merge: reading shards", args.dirs.len() as u64, "shards", args.quiet);
    for dir in &args.dirs {
        let path = dir.join("shard.json");
        let name = dir.display().to_string();
        if !path.exists() {
            if dir.join("shard.started").exists() {
                anyhow::bail!("{name}: the shard started but did not finish (shard.started, no shard.json)");
            }
            anyhow::bail!("{name}: no shard.json (not a shard's output directory?)");
        }
        let text = crate::files::read_shard(&path)?;
        let file = AnyShardFile::from_json(&text).with_context(|| format!("reading {}", path.display()))?;
        files.push((name, file));
        meter.set(files.len() as u64);
    }
    meter.finish();
    let shards = args.dirs.len();
    match tawdi_research::merge_any(files)? {
        Merged::Protocol(protocol, outputs) => {
            if !args.quiet {
                eprintln!(
                    "merge: {shards} shards, {} runs of task {} → {}",
                    outputs.len(),
                    protocol.task,
                    args.out.display()
                );
            }
            write_report(&protocol, &outputs, &args.out)
        }
        Merged::Sweep(sweep, outputs) => {
            if !args.quiet {
                eprintln!(
                    "merge: {shards} sweep shards, {} runs of {} configurations of task {} → {}",
                    outputs.len(),
                    sweep.configurations.len(),
                    sweep.spec.task,
                    args.out.display()
                );
            }
            std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
            write_sweep_report(&sweep, &outputs, &args.out, threads(None), args.quiet)
        }
    }
}

/// Run every job on `threads` worker threads (each takes the next job not
/// yet taken); the records come back in the order of `jobs`.
fn run_jobs<J: Copy + Sync, T: Send>(jobs: &[J], threads: usize, run: impl Fn(J) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<T>>> = Mutex::new(jobs.iter().map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&job) = jobs.get(i) else { break };
                    let record = run(job);
                    slots.lock().expect("no worker panicked")[i] = Some(record);
                }
            });
        }
    });
    slots.into_inner().expect("no worker panicked").into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_come_back_in_grid_order_whatever_the_thread_count() {
        let o =
            Overrides { iterations: Some(1), epochs: Some(1), tests_per_iteration: Some(1), ..Overrides::default() };
        let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::BcAll, Method::BcStar], vec![0, 1]).unwrap();
        let jobs = p.jobs();
        for threads in [1, 3, 8] {
            let runs = run_jobs(&jobs, threads, |j| p.run(j));
            let order: Vec<(Method, u64)> = runs.iter().map(|r| (r.method, r.seed)).collect();
            assert_eq!(order, jobs.iter().map(|j| (j.method, j.seed)).collect::<Vec<_>>(), "{threads} threads");
        }
        assert!(run_jobs(&[] as &[tawdi_research::Job], 4, |j| p.run(j)).is_empty());
    }
}
