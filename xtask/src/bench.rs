//! `cargo xtask bench [quick]`: every performance figure, and `bench.json`.
//!
//! 1. Policy training in WebAssembly (simd128) under Node, when the wasm32
//!    target, `node` is there (wasm-bindgen is linked into xtask): `bench/wasm-train`
//!    (skipped with a message otherwise; `wasm_train_samples_per_s` is null).
//! 2. `cargo bench -p tawdi --bench train`: training and inference (native,
//!    portable build), the sgemm peak, PyTorch (`bench/pytorch_mlp.py`), the
//!    simulators and one TAW-DI excavation run. That bench writes
//!    `bench.json` at the workspace root (`TAWDI_BENCH_JSON`), with the wasm
//!    figure passed in `TAWDI_WASM_TRAIN_SPS`, and the same figures as tables
//!    in `docs/bench.md` (`TAWDI_BENCH_MD`, generated: committed, never edited).
//!
//! PyTorch comes from a virtual environment this command makes once under
//! the target directory (`<target>/bench-venv`, [`TORCH`] and [`NUMPY`]
//! pinned, from PyPI: the wheel brings its CUDA libraries, about 6 GB, though
//! the bench runs it on the CPU with one thread). `TAWDI_PYTHON` names another
//! interpreter instead. When the environment cannot be made (no network, no
//! `python3 -m venv`), the bench runs without PyTorch and says why.
//!
//! 3. `cargo bench -p tawdi-threads --bench threads`: one TAW-DI excavation
//!    run on one thread and on every core, side by side, with the phases
//!    and the extrapolation to more cores (`docs/threads-bench.md`,
//!    generated).
//!
//! `quick` passes fewer repeats, skips the TAW-DI run of step 2 and makes
//! step 3's run 2 iterations long.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result};

use crate::{cargo, root, run, step};

pub fn bench() -> Result<()> {
    let quick = std::env::args().any(|a| a == "quick");
    let wasm = match wasm_train(quick) {
        Ok(sps) => Some(sps),
        Err(e) => {
            step(&format!("wasm training: skipped ({e:#})"));
            None
        }
    };
    let python = match torch_python() {
        Ok(p) => Some(p),
        Err(e) => {
            step(&format!("PyTorch: not available, the bench runs without it ({e:#})"));
            None
        }
    };
    let json = root().join("bench.json");
    let mut cmd = cargo();
    if let Some(p) = &python {
        cmd.env("TAWDI_PYTHON", p);
    }
    cmd.args(["bench", "-p", "tawdi", "--bench", "train", "--"]);
    if quick {
        cmd.arg("quick");
    }
    cmd.env("TAWDI_BENCH_JSON", &json);
    // The generated tables of this run (docs/bench.md), dated.
    let md = root().join("docs").join("bench.md");
    cmd.env("TAWDI_BENCH_MD", &md);
    if let Ok(out) = Command::new("date").args(["-u", "+%Y-%m-%d %H:%M UTC"]).output() {
        cmd.env("TAWDI_BENCH_DATE", String::from_utf8_lossy(&out.stdout).trim());
    }
    if let Some(sps) = wasm {
        cmd.env("TAWDI_WASM_TRAIN_SPS", format!("{sps}"));
    }
    let date = cmd.get_envs().find(|(k, _)| *k == "TAWDI_BENCH_DATE").and_then(|(_, v)| v.map(ToOwned::to_owned));
    run(&mut cmd, "cargo bench -p tawdi --bench train")?;
    step(&format!("wrote {} and {}", json.display(), md.display()));

    // One run on one thread and on every core (tawdi-threads).
    let threads_md = root().join("docs").join("threads-bench.md");
    let mut cmd = cargo();
    cmd.args(["bench", "-p", "tawdi-threads", "--bench", "threads", "--"]);
    if quick {
        cmd.arg("quick");
    }
    cmd.env("TAWDI_THREADS_MD", &threads_md);
    if let Some(date) = date {
        cmd.env("TAWDI_BENCH_DATE", date);
    }
    run(&mut cmd, "cargo bench -p tawdi-threads --bench threads")?;
    step(&format!("wrote {}", threads_md.display()));
    Ok(())
}

/// Build `bench/wasm-train` for wasm32 (simd128, from `.cargo/config.toml`),
/// bind it for Node and time it; the on-CPU samples/s of tanh, n = 12,000.
fn wasm_train(quick: bool) -> Result<f64> {
    let manifest = root().join("bench/wasm-train/Cargo.toml");
    run(
        cargo().args(["build", "--release", "--target", "wasm32-unknown-unknown", "--manifest-path"]).arg(&manifest),
        "wasm32 build of bench/wasm-train",
    )?;
    let target =
        std::env::var("CARGO_TARGET_DIR").map(Into::into).unwrap_or_else(|_| root().join("bench/wasm-train/target"));
    let wasm = std::path::PathBuf::from(&target).join("wasm32-unknown-unknown/release/tawdi_wasm_train.wasm");
    let pkg = std::path::PathBuf::from(&target).join("wasm-train-pkg");
    let args = ["wasm-bindgen", "--target", "nodejs", "--out-dir"].map(std::ffi::OsString::from);
    wasm_bindgen_cli::wasm_bindgen::run_cli_with_args(args.into_iter().chain([pkg.clone().into(), wasm.into()]))
        .map_err(|e| anyhow::anyhow!("wasm-bindgen --target nodejs: {e}"))?;
    let size = std::fs::metadata(pkg.join("tawdi_wasm_train_bg.wasm")).map(|m| m.len()).unwrap_or(0);
    step(&format!("wasm module: {:.2} MB", size as f64 / 1e6));
    let mut node = Command::new("node");
    node.arg(root().join("bench/wasm-train/run.js")).arg(&pkg);
    if quick {
        node.arg("quick");
    }
    let out = node.output().context("running node")?;
    let text = String::from_utf8_lossy(&out.stdout);
    print!("{text}");
    if !out.status.success() {
        anyhow::bail!("node failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    text.lines()
        .find_map(|l| l.strip_prefix("wasm_train_samples_per_s="))
        .and_then(|v| v.trim().parse().ok())
        .context("no wasm_train_samples_per_s line from run.js")
}

/// The pinned PyTorch of the bench's environment.
pub const TORCH: &str = "torch==2.15.0";
/// The pinned numpy of the bench's environment.
pub const NUMPY: &str = "numpy==2.4.6";

/// An interpreter that imports torch and numpy: `TAWDI_PYTHON` if set, else
/// the bench's own virtual environment, made (once) if missing.
fn torch_python() -> Result<PathBuf> {
    if let Ok(p) = std::env::var("TAWDI_PYTHON") {
        return Ok(p.into());
    }
    let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root().join("target"));
    let venv = target.join("bench-venv");
    let python = venv.join("bin/python");
    let imports = |py: &PathBuf| {
        Command::new(py)
            .args(["-c", "import torch, numpy; print(torch.__version__, numpy.__version__)"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    if let Some(v) = imports(&python) {
        step(&format!("PyTorch: {} (torch, numpy {v})", venv.display()));
        return Ok(python);
    }
    step(&format!("PyTorch: making {} with {TORCH} and {NUMPY} (once; about 6 GB, several minutes)", venv.display()));
    if !python.exists() {
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv), "python3 -m venv")?;
    }
    run(
        Command::new(&python).args(["-m", "pip", "install", "--disable-pip-version-check", "--no-input", TORCH, NUMPY]),
        "pip install torch numpy",
    )?;
    match imports(&python) {
        Some(v) => {
            step(&format!("PyTorch: ready (torch, numpy {v})"));
            Ok(python)
        }
        None => anyhow::bail!("{} still cannot import torch and numpy", python.display()),
    }
}
