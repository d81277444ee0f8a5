//! Project automation, run as `cargo xtask <command>` (alias in `.cargo/config.toml`).
//!
//! - `cargo xtask demo`: the main job: build the browser teaching demo and serve it on
//!   127.0.0.1 (installs trunk and the wasm target if missing).
//! - `cargo xtask test`: every test, as CI runs it: formatting, the layering check, the
//!   core's wasm32 build, the native tests of the whole workspace, then the browser tests in
//!   headless Chromium (installs the wasm target, wasm-bindgen-cli, trunk and Chromium if
//!   missing).
//! - `cargo xtask bench [quick]`: the performance benchmarks; writes `bench.json`.
//! - `cargo xtask fuzz [seconds]`: the mutation fuzzer (`fuzz/`, release build) over every
//!   parser of outside data for `seconds` (default 600) in total; findings go to
//!   `target/fuzz-findings/`. `test` runs a 30 s pass in the test profile.
//! - `cargo xtask lint`: clippy with warnings denied (not part of `test`: it would compile
//!   the whole tree a second time).

mod bench;
mod web;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("demo") => web::demo(),
        Some("test") => test(),
        Some("lint") => lint(),
        Some("bench") => bench::bench(),
        Some("fuzz") => fuzz(args.get(1).map(String::as_str).unwrap_or("600"), true),
        _ => {
            eprintln!("usage: cargo xtask <demo|test|lint|bench [quick]|fuzz [seconds]>");
            bail!("unknown or missing command");
        }
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

fn step(what: &str) {
    println!("[xtask] {what}");
}

fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let t0 = Instant::now();
    let status = cmd.status().with_context(|| format!("starting {what}"))?;
    if !status.success() {
        bail!("{what} failed ({status})");
    }
    step(&format!("{what}: ok ({:.0} s)", t0.elapsed().as_secs_f64()));
    Ok(())
}

fn test() -> Result<()> {
    let started = Instant::now();
    step("cargo fmt --check");
    run(cargo().args(["fmt", "--all", "--check"]), "formatting")?;

    step("layering: the core must not pull in UI or browser crates");
    check_layers()?;

    step("the core builds for wasm32-unknown-unknown");
    ensure_wasm_target()?;
    run(cargo().args(["build", "-p", "tawdi", "--target", "wasm32-unknown-unknown"]), "core wasm32 build")?;

    step("native tests of the whole workspace");
    run(cargo().args(["test", "--workspace"]), "native tests")?;

    step("fuzz: every parser of outside data, 30 s");
    fuzz("30", false)?;

    web::test()?;
    println!("[xtask] all tests passed in {:.0} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// The fuzzer for `seconds` (a number of seconds; checked by the fuzzer).
fn fuzz(seconds: &str, release: bool) -> Result<()> {
    let mut cmd = cargo();
    cmd.args(["run", "-q", "-p", "tawdi-fuzz"]);
    if release {
        cmd.arg("--release");
    }
    let findings = root().join("target").join("fuzz-findings");
    cmd.arg("--").args(["--seconds", seconds, "--findings"]).arg(&findings);
    run(&mut cmd, "fuzzing (findings in target/fuzz-findings)")
}

fn ensure_wasm_target() -> Result<()> {
    let out = Command::new("rustup").args(["target", "list", "--installed"]).current_dir(root()).output();
    let has =
        out.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).lines().any(|l| l.trim() == "wasm32-unknown-unknown"));
    if has {
        return Ok(());
    }
    run(
        Command::new("rustup").args(["target", "add", "wasm32-unknown-unknown"]).current_dir(root()),
        "rustup target add wasm32",
    )
}

/// Crates each crate must never depend on (see ARCHITECTURE.md).
const FORBIDDEN: &[(&str, &[&str])] = &[
    (
        "tawdi",
        &[
            "egui",
            "eframe",
            "winit",
            "web-sys",
            "js-sys",
            "wasm-bindgen",
            "tokio",
            "getrandom",
            "tawdi-app",
            "tawdi-bridge",
            "tawdi-research",
            "tawdi-cli",
        ],
    ),
    // The research library is pure like the core (it builds for wasm32 so the
    // app can use its findings and plots): no UI, no I/O crates, no CLI.
    (
        "tawdi-research",
        &[
            "egui",
            "eframe",
            "winit",
            "web-sys",
            "js-sys",
            "wasm-bindgen",
            "tokio",
            "getrandom",
            "clap",
            "anyhow",
            "toml",
            "signal-hook",
            "gilrs",
            "tawdi-app",
            "tawdi-bridge",
            "tawdi-cli",
        ],
    ),
    // The robot bridge is a library: no command line, no research reports.
    ("tawdi-bridge", &["egui", "eframe", "winit", "web-sys", "clap", "tawdi-app", "tawdi-research", "tawdi-cli"]),
    ("tawdi-app", &["tawdi-bridge", "tawdi-cli"]),
    ("tawdi-cli", &["egui", "eframe", "winit", "web-sys", "tawdi-app"]),
    ("tawdi-fuzz", &["egui", "eframe", "winit", "web-sys", "tawdi-app"]),
];

fn check_layers() -> Result<()> {
    for (krate, banned) in FORBIDDEN {
        let out = cargo()
            .args(["tree", "-p", krate, "-e", "normal", "--prefix", "none", "--target", "all"])
            .output()
            .context("running cargo tree")?;
        if !out.status.success() {
            bail!("cargo tree -p {krate} failed: {}", String::from_utf8_lossy(&out.stderr));
        }
        let tree = String::from_utf8_lossy(&out.stdout);
        let found: Vec<&str> =
            banned.iter().copied().filter(|b| tree.lines().any(|l| l.split_whitespace().next() == Some(*b))).collect();
        if !found.is_empty() {
            bail!("layering violation: {krate} depends on {}", found.join(", "));
        }
        step(&format!("  {krate}: no {}", banned.join(", ")));
    }
    Ok(())
}

fn lint() -> Result<()> {
    run(cargo().args(["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]), "clippy (native)")?;
    run(
        cargo().args(["clippy", "-p", "tawdi", "--target", "wasm32-unknown-unknown", "--", "-D", "warnings"]),
        "clippy (core, wasm32)",
    )
}
