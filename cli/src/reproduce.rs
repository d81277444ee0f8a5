//! `tawdi reproduce`: the paper's protocol for every method over many seeds,
//! and `tawdi merge`: the shards of one split back into one report.
//!
//! The protocol, its job grid, the shards and the report are
//! `tawdi_research`'s; these commands parse the flags, run the jobs on one pool
//! of worker threads (`tawdi_threads`: the (method, seed) runs spread over
//! the available cores, and each run's episodes over the cores the runs
//! leave idle, so one run alone uses them all; the same bytes on any number
//! of threads) and write to `--out`: `results.json`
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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use tawdi::TaskKind;
use tawdi::alg1::{Method, SigmaEstimate};
use tawdi::stats::summarize;
use tawdi_bridge::args;
use tawdi_research::{
    AnyShardFile, Job, JobOutput, Merged, Overrides, Protocol, Shard, ShardFile, Sweep, SweepJob, SweepOutput,
    SweepShardFile, markdown,
};
use tawdi_threads::Pool;

use crate::parameters::ProtocolFlags;
use crate::progress::Meter;

/// The flags besides the parameter registry's that a sweep file replaces
/// (the registry's flags conflict with `--sweep` on their own:
/// [`crate::parameters::augment`]).
const PROTOCOL_FLAGS: [&str; 6] = ["task", "seeds", "first_seed", "methods", "sigma_estimate", "quick"];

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
    /// The protocol parameters (β, σ, α, K, E, epochs, tests): one flag
    /// each, from the core's parameter registry.
    #[command(flatten)]
    protocol: ProtocolFlags,
    /// Which states' residuals estimate Σ: held-out (π^k on the states held
    /// out of every training, DART's partition; the default) or in-sample
    /// (π^k on the states it was trained on); docs/decisions.md §20.
    #[arg(long, value_parser = args::sigma_estimate)]
    sigma_estimate: Option<SigmaEstimate>,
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
    let pool = Pool::new(threads(args.threads))?;
    let pool = &pool;
    let quiet = args.quiet;
    if let Some(path) = &args.sweep {
        let sweep = crate::sweep::load(path)?;
        let swept: Vec<&str> = sweep.swept().into_iter().map(|p| p.symbol).collect();
        let header = format!(
            "task {} | {} configurations (swept: {}) × {} methods × {} seeds",
            sweep.spec.task,
            sweep.configurations.len(),
            if swept.is_empty() { "nothing".to_string() } else { swept.join(", ") },
            sweep.configurations.first().map_or(0, |c| c.protocol.methods.len()),
            sweep.spec.seeds,
        );
        return pipeline(
            &args,
            Pipeline {
                name: "reproduce --sweep",
                header,
                jobs: sweep.jobs(),
                run: |job: SweepJob| {
                    let output = pool.sweep_run_output(&sweep, job);
                    let line = format!("{} {:7} seed {:>3}", output.configuration, job.job.method.name(), job.job.seed);
                    let fin = output.output.summary.iterations.last().map(|it| summarize(&it.test_achievements).mean);
                    (output, line, fin)
                },
                shard_json: |s, outputs| Ok(SweepShardFile::new(sweep.clone(), s, outputs).to_json()?),
                report: |outputs: Vec<SweepOutput>| write_sweep_report(&sweep, &outputs, &args.out, pool, quiet),
            },
            pool,
        );
    }
    let overrides =
        Overrides { quick: args.quick, values: args.protocol.values.clone(), sigma_estimate: args.sigma_estimate };
    let seeds: Vec<u64> = args::seed_range(args.first_seed, args.seeds)
        .with_context(|| format!("--first-seed {} --seeds {}", args.first_seed, args.seeds))?
        .collect();
    let protocol = Protocol::new(args.task, &overrides, args.methods.clone(), seeds)?;
    let c = &protocol.config;
    let header = format!(
        "task {} | {} methods × {} seeds | K={} E={} tests={} epochs={} β={}",
        args.task.name(),
        protocol.methods.len(),
        protocol.seeds.len(),
        c.iterations,
        c.episodes_per_iteration,
        c.tests_per_iteration,
        c.policy.epochs,
        c.temperature,
    );
    pipeline(
        &args,
        Pipeline {
            name: "reproduce",
            header,
            jobs: protocol.jobs(),
            run: |job: Job| {
                let output = pool.run_output(&protocol, job);
                let fin = output.summary.iterations.last().map(|it| summarize(&it.test_achievements).mean);
                (output, format!("{:7} seed {:>3}", job.method.name(), job.seed), fin)
            },
            shard_json: |s, outputs| Ok(ShardFile::new(protocol.clone(), s, outputs).to_json()?),
            report: |outputs: Vec<JobOutput>| write_report(&protocol, &outputs, &args.out),
        },
        pool,
    )
}

/// One `reproduce`: a grid of jobs (a protocol's or a sweep's), how to run
/// one (its output, a name for the progress line, its final achievement),
/// and what to write when all ran (a shard's `shard.json`, or the report).
struct Pipeline<J, R, S, W> {
    name: &'static str,
    header: String,
    jobs: Vec<J>,
    run: R,
    shard_json: S,
    report: W,
}

/// Run `p`'s jobs (`--shard`'s slice of them) on the pool's (`--threads`)
/// threads with progress, then write `shard.json` or the report: the one
/// pipeline of a single protocol and a sweep.
fn pipeline<J, O, R, S, W>(args: &Args, p: Pipeline<J, R, S, W>, pool: &Pool) -> anyhow::Result<()>
where
    J: Copy + Sync,
    O: Send,
    R: Fn(J) -> (O, String, Option<f64>) + Sync,
    S: FnOnce(Shard, Vec<O>) -> anyhow::Result<String>,
    W: FnOnce(Vec<O>) -> anyhow::Result<()>,
{
    let threads = pool.threads();
    let quiet = args.quiet;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let total = p.jobs.len();
    let jobs = args.shard.unwrap_or(Shard::WHOLE).slice(p.jobs);
    if !quiet {
        let part = args.shard.map(|s| format!(" | shard {s}: {} of them", jobs.len())).unwrap_or_default();
        eprintln!("{}: {} = {total} runs{part} | {threads} threads", p.name, p.header);
    }
    let what = if p.name.ends_with("--sweep") { "sweep shard" } else { "shard" };
    if let Some(s) = args.shard {
        begin_shard(&args.out, &format!("{what} {s}"))?;
    }
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let meter = Meter::new(p.name, jobs.len() as u64, "runs", quiet);
    let run = &p.run;
    let outputs = pool.map(&jobs, |&job| {
        let t0 = Instant::now();
        let (output, name, fin) = run(job);
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        meter.note(&format!(
            "[{n:>4}/{}] {name}: final achievement {:>9.4} ({:.1} s, {:.0} s elapsed)",
            jobs.len(),
            fin.unwrap_or(f64::NAN),
            t0.elapsed().as_secs_f64(),
            started.elapsed().as_secs_f64()
        ));
        meter.set(n as u64);
        output
    });
    meter.finish();
    if let Some(s) = args.shard {
        finish_shard(&args.out, (p.shard_json)(s, outputs)?)?;
        if !quiet {
            eprintln!("wrote {what} {s} to {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
        }
        return Ok(());
    }
    (p.report)(outputs)?;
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

/// Write a sweep's report into `out`: each configuration's report in its
/// folder (made on the pool's threads: each recomputes its demonstrators'
/// levels), then `sweep.json` and `results.md`; print the findings table.
fn write_sweep_report(
    sweep: &Sweep,
    outputs: &[SweepOutput],
    out: &std::path::Path,
    pool: &Pool,
    quiet: bool,
) -> anyhow::Result<()> {
    let groups = sweep.group(outputs);
    let meter = Meter::new("report", groups.len() as u64, "configurations", quiet);
    let done = AtomicUsize::new(0);
    let indices: Vec<usize> = (0..groups.len()).collect();
    let reports = pool.map(&indices, |&i| {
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
            write_sweep_report(&sweep, &outputs, &args.out, &Pool::new(threads(None))?, args.quiet)
        }
    }
}
