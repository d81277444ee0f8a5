//! Speed of policy training and inference, side by side with PyTorch, and of
//! the simulators and the whole TAW-DI loop.
//!
//! ```text
//! cargo bench -p tawdi --bench train                  # everything
//! cargo bench -p tawdi --bench train -- train         # training + inference + sgemm only
//! cargo bench -p tawdi --bench train -- quick         # fewer repeats, no TAW-DI run
//! TAWDI_BENCH_JSON=out.json cargo bench ...           # also write the figures as JSON
//! cargo bench -p tawdi --bench train -- phases        # only where one TAW-DI run's time goes
//! cargo bench -p tawdi --bench train -- profile       # 2 epochs of tanh, n = 12,000 only
//!                                                     # (for valgrind --tool=callgrind)
//! ```
//!
//! Prints medians over repeats (wall clock, and the thread's on-CPU time from
//! `/proc/thread-self/schedstat` where it exists: this machine is shared, and
//! on-CPU time is the figure that other processes disturb least) of:
//! - training samples/s of the paper's network 31 → 64 → 64 → 3 (tanh and
//!   relu), batch 256, Adam, weighted MSE, f32, one thread, on 12,000 and
//!   120,000 synthetic samples;
//! - single-state inference latency;
//! - one core's sgemm peak (`matrixmultiply` at 256×256×256, which picks the
//!   widest SIMD the CPU has at run time) and the fraction of it training
//!   reaches;
//! - PyTorch on the same network and data (`bench/pytorch_mlp.py`) when
//!   `python3 -c "import torch"` works, and the ratio;
//! - excavation and reaching control steps/s and the real-time factor, and the
//!   wall time of one TAW-DI excavation run (K = 10, E = 2, the task's 10 tests/iteration);
//! - where one TAW-DI run's on-CPU time goes, per task: simulation, the
//!   demonstrator, policy inference in tests, training, Σ estimation, the rest.
//!
//! The synthetic data is defined so that Python can regenerate it exactly
//! (see [`synthetic`]); a checksum of the trained policy is printed so that
//! builds (portable, target-cpu=native, wasm) can be compared bit for bit.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_types,
    reason = "a program around the core, not the core: it times, reads the environment and writes files (core/clippy.toml)"
)]

use std::process::Command;
use std::time::Instant;

use tawdi::alg1::{EpisodeKind, EpisodeSeeds, Method, MethodConfig, run, run_episode};
use tawdi::disturbance::Disturbance;
use tawdi::policy::kernels::{Kernel, with_kernel};
use tawdi::policy::{Activation, PolicyConfig, Trainer};

/// The synthetic data, shared with the wasm32 bench (`bench/wasm-train`).
#[path = "common/data.rs"]
mod data;

use data::{ACT, OBS, fnv1a, synthetic};

/// Network of the paper (Sec. V-A) on the excavation state (`OBS` → … → `ACT`).
const HIDDEN: [usize; 2] = [64, 64];
const BATCH: usize = 256;

/// Multiply–adds of the three layers, ×2 for FLOPs.
fn layer_macs() -> (usize, usize) {
    let sizes = [OBS, HIDDEN[0], HIDDEN[1], ACT];
    let all: usize = sizes.windows(2).map(|w| w[0] * w[1]).sum();
    // Back-propagated errors are computed for every layer but the first.
    let not_first: usize = sizes.windows(2).skip(1).map(|w| w[0] * w[1]).sum();
    (all, not_first)
}

/// FLOPs of one sample's forward + backward pass: forward `2·Σ in·out`,
/// weight gradients `2·Σ in·out`, back-propagated errors `2·Σ_{l>1} in·out`
/// (≈ 33.7 kFLOP for 31 → 64 → 64 → 3; activations, biases and Adam are not
/// counted, as in a GEMM count).
fn flops_per_sample() -> f64 {
    let (all, not_first) = layer_macs();
    (2 * all + 2 * all + 2 * not_first) as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The calling thread's on-CPU time in seconds (Linux), if available.
fn cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Wall and on-CPU seconds of `f`.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, Option<f64>) {
    let c0 = cpu_time();
    let t0 = Instant::now();
    let out = f();
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, cpu_time()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    (out, wall, cpu)
}

fn config(activation: Activation, epochs: usize) -> PolicyConfig {
    // A constant step, as bench/pytorch_mlp.py trains.
    PolicyConfig {
        hidden: HIDDEN.to_vec(),
        activation,
        epochs,
        batch_size: BATCH,
        final_learning_rate: None,
        ..Default::default()
    }
}

fn names(ks: &[Kernel]) -> String {
    ks.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")
}

struct TrainResult {
    wall_sps: f64,
    cpu_sps: Option<f64>,
    checksum: u64,
    final_loss: f64,
}

/// Median samples/s of training on `n` samples for `epochs` (whitening and
/// set-up excluded: they are done once per data set, not per step).
fn bench_train(activation: Activation, n: usize, epochs: usize, repeats: usize) -> TrainResult {
    let data = synthetic(n);
    let cfg = config(activation, epochs);
    let (mut walls, mut cpus) = (Vec::new(), Vec::new());
    let mut checksum = 0;
    let mut final_loss = f64::NAN;
    for _ in 0..repeats {
        let mut trainer = Trainer::new(&cfg, data.clone(), 1).expect("valid data");
        let (_, wall, cpu) = timed(|| trainer.step_batches(usize::MAX));
        let samples = (n * epochs) as f64;
        walls.push(samples / wall);
        if let Some(c) = cpu {
            cpus.push(samples / c);
        }
        let (policy, losses) = trainer.finish();
        checksum = fnv1a(&policy.to_safetensors());
        final_loss = *losses.last().unwrap_or(&f64::NAN);
    }
    TrainResult {
        wall_sps: median(walls),
        cpu_sps: if cpus.is_empty() { None } else { Some(median(cpus)) },
        checksum,
        final_loss,
    }
}

/// Median µs of `Policy::act` on one state.
fn bench_inference(repeats: usize) -> f64 {
    let data = synthetic(2000);
    let policy = Trainer::new(&config(Activation::Tanh, 1), data.clone(), 1).expect("valid").finish().0;
    let mut action = [0.0f32; ACT];
    let mut per_call = Vec::new();
    let calls = 2000;
    for _ in 0..repeats {
        let t = Instant::now();
        for k in 0..calls {
            policy.act(&data.obs[k * OBS..(k + 1) * OBS], &mut action);
            std::hint::black_box(&action);
        }
        per_call.push(t.elapsed().as_secs_f64() / calls as f64);
    }
    median(per_call) * 1e6
}

/// The eight products of one training step at batch [`BATCH`]: name, `m`,
/// `n`, `k`, whether `A` is read transposed (a strided view) and the start.
/// Forward `x·Wᵀ + b` per layer, then per layer from the last the weight
/// gradient `xᵀ·δ` and (but for the first) the back-propagated `δ·W`.
fn step_products() -> Vec<(String, usize, usize, usize, bool, bool)> {
    let sizes = [OBS, HIDDEN[0], HIDDEN[1], ACT];
    let mut out = Vec::new();
    for l in 0..3 {
        let (i, o) = (sizes[l], sizes[l + 1]);
        out.push((format!("forward {}: x·Wᵀ + b ({BATCH}×{o}×{i})", l + 1), BATCH, o, i, false, true));
    }
    for l in (0..3).rev() {
        let (i, o) = (sizes[l], sizes[l + 1]);
        out.push((format!("weight gradient {}: xᵀ·δ ({i}×{o}×{BATCH})", l + 1), i, o, BATCH, true, false));
        if l > 0 {
            out.push((format!("error {}: δ·W ({BATCH}×{i}×{o})", l + 1), BATCH, i, o, false, false));
        }
    }
    // Numbered, so that the report (a sorted map) keeps the step's order.
    out.into_iter()
        .enumerate()
        .map(|(i, (name, m, n, k, t, b))| (format!("{}. {name}", i + 1), m, n, k, t, b))
        .collect()
}

/// One product's median time (µs) and GFLOP/s, by product name.
type ProductTimes = Vec<(String, f64, f64)>;

/// GFLOP/s of each variant on each product of a training step
/// ([`step_products`]): wall time of a loop of calls, median of `repeats`,
/// variants interleaved. Returns `(variant, [(product, µs, GFLOP/s)])`.
fn bench_products(repeats: usize) -> Vec<(Kernel, ProductTimes)> {
    use tawdi::policy::kernels::{Start, gemm};
    let variants: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
    let mut out: Vec<(Kernel, ProductTimes)> = variants.iter().map(|k| (*k, Vec::new())).collect();
    let mut pad = Vec::new();
    for (name, m, n, k, transposed, bias) in step_products() {
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 7919 % 1000) as f32) * 1e-3).collect();
        let b: Vec<f32> = (0..k * n).map(|i| ((i * 104_729 % 1000) as f32) * 1e-3).collect();
        let row: Vec<f32> = (0..n).map(|j| j as f32 * 0.01).collect();
        let mut c = vec![0.0f32; m * n];
        let (ars, acs) = if transposed { (1, m) } else { (k, 1) };
        let start = if bias { Start::Row(&row) } else { Start::Zero };
        // About 20 ms per timed loop.
        let calls = (2e7 / (m * n * k) as f64).ceil() as usize;
        let mut per_variant = vec![Vec::new(); variants.len()];
        for _ in 0..repeats {
            for (v, kernel) in variants.iter().enumerate() {
                let t = Instant::now();
                with_kernel(*kernel, || {
                    for _ in 0..calls {
                        gemm(m, n, k, &a, ars, acs, &b, n, &mut c, n, &mut pad, start);
                        std::hint::black_box(&mut c);
                    }
                });
                per_variant[v].push(t.elapsed().as_secs_f64() / calls as f64);
            }
        }
        for (v, times) in per_variant.into_iter().enumerate() {
            let t = median(times);
            out[v].1.push((name.clone(), t * 1e6, 2.0 * (m * n * k) as f64 / t * 1e-9));
        }
    }
    out
}

/// One core's sgemm peak, GFLOP/s, with matrixmultiply at 256³.
fn bench_sgemm(repeats: usize) -> f64 {
    let n = 256;
    let a: Vec<f32> = (0..n * n).map(|i| ((i * 7 % 13) as f32) * 0.1).collect();
    let b: Vec<f32> = (0..n * n).map(|i| ((i * 5 % 11) as f32) * 0.1).collect();
    let mut c = vec![0.0f32; n * n];
    let mut gflops = Vec::new();
    let reps = 40;
    for _ in 0..repeats {
        let t = Instant::now();
        for _ in 0..reps {
            #[allow(unsafe_code)]
            // SAFETY: the pointers and strides describe the three n×n buffers above.
            unsafe {
                matrixmultiply::sgemm(
                    n,
                    n,
                    n,
                    1.0,
                    a.as_ptr(),
                    n as isize,
                    1,
                    b.as_ptr(),
                    n as isize,
                    1,
                    0.0,
                    c.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
            std::hint::black_box(&c);
        }
        gflops.push((2 * n * n * n * reps) as f64 / t.elapsed().as_secs_f64() * 1e-9);
    }
    // The peak: the best repeat, not the median.
    gflops.into_iter().fold(0.0, f64::max)
}

/// PyTorch figures from `bench/pytorch_mlp.py`, or `None` with the reason.
fn pytorch(quick: bool) -> Result<serde_json::Value, String> {
    let python = python();
    let ok = Command::new(&python).args(["-c", "import torch"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !ok {
        return Err(format!("`{python} -c \"import torch\"` failed (pip install torch to compare)"));
    }
    pytorch_script(if quick { &["--quick"] } else { &[] })
}

/// The interpreter that runs `bench/pytorch_mlp.py`.
fn python() -> String {
    std::env::var("TAWDI_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// `bench/pytorch_mlp.py` with `args` (torch known to import): its JSON line.
fn pytorch_script(args: &[&str]) -> Result<serde_json::Value, String> {
    let python = python();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../bench/pytorch_mlp.py");
    let mut cmd = Command::new(&python);
    cmd.arg(script).args(args);
    let out = cmd.output().map_err(|e| format!("running {script}: {e}"))?;
    if !out.status.success() {
        return Err(format!("{script} failed: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{')).ok_or("no JSON line from the script")?;
    serde_json::from_str(line).map_err(|e| format!("bad JSON from the script: {e}"))
}

/// Control steps/s of a demonstration episode (median over repeats) and
/// the simulated seconds per step.
fn bench_task(sc: &mut tawdi::task::Scenario, repeats: usize) -> (f64, f64) {
    let dt = sc.task.info().dt;
    let zero = Disturbance::zero(sc.task.info().action_dim);
    let mut per_step = Vec::new();
    for r in 0..repeats {
        let d = sc.demonstrators[0].as_mut();
        let t = Instant::now();
        let tau = run_episode(
            EpisodeKind::Demonstration,
            sc.task.as_mut(),
            Some(d),
            None,
            &zero,
            EpisodeSeeds::collection(r as u64, 0, 0),
        );
        per_step.push(t.elapsed().as_secs_f64() / tau.len().max(1) as f64);
    }
    (1.0 / median(per_step), dt)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let only_train = args.iter().any(|a| a == "train");
    let quick = args.iter().any(|a| a == "quick");
    let repeats = if quick { 3 } else { 7 };
    if args.iter().any(|a| a == "profile") {
        let r = bench_train(Activation::Tanh, 12_000, 2, 1);
        println!("profile run: {:.3} M samples/s wall, policy fnv1a {:016x}", r.wall_sps * 1e-6, r.checksum);
        return;
    }
    if args.iter().any(|a| a == "phases") {
        for kind in [tawdi::TaskKind::Excavation, tawdi::TaskKind::Reaching] {
            let (p, same) = phase_breakdown(kind);
            println!("{} (equal to alg1::run: {same})", p.report(kind.name()));
        }
        return;
    }
    let mut json = serde_json::Map::new();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("machine load average: {}", load.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    json.insert("load_average".into(), load.split_whitespace().next().and_then(|s| s.parse::<f64>().ok()).into());

    let flops = flops_per_sample();
    println!(
        "network {OBS} → {} → {} → {ACT}, batch {BATCH}, Adam, weighted MSE, f32, one thread",
        HIDDEN[0], HIDDEN[1]
    );
    println!("one sample's forward + backward: {:.1} kFLOP", flops * 1e-3);
    json.insert("flops_per_sample".into(), flops.into());

    let sgemm = bench_sgemm(repeats);
    println!("sgemm peak (matrixmultiply 256³, best of {repeats}): {sgemm:.1} GFLOP/s");
    json.insert("sgemm_peak_gflops".into(), sgemm.into());

    let mut headline = None;
    for activation in [Activation::Tanh, Activation::Relu] {
        for (n, epochs) in [(12_000usize, 20usize), (120_000, 2)] {
            let r = bench_train(activation, n, if quick { epochs.div_ceil(2) } else { epochs }, repeats);
            let name = format!("{activation:?}").to_lowercase();
            let best = r.cpu_sps.unwrap_or(r.wall_sps);
            println!(
                "train {name:4} n = {n:6}: {:.3} M samples/s wall, {} on-CPU; {:.1} GFLOP/s = {:.1} % of sgemm peak; loss {:.4}; policy fnv1a {:016x}",
                r.wall_sps * 1e-6,
                r.cpu_sps.map_or("n/a".into(), |c| format!("{:.3} M samples/s", c * 1e-6)),
                best * flops * 1e-9,
                100.0 * best * flops * 1e-9 / sgemm,
                r.final_loss,
                r.checksum
            );
            let key = format!("train_{name}_{n}");
            json.insert(
                key,
                serde_json::json!({
                    "wall_samples_per_s": r.wall_sps,
                    "cpu_samples_per_s": r.cpu_sps,
                    "policy_fnv1a": format!("{:016x}", r.checksum),
                    "final_loss": r.final_loss,
                }),
            );
            if activation == Activation::Tanh && n == 12_000 {
                headline = Some(r);
            }
        }
    }
    // The kernel variants side by side: repeats interleaved (portable, avx2,
    // avx512f, portable, …) so that the machine's load falls on all alike.
    let variants: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
    println!("kernel variants on this CPU: {} (chosen: {})", names(&variants), Kernel::best().name());
    json.insert("kernel".into(), Kernel::best().name().into());
    let mut per_variant: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let mut sums = vec![0u64; variants.len()];
    for _ in 0..repeats {
        for (i, k) in variants.iter().enumerate() {
            let r = with_kernel(*k, || bench_train(Activation::Tanh, 12_000, if quick { 5 } else { 10 }, 1));
            per_variant[i].push(r.cpu_sps.unwrap_or(r.wall_sps));
            sums[i] = r.checksum;
        }
    }
    let portable_sps = median(per_variant[0].clone());
    let mut variant_json = serde_json::Map::new();
    for (i, k) in variants.iter().enumerate() {
        let sps = median(per_variant[i].clone());
        println!(
            "kernel {:8}: {:.3} M samples/s (median of {repeats}, tanh n = 12,000), {:.2}x portable, policy fnv1a {:016x}{}",
            k.name(),
            sps * 1e-6,
            sps / portable_sps,
            sums[i],
            if sums[i] == sums[0] { "" } else { "  <- DIFFERENT BITS" }
        );
        variant_json.insert(
            k.name().into(),
            serde_json::json!({"cpu_samples_per_s": sps, "policy_fnv1a": format!("{:016x}", sums[i])}),
        );
    }
    json.insert("kernel_variants".into(), variant_json.into());

    let products = bench_products(repeats);
    let mut products_json = serde_json::Map::new();
    for (kernel, rows) in &products {
        let mut per = serde_json::Map::new();
        for (name, us, gflops) in rows {
            println!("kernel {:8} {name:42}: {us:8.2} µs {gflops:6.1} GFLOP/s", kernel.name());
            per.insert(name.clone(), serde_json::json!({"us": us, "gflops": gflops}));
        }
        products_json.insert(kernel.name().into(), per.into());
    }
    json.insert("kernel_products".into(), products_json.into());

    let head = headline.expect("tanh 12k measured");
    let train_sps = head.cpu_sps.unwrap_or(head.wall_sps);
    json.insert("train_samples_per_s".into(), train_sps.into());
    json.insert("train_samples_per_s_wall".into(), head.wall_sps.into());
    json.insert("train_gflops".into(), (train_sps * flops * 1e-9).into());
    json.insert("train_fraction_of_sgemm_peak".into(), (train_sps * flops * 1e-9 / sgemm).into());

    let inf = bench_inference(repeats);
    println!("inference, one state (Policy::act): {inf:.2} µs");
    json.insert("inference_us".into(), inf.into());

    match pytorch(quick) {
        Ok(v) => {
            let pt = v.get("train_samples_per_s").and_then(|x| x.as_f64());
            println!("pytorch: {v}");
            // The ratio, paired: native and PyTorch alternate on the same
            // figure (tanh, n = 12,000, 20 epochs, once each), so that both
            // sides of each ratio are measured seconds apart; the machine's
            // speed drifted by 1.5-2x within minutes on a shared host.
            let mut pairs = Vec::new();
            for _ in 0..if quick { 3 } else { 7 } {
                let r = bench_train(Activation::Tanh, 12_000, 20, 1);
                let native = r.cpu_sps.unwrap_or(r.wall_sps);
                match pytorch_script(&["--pair"]).map(|v| v["train_samples_per_s"].as_f64()) {
                    Ok(Some(torch)) => pairs.push([native, torch]),
                    Ok(None) => {
                        println!("pytorch --pair: no train_samples_per_s; pairs stopped");
                        break;
                    }
                    Err(why) => {
                        println!("pytorch --pair: {why}; pairs stopped");
                        break;
                    }
                }
            }
            let paired = median(pairs.iter().map(|[n, t]| n / t).collect());
            println!(
                "tawdi / pytorch training, paired: {paired:.2}x (median of {} alternations, tanh n = 12,000; pairs {})",
                pairs.len(),
                pairs.iter().map(|[n, t]| format!("{:.3}/{:.3}", n * 1e-6, t * 1e-6)).collect::<Vec<_>>().join(" ")
            );
            if let Some(pt) = pt {
                println!("tawdi / pytorch training, headline figures: {:.2}x (measured minutes apart)", train_sps / pt);
            }
            json.insert("pytorch_pairs".into(), serde_json::json!(pairs));
            json.insert("native_over_pytorch_paired".into(), (!pairs.is_empty()).then_some(paired).into());
            json.insert("pytorch_samples_per_s".into(), pt.into());
            json.insert("pytorch".into(), v);
        }
        Err(why) => {
            println!("pytorch: skipped: {why}");
            json.insert("pytorch_samples_per_s".into(), serde_json::Value::Null);
        }
    }

    if !only_train {
        let mut sc = tawdi::TaskKind::Excavation.scenario();
        let (sps, dt) = bench_task(&mut sc, if quick { 2 } else { 5 });
        println!("excavation: {sps:.0} control steps/s, real-time factor {:.1}x (dt = {dt} s)", sps * dt);
        json.insert("excavation_steps_per_s".into(), sps.into());
        json.insert("excavation_real_time_factor".into(), (sps * dt).into());
        let mut sc = tawdi::TaskKind::Reaching.scenario();
        let (sps, dt) = bench_task(&mut sc, if quick { 5 } else { 21 });
        println!("reaching: {sps:.0} control steps/s, real-time factor {:.0}x (dt = {dt} s)", sps * dt);
        json.insert("reaching_steps_per_s".into(), sps.into());
        if !quick {
            let mut sc = tawdi::TaskKind::Excavation.scenario();
            let cfg = MethodConfig::for_task(&sc.defaults);
            let (rec, wall, cpu) = timed(|| run(&mut sc, Method::TawDi, &cfg, 0));
            println!(
                "one TAW-DI excavation run (K = {}, E = {}, {} tests/iteration, {} epochs, batch {}): {wall:.1} s wall, {} on-CPU; {} iterations",
                cfg.iterations,
                cfg.episodes_per_iteration,
                cfg.tests_per_iteration,
                cfg.policy.epochs,
                cfg.policy.batch_size,
                cpu.map_or("n/a".into(), |c| format!("{c:.1} s")),
                rec.iterations.len()
            );
            json.insert("tawdi_excavation_run_s".into(), cpu.unwrap_or(wall).into());
            json.insert("tawdi_excavation_run_wall_s".into(), wall.into());
            let mut phases_json = serde_json::Map::new();
            for kind in [tawdi::TaskKind::Excavation, tawdi::TaskKind::Reaching] {
                let (p, same) = phase_breakdown(kind);
                println!("{}", p.report(kind.name()));
                assert!(same, "the phase-timed loop must give alg1::run's results");
                phases_json.insert(kind.name().into(), p.to_json());
            }
            json.insert("phases".into(), phases_json.into());
        }
    }
    // Measured by `cargo xtask bench` (bench/wasm-train under Node) and passed in.
    let wasm = std::env::var("TAWDI_WASM_TRAIN_SPS").ok().and_then(|v| v.parse::<f64>().ok());
    match wasm {
        Some(w) => println!(
            "wasm (simd128, Node) training: {:.3} M samples/s on-CPU = {:.2}x native{}",
            w * 1e-6,
            w / train_sps,
            json.get("pytorch_samples_per_s")
                .and_then(|p| p.as_f64())
                .map_or(String::new(), |p| format!(", {:.2}x PyTorch", w / p))
        ),
        None => println!("wasm training: not measured here (cargo xtask bench measures it under Node)"),
    }
    json.insert("wasm_train_samples_per_s".into(), wasm.into());
    if let Ok(path) = std::env::var("TAWDI_BENCH_MD") {
        std::fs::write(&path, bench_markdown(&json)).unwrap_or_else(|e| panic!("writing {path}: {e}"));
        println!("wrote {path}");
    }
    if let Ok(path) = std::env::var("TAWDI_BENCH_JSON") {
        let text = serde_json::to_string_pretty(&serde_json::Value::Object(json)).expect("JSON") + "\n";
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("writing {path}: {e}"));
        println!("wrote {path}");
    }
}

/// `docs/bench.md`: the figures of one bench run as tables, generated from
/// the same map that becomes `bench.json` (never edited by hand).
fn bench_markdown(json: &serde_json::Map<String, serde_json::Value>) -> String {
    let num = |key: &str| json.get(key).and_then(|v| v.as_f64());
    let msps = |v: Option<f64>| v.map_or("not measured".to_string(), |v| format!("{:.3} M samples/s", v * 1e-6));
    let mut md = String::new();
    md.push_str("# Bench figures (generated)\n\n");
    md.push_str("Made by `cargo xtask bench` (core/benches/train.rs), which also writes `bench.json`; ");
    md.push_str("regenerate, do not edit. How each figure is measured: [performance.md](performance.md).\n\n");
    let date = std::env::var("TAWDI_BENCH_DATE").unwrap_or_else(|_| "unknown date".into());
    let load = num("load_average").map_or("unknown".into(), |l| format!("{l:.2}"));
    md.push_str(&format!("Run of {date}; machine load average (1 min) at the start: {load}. "));
    md.push_str("Training figures are on-CPU time of one thread, medians of the repeats.\n\n");
    md.push_str("## Training, side by side\n\n| figure | value |\n|---|---|\n");
    let train = num("train_samples_per_s");
    let pt = num("pytorch_samples_per_s");
    let wasm = num("wasm_train_samples_per_s");
    let kernel = json.get("kernel").and_then(|v| v.as_str()).unwrap_or("?");
    md.push_str(&format!(
        "| native training, tanh, n = 12,000 (kernel chosen at run time: {kernel}) | {} |\n",
        msps(train)
    ));
    md.push_str(&format!("| PyTorch, one CPU thread, same network and data | {} |\n", msps(pt)));
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:.2}×", a / b),
        _ => "not measured".into(),
    };
    md.push_str(&format!(
        "| native / PyTorch, the two figures above (measured minutes apart) | {} |\n",
        ratio(train, pt)
    ));
    let pairs = json.get("pytorch_pairs").and_then(|v| v.as_array()).map_or(0, |v| v.len());
    md.push_str(&format!(
        "| **native / PyTorch, paired** (median over {pairs} alternations of the two on the same figure) | **{}** |\n",
        num("native_over_pytorch_paired").map_or("not measured".into(), |r| format!("{r:.2}×"))
    ));
    md.push_str(&format!(
        "| wasm32 + simd128 under Node | {} ({} native, {} PyTorch) |\n",
        msps(wasm),
        ratio(wasm, train),
        ratio(wasm, pt)
    ));
    if let (Some(g), Some(f), Some(peak)) =
        (num("train_gflops"), num("train_fraction_of_sgemm_peak"), num("sgemm_peak_gflops"))
    {
        md.push_str(&format!(
            "| train GFLOP/s | {g:.1} = {:.1} % of one core's sgemm peak ({peak:.0} GFLOP/s) |\n",
            100.0 * f
        ));
    }
    if let Some(i) = num("inference_us") {
        md.push_str(&format!("| inference, one state | {i:.2} µs |\n"));
    }
    for (key, label) in [
        ("train_tanh_12000", "tanh, n = 12,000"),
        ("train_tanh_120000", "tanh, n = 120,000"),
        ("train_relu_12000", "ReLU, n = 12,000"),
        ("train_relu_120000", "ReLU, n = 120,000"),
    ] {
        if let Some(v) = json.get(key).and_then(|v| v.get("cpu_samples_per_s")).and_then(|v| v.as_f64()) {
            md.push_str(&format!("| native training, {label} | {} |\n", msps(Some(v))));
        }
    }
    if let Some(variants) = json.get("kernel_variants").and_then(|v| v.as_object()) {
        md.push_str("\n## Kernel variants (same bits: equal checksums)\n\n| variant | on-CPU | policy checksum |\n|---|---|---|\n");
        for (name, v) in variants {
            let sps = v.get("cpu_samples_per_s").and_then(|x| x.as_f64());
            let sum = v.get("policy_fnv1a").and_then(|x| x.as_str()).unwrap_or("?");
            md.push_str(&format!("| {name} | {} | `{sum}` |\n", msps(sps)));
        }
    }
    if let Some(products) = json.get("kernel_products").and_then(|v| v.as_object()) {
        let names: Vec<&String> = products.keys().collect();
        md.push_str(&format!(
            "\n## The products of one training step (GFLOP/s, wall, median of the repeats; batch {BATCH})\n\n| product (m×n×k) |"
        ));
        for n in &names {
            md.push_str(&format!(" {n} |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(names.len()));
        md.push('\n');
        let first = products.values().next().and_then(|v| v.as_object());
        for product in first.map(|m| m.keys().cloned().collect::<Vec<_>>()).unwrap_or_default() {
            md.push_str(&format!("| {product} |"));
            for n in &names {
                let g = products[*n].get(&product).and_then(|v| v.get("gflops")).and_then(|v| v.as_f64());
                md.push_str(&g.map_or(" – |".into(), |g| format!(" {g:.1} |")));
            }
            md.push('\n');
        }
    }
    md.push_str("\n## Simulation and the whole loop\n\n| figure | value |\n|---|---|\n");
    if let (Some(s), Some(r)) = (num("excavation_steps_per_s"), num("excavation_real_time_factor")) {
        md.push_str(&format!(
            "| excavation, optimal demonstration | {s:.0} control steps/s (wall), real-time factor {r:.0}× |\n"
        ));
    }
    if let Some(s) = num("reaching_steps_per_s") {
        md.push_str(&format!("| reaching | {s:.0} control steps/s (wall) |\n"));
    }
    if let Some(t) = num("tawdi_excavation_run_s") {
        md.push_str(&format!("| one TAW-DI excavation run (K = 10, E = 2, 10 tests) | {t:.1} s on-CPU |\n"));
    }
    if let Some(phases) = json.get("phases").and_then(|v| v.as_object()) {
        md.push_str("\n| task | whole run | simulation | demonstrator | inference | training | Σ̂ | rest |\n");
        md.push_str("|---|---|---|---|---|---|---|---|\n");
        for (task, p) in phases {
            let get = |k: &str| p.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            let total = get("total_s");
            let cell = |k: &str| format!("{:.2} s ({:.0} %)", get(k), 100.0 * get(k) / total.max(1e-12));
            md.push_str(&format!(
                "| {task} | {total:.2} s | {} | {} | {} | {} | {} | {} |\n",
                cell("simulation_s"),
                cell("demonstrator_s"),
                cell("inference_s"),
                cell("training_s"),
                cell("sigma_s"),
                cell("rest_s")
            ));
        }
    }
    md
}

// ---------------------------------------------------------------------------
// Where one whole run's time goes.
// ---------------------------------------------------------------------------

/// Wall time spent inside a task's `step` (the simulation).
struct TimedTask {
    inner: Box<dyn tawdi::task::Task>,
    step_s: f64,
}

impl tawdi::task::Task for TimedTask {
    fn info(&self) -> &tawdi::task::TaskInfo {
        self.inner.info()
    }
    fn reset(&mut self, seed: u64) {
        let t0 = Instant::now();
        self.inner.reset(seed);
        self.step_s += t0.elapsed().as_secs_f64();
    }
    fn observe(&self, obs: &mut [f32]) {
        self.inner.observe(obs)
    }
    fn step(&mut self, action: &[f32]) {
        let t0 = Instant::now();
        self.inner.step(action);
        self.step_s += t0.elapsed().as_secs_f64();
    }
    fn t(&self) -> usize {
        self.inner.t()
    }
    fn done(&self) -> bool {
        self.inner.done()
    }
    fn achievement(&self) -> f64 {
        self.inner.achievement()
    }
    fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        self.inner.episode_metrics()
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self.inner.as_any()
    }
}

/// Seconds per phase of one TAW-DI run (on-CPU where the machine reports
/// it; the split of a rollout phase into simulation and the rest by the
/// wall-clock share, which is what a per-step clock can measure cheaply).
#[derive(Default)]
struct Phases {
    /// `Task::reset` and `Task::step` in demonstrations and tests.
    simulation: f64,
    /// The demonstrator's `act`, the disturbance and the recording in demonstrations.
    demonstrator: f64,
    /// `Policy::act` and the recording in test rollouts.
    inference: f64,
    /// Weights, whitening and the epochs of Adam (`update_policy`).
    training: f64,
    /// `update_disturbance` (Σ̂).
    sigma: f64,
    /// Everything else (iteration bookkeeping).
    rest: f64,
    total: f64,
}

impl Phases {
    fn rows(&self) -> [(&'static str, f64); 6] {
        [
            ("simulation", self.simulation),
            ("demonstrator", self.demonstrator),
            ("inference", self.inference),
            ("training", self.training),
            ("sigma", self.sigma),
            ("rest", self.rest),
        ]
    }
    fn report(&self, task: &str) -> String {
        let parts: Vec<String> = self
            .rows()
            .iter()
            .map(|(n, v)| format!("{n} {v:.2} s ({:.0} %)", 100.0 * v / self.total.max(1e-12)))
            .collect();
        format!("phases of one TAW-DI {task} run ({:.1} s): {}", self.total, parts.join(", "))
    }
    fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (n, v) in self.rows() {
            m.insert(format!("{n}_s"), v.into());
        }
        m.insert("total_s".into(), self.total.into());
        m.into()
    }
}

/// One TAW-DI run of `kind` (the task's defaults) through the same
/// `Learner` calls and episode jobs as `alg1::run`, run serially, timed per
/// phase; also whether its final
/// test achievements equal `alg1::run`'s (they must: same code, same seeds).
fn phase_breakdown(kind: tawdi::TaskKind) -> (Phases, bool) {
    let mut sc = kind.scenario();
    let cfg = MethodConfig::for_task(&sc.defaults);
    let reference = run(&mut kind.scenario(), Method::TawDi, &cfg, 0);
    let inner = std::mem::replace(&mut sc.task, kind.scenario().task);
    let mut task = TimedTask { inner, step_s: 0.0 };
    let (obs_dim, action_dim) = (task.inner.info().obs_dim, task.inner.info().action_dim);
    let mut learner = tawdi::alg1::Learner::new(Method::TawDi, cfg.clone(), 0, obs_dim, action_dim);
    let mut p = Phases::default();
    let mut last_tests = Vec::new();
    // A rollout phase's on-CPU time, split by the share of wall time in `step`.
    let split = |cpu: Option<f64>, wall: f64, sim_wall: f64| {
        let c = cpu.unwrap_or(wall);
        let share = if wall > 0.0 { (sim_wall / wall).clamp(0.0, 1.0) } else { 0.0 };
        (c * share, c * (1.0 - share))
    };
    let ((), total_wall, total_cpu) = timed(|| {
        for _k in 0..cfg.iterations {
            for e in 0..cfg.episodes_per_iteration {
                let n = sc.demonstrators.len();
                task.step_s = 0.0;
                let job = learner.collection_job(e, n);
                let (tau, wall, cpu) = timed(|| job.run_with(&mut task, Some(sc.demonstrators[e % n].as_mut())));
                learner.add_trajectory(tau, e);
                let (sim, other) = split(cpu, wall, task.step_s);
                p.simulation += sim;
                p.demonstrator += other;
            }
            let ((), wall, cpu) = timed(|| learner.update_policy());
            p.training += cpu.unwrap_or(wall);
            let ((), wall, cpu) = timed(|| learner.update_disturbance());
            p.sigma += cpu.unwrap_or(wall);
            task.step_s = 0.0;
            let jobs = learner.test_jobs();
            let (tests, wall, cpu) = timed(|| jobs.iter().map(|j| j.run_with(&mut task, None)).collect::<Vec<_>>());
            learner.add_tests(&tests);
            let (sim, other) = split(cpu, wall, task.step_s);
            p.simulation += sim;
            p.inference += other;
            last_tests = tests;
            learner.end_iteration();
        }
    });
    p.total = total_cpu.unwrap_or(total_wall);
    p.rest = (p.total - p.simulation - p.demonstrator - p.inference - p.training - p.sigma).max(0.0);
    let finals = |t: &[tawdi::dataset::Trajectory]| t.iter().map(|x| x.achievement().to_bits()).collect::<Vec<_>>();
    (p, finals(&last_tests) == finals(&reference.last_tests))
}
