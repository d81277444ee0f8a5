//! `tawdi reproduce`: the paper's protocol for every method over many seeds.
//!
//! The protocol, its job grid and the report are `tawdi_research`'s; this
//! command parses the flags, runs the jobs on plain threads (one job per
//! (method, seed) pair, spread over the available cores) and writes to
//! `--out`: `results.json` ([`tawdi::experiment::Results`]), `results.md`
//! (the paper's findings checked against the numbers, generated, never typed
//! by hand), and SVG plots: `achievement.svg`, `disturbance.svg`,
//! `convergence.svg`, `trajectories.svg`.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use tawdi::TaskKind;
use tawdi::alg1::{Method, RunRecord};
use tawdi::stats::summarize;
use tawdi_bridge::args;
use tawdi_research::{Job, Overrides, Protocol, markdown, plots, results_json};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task: reaching or excavation.
    #[arg(long, default_value = "reaching")]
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
    let kind = args.task;
    let overrides = Overrides {
        quick: args.quick,
        iterations: args.iterations,
        episodes_per_iteration: args.episodes,
        tests_per_iteration: args.tests,
        epochs: args.epochs,
        temperature: args.temperature,
        disturbance_scale: args.disturbance_scale,
    };
    let seeds: Vec<u64> = args::seed_range(args.first_seed, args.seeds).map_err(anyhow::Error::msg)?.collect();
    let protocol = Protocol::new(kind, &overrides, args.methods, seeds)?;
    let config = &protocol.config;
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;

    let jobs = protocol.jobs();
    eprintln!(
        "reproduce: task {} | {} methods × {} seeds = {} runs | K={} E={} tests={} epochs={} β={} | {} threads",
        kind.name(),
        protocol.methods.len(),
        protocol.seeds.len(),
        jobs.len(),
        config.iterations,
        config.episodes_per_iteration,
        config.tests_per_iteration,
        config.policy.epochs,
        config.temperature,
        threads
    );
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let runs = run_jobs(&jobs, threads, |job| {
        let t0 = Instant::now();
        let record = protocol.run(job);
        let fin = record.iterations.last().map(|it| summarize(&it.test_achievements).mean).unwrap_or(f64::NAN);
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        eprintln!(
            "[{n:>3}/{}] {:7} seed {:>3}: final achievement {fin:>9.4} ({:.1} s, {:.0} s elapsed)",
            jobs.len(),
            job.method.name(),
            job.seed,
            t0.elapsed().as_secs_f64(),
            started.elapsed().as_secs_f64()
        );
        record
    });
    let results = protocol.results(&runs);
    let write = |name: &str, text: String| -> anyhow::Result<()> {
        let path = args.out.join(name);
        tawdi_bridge::fsio::write_atomic(&path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
    };
    write("results.json", results_json(&results)?)?;
    for (name, svg) in plots::plots(kind, &results, &runs) {
        write(name, svg)?;
    }
    write("results.md", markdown::findings_markdown(&results))?;
    eprintln!("wrote {} in {:.0} s", args.out.display(), started.elapsed().as_secs_f64());
    println!("{}", markdown::summary_table(&results));
    Ok(())
}

/// Run every job on `threads` worker threads (each takes the next job not
/// yet taken); the records come back in the order of `jobs`.
fn run_jobs(jobs: &[Job], threads: usize, run: impl Fn(Job) -> RunRecord + Sync) -> Vec<RunRecord> {
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<RunRecord>>> = Mutex::new(jobs.iter().map(|_| None).collect());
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
        assert!(run_jobs(&[], 4, |j| p.run(j)).is_empty());
    }
}
