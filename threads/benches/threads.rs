//! `cargo bench -p tawdi-threads --bench threads [-- quick]` (run by `cargo
//! xtask bench`): one TAW-DI excavation run (the task's defaults, seed 0)
//! through `alg1::run_on` on one worker thread and on every core, side by
//! side in one process, alternating, [`REPEATS`] times each (`quick`: 2
//! iterations, once each).
//!
//! Also, once, the run's work per phase, measured serially (each episode
//! and each learner step timed alone): the collection episodes, the
//! training of π^k, Σ's estimate, the test episodes. From those it
//! estimates the run on 4, 8 and 16 cores under ideal scheduling (below,
//! [`estimate`]). Checks that every run gives the serial run's record, bit
//! for bit. With `TAWDI_THREADS_MD` set, writes the tables there
//! (`docs/threads-bench.md`, generated: regenerate, do not edit).

use std::time::Instant;

use tawdi::TaskKind;
use tawdi::alg1::{Learner, Method, RunRecord, ScenarioShape, run, run_on};
use tawdi::parameter::ITERATIONS;
use tawdi_research::{Overrides, Protocol};
use tawdi_threads::{Pool, PoolEpisodes};

/// Repeats of each thread count (alternating).
const REPEATS: usize = 3;

/// One iteration's work, seconds: each collection episode, the training,
/// Σ's estimate, each test episode.
#[derive(Clone, Debug, Default)]
struct Work {
    collection: Vec<f64>,
    training: f64,
    sigma: f64,
    tests: Vec<f64>,
}

/// The run as Alg. 1's loop, serially on one scenario, each episode and
/// step timed alone; its record (the serial run's, checked by the caller).
fn work(p: &Protocol) -> (Vec<Work>, f64, RunRecord) {
    let mut scenario = p.scenario();
    let shape = ScenarioShape::of(&scenario);
    let mut learner = Learner::new(Method::TawDi, p.config.clone(), 0, shape.obs_dim, shape.action_dim);
    let secs = |t: Instant| t.elapsed().as_secs_f64();
    let start = Instant::now();
    let mut iterations = Vec::new();
    let mut last_tests = Vec::new();
    for _k in 0..p.config.iterations {
        let mut w = Work::default();
        let mut collected = Vec::new();
        for job in learner.collection_jobs(shape.demonstrators) {
            let t = Instant::now();
            collected.push(job.run(&mut scenario));
            w.collection.push(secs(t));
        }
        learner.add_collected(collected);
        let t = Instant::now();
        learner.update_policy();
        w.training = secs(t);
        let t = Instant::now();
        learner.update_disturbance();
        w.sigma = secs(t);
        last_tests.clear();
        for job in learner.test_jobs() {
            let t = Instant::now();
            last_tests.push(job.run(&mut scenario));
            w.tests.push(secs(t));
        }
        learner.add_tests(&last_tests);
        learner.end_iteration();
        iterations.push(w);
    }
    (iterations, secs(start), learner.into_record(last_tests))
}

/// Wall seconds of one `run_on` on `pool`, and its record.
fn wall(p: &Protocol, pool: &Pool) -> (f64, RunRecord) {
    let make = || p.scenario();
    let t = Instant::now();
    let record = pool.install(|| run_on(&mut PoolEpisodes::new(&make), Method::TawDi, &p.config, 0));
    (t.elapsed().as_secs_f64(), record)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The makespan of `times` list-scheduled in order on `c` workers (each job
/// to the worker free first).
fn makespan(times: &[f64], c: usize) -> f64 {
    let mut free = vec![0.0f64; c.max(1)];
    for t in times {
        let w = (0..free.len()).min_by(|&a, &b| free[a].total_cmp(&free[b])).expect("a worker");
        free[w] += t;
    }
    free.into_iter().fold(0.0, f64::max)
}

/// The run on `c` cores under ideal scheduling, as `run_on` orders it:
/// iteration k's collection, training and Σ (its critical path: the
/// collection list-scheduled on `c` workers, then the serial steps) beside
/// π^{k-1}'s tests; each such stretch takes the longest of the critical
/// path, the longest test episode, and the stretch's work spread evenly
/// over the cores; then π^{K-1}'s tests alone. `bookkeeping` (the serial
/// run's time outside the measured pieces) is added as it is.
fn estimate(iterations: &[Work], bookkeeping: f64, c: usize) -> f64 {
    let c_f = c as f64;
    let mut total = bookkeeping;
    let mut previous_tests: &[f64] = &[];
    for w in iterations {
        let chain = makespan(&w.collection, c) + w.training + w.sigma;
        let longest_test = previous_tests.iter().copied().fold(0.0, f64::max);
        let spread =
            (previous_tests.iter().sum::<f64>() + w.collection.iter().sum::<f64>() + w.training + w.sigma) / c_f;
        total += chain.max(longest_test).max(spread);
        previous_tests = &w.tests;
    }
    total + makespan(previous_tests, c)
}

fn same(a: &RunRecord, b: &RunRecord) -> bool {
    a.iterations == b.iterations && a.dataset == b.dataset && a.policy == b.policy && a.last_tests == b.last_tests
}

fn main() {
    let quick = std::env::args().any(|a| a == "quick");
    let overrides = if quick { Overrides::new().with(&ITERATIONS, 2) } else { Overrides::new() };
    let p =
        Protocol::new(TaskKind::Excavation, &overrides, vec![Method::TawDi], vec![0]).expect("the defaults are valid");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let one = Pool::new(1).expect("a pool");
    let all = Pool::new(cores).expect("a pool");
    let repeats = if quick { 1 } else { REPEATS };
    let c = &p.config;
    let what = format!(
        "one TAW-DI excavation run (K = {}, E = {}, {} tests per iteration, seed 0)",
        c.iterations, c.episodes_per_iteration, c.tests_per_iteration
    );
    println!("{what}: 1 thread vs {cores} threads through run_on, alternating, {repeats} each");
    let reference = run(&mut p.scenario(), Method::TawDi, &p.config, 0);
    let (iterations, serial_wall, record) = work(&p);
    assert!(same(&record, &reference), "the timed serial loop is not alg1::run");
    let (mut ones, mut alls, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..repeats {
        let (a, rec_a) = wall(&p, &one);
        let (b, rec_b) = wall(&p, &all);
        assert!(same(&rec_a, &reference), "1 thread: not the serial run");
        assert!(same(&rec_b, &reference), "{cores} threads: not the serial run");
        println!("  repeat {}: 1 thread {a:.2} s, {cores} threads {b:.2} s: {:.2}x", r + 1, a / b);
        ratios.push(a / b);
        ones.push(a);
        alls.push(b);
    }
    let (one_s, all_s, ratio) = (median(ones), median(alls), median(ratios));

    let sum = |f: fn(&Work) -> f64| iterations.iter().map(f).sum::<f64>();
    let collection = sum(|w| w.collection.iter().sum());
    let training = sum(|w| w.training);
    let sigma = sum(|w| w.sigma);
    let tests = sum(|w| w.tests.iter().sum());
    let bookkeeping = (serial_wall - collection - training - sigma - tests).max(0.0);

    let date = std::env::var("TAWDI_BENCH_DATE").unwrap_or_else(|_| "unknown date".into());
    let mut md = String::new();
    md.push_str("# One run on every core (generated)\n\n");
    md.push_str(
        "Made by `cargo xtask bench` (`cargo bench -p tawdi-threads --bench threads`, threads/benches/threads.rs); ",
    );
    md.push_str("regenerate, do not edit. What it means: [performance.md](performance.md), \"Every core\".\n\n");
    md.push_str(&format!(
        "Run of {date} on {cores} cores: {what}. Every run below gave the serial run's record bit for bit (checked by \
         the bench).\n\n"
    ));
    md.push_str("## The run's work, measured serially (each piece timed alone)\n\n");
    md.push_str("| piece | seconds | share | on a pool |\n|---|---:|---:|---|\n");
    println!("the run's work, serially ({serial_wall:.2} s):");
    let pieces = [
        ("collection episodes", collection, "in parallel"),
        ("training π^k", training, "serial, beside π^(k-1)'s tests"),
        ("Σ's estimate", sigma, "serial, beside π^(k-1)'s tests"),
        ("test episodes", tests, "in parallel, beside the next iteration"),
        ("bookkeeping between the pieces", bookkeeping, "serial"),
    ];
    for (name, s, how) in pieces {
        println!("  {name:32} {s:7.2} s {:5.1} %  {how}", 100.0 * s / serial_wall);
        md.push_str(&format!("| {name} | {s:.2} | {:.1} % | {how} |\n", 100.0 * s / serial_wall));
    }
    md.push_str(&format!("| **the run** | **{serial_wall:.2}** | 100 % | |\n\n"));

    md.push_str(&format!("## The run through `run_on`, side by side ({repeats} alternations, medians)\n\n"));
    md.push_str(&format!(
        "| 1 thread | {cores} threads | paired ratio (median of each alternation's 1-thread / {cores}-thread) |\n\
         |---:|---:|---:|\n| {one_s:.2} s | {all_s:.2} s | **{ratio:.2}×** |\n\n"
    ));
    println!("run_on: 1 thread {one_s:.2} s, {cores} threads {all_s:.2} s (medians), paired ratio {ratio:.2}x");

    md.push_str("## Estimated on more cores\n\n");
    md.push_str("From the serial work above, under ideal scheduling: each iteration's collection, training and Σ ");
    md.push_str("(the critical path) beside the previous iteration's tests, each stretch as long as the longest of ");
    md.push_str("the critical path, the longest test episode and its work spread evenly over the cores; then the ");
    md.push_str(
        "last tests alone; the bookkeeping added serially. An optimistic estimate: no scheduling overhead.\n\n",
    );
    md.push_str("| cores | the run (s) | speed-up over the serial run |\n|---:|---:|---:|\n");
    println!("estimated under ideal scheduling:");
    for c in [1, 2, 4, 8, 16, 1024] {
        let t = estimate(&iterations, bookkeeping, c);
        let label = if c == 1024 { "∞".to_string() } else { c.to_string() };
        println!("  {label:>4} cores: {t:7.2} s, {:.2}x", serial_wall / t);
        md.push_str(&format!("| {label} | {t:.2} | {:.2}× |\n", serial_wall / t));
    }
    if let Ok(path) = std::env::var("TAWDI_THREADS_MD") {
        std::fs::write(&path, md).unwrap_or_else(|e| panic!("writing {path}: {e}"));
        println!("wrote {path}");
    }
}
