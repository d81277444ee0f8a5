//! Project automation, run as `cargo xtask <command>` (alias in `.cargo/config.toml`).
//!
//! - `cargo xtask demo`: the main job: build the browser teaching demo and serve it on
//!   127.0.0.1 (installs binaryen's wasm-opt from npm and the wasm target if missing;
//!   wasm-bindgen is linked into xtask, trunk is not needed). `cargo xtask demo --dist DIR`
//!   writes the bundle to DIR for a static host instead of serving it.
//! - `cargo xtask test`: every test, as CI runs it: formatting, the layering check
//!   (ARCHITECTURE.md's dependency rules), clippy with warnings denied (as `lint`), the docs
//!   with every rustdoc warning denied (broken and private intra-doc links among them), the core's wasm32 build, the native tests of the
//!   whole workspace (30 s of fuzzing among them), then the browser tests in headless Chromium (installs
//!   the wasm target, libudev-dev, trunk (to check that Trunk.toml still builds the bundle)
//!   and Chromium if missing; the wasm-bindgen test runner is xtask's own).
//!   Between the two, the Python package's wheel and pytest suite (in a virtual environment
//!   under the target directory; `cargo xtask python` alone).
//! - `cargo xtask layers`, `cargo xtask doc`: the layering check, the docs check, alone.
//! - `cargo xtask bench [quick]`: the performance benchmarks; writes `bench.json` and
//!   `docs/bench.md`. `cargo xtask bench browser`: one whole excavation run in headless
//!   Chromium beside the same run natively (the page test `whole_excavation_run_wall_time_and_fps`).
//! - `cargo xtask fuzz [seconds]`: the mutation fuzzer (`fuzz/`, release build) over every
//!   parser of outside data for `seconds` (default 600) in total; findings go to
//!   `target/fuzz-findings/`. `test` runs a 30 s pass as one of the native tests
//!   (`fuzz/tests/every_parser_for_thirty_seconds.rs`).
//! - `cargo xtask test-cluster`: the Slurm sweep for real (not part of `test`: it installs
//!   and starts daemons): a single-node cluster on 127.0.0.1, a small grid as an array job
//!   of three shards and a dependent merge job, compared byte for byte with an unsharded
//!   run (`examples/slurm/test-sweep.sh`; needs root).
//! - `cargo xtask lint`: clippy with warnings denied, alone: the whole workspace natively
//!   (with the core's purity lint, `core/clippy.toml`), the core on wasm32, and every
//!   feature on (the bridge's `gamepad`; installs libudev-dev if missing and root).

mod bench;
mod web;

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

fn main() -> Result<()> {
    // Called as `wasm-bindgen` or `wasm-bindgen-test-runner` (the copies of
    // this binary `cargo xtask` puts on PATH for trunk and cargo's wasm32
    // runner): the CLI of Cargo.lock's wasm-bindgen, linked in.
    if let Some(tool) = web::called_as_wasm_bindgen_tool() {
        return tool;
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("demo") => web::demo(&args[1..]),
        Some("test") => test(),
        Some("lint") => lint(),
        Some("layers") => check_layers().and_then(|()| check_feature_alignment()),
        Some("doc") => doc(),
        Some("python") => python_tests(),
        Some("bench") if args.get(1).map(String::as_str) == Some("browser") => web::browser_bench(),
        Some("bench") => bench::bench(),
        Some("fuzz") => fuzz(args.get(1).map(String::as_str).unwrap_or("600")),
        Some("test-cluster") => test_cluster(),
        _ => {
            eprintln!(
                "usage: cargo xtask <demo [--dist DIR]|test|test-cluster|lint|layers|doc|python|bench [quick|browser]|fuzz [seconds]>"
            );
            bail!("unknown or missing command");
        }
    }
}

/// `cargo xtask test-cluster`: build `tawdi` (the test profile) and run
/// `examples/slurm/test-sweep.sh` with it.
fn test_cluster() -> Result<()> {
    let t0 = Instant::now();
    run(cargo().args(["build", "-p", "tawdi-cli", "--bin", "tawdi"]), "build tawdi")?;
    let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root().join("target"));
    let work = target.join("slurm-test");
    let _ = std::fs::remove_dir_all(&work);
    run(
        Command::new("bash")
            .arg(root().join("examples/slurm/test-sweep.sh"))
            .arg(&work)
            .env("TAWDI", target.join("debug/tawdi")),
        "the Slurm sweep (examples/slurm/test-sweep.sh)",
    )?;
    step(&format!("test-cluster: ok ({:.0} s)", t0.elapsed().as_secs_f64()));
    Ok(())
}

/// xtask's manifest: a workspace of its own (xtask/Cargo.toml says why),
/// so every cargo command that covers it says so.
const XTASK: &str = "xtask/Cargo.toml";

/// The workspace this xtask was started in. Read at run time (`cargo run`
/// sets `CARGO_MANIFEST_DIR`), not baked in with `env!`: cargo reuses a
/// built xtask from a target directory shared between checkouts (CI's cache
/// outside the clone), and a compile-time path then names the checkout that
/// built it, not this one.
fn root() -> PathBuf {
    let manifest = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    manifest.parent().expect("xtask lives in the workspace").to_path_buf()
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
    run(cargo().args(["fmt", "--manifest-path", XTASK, "--check"]), "formatting (xtask)")?;

    step("layering: every crate's direct dependencies as ARCHITECTURE.md lists them, and none it must never have");
    check_layers()?;
    step("feature alignment: the toy task's and the wheel's builds reuse the test build's dependencies of the core");
    check_feature_alignment()?;

    // What the browser tests need is installed while the native checks run
    // (a cold machine only; web::start_tool_installs).
    let installs = web::start_tool_installs()?;

    // Before the tests: a check is faster than a test build, so a lint or a
    // broken doc link fails within minutes. Clippy's and rustdoc's check
    // builds of the dependencies are shared, so the docs cost little more.
    lint()?;
    doc()?;

    // The wasm32 build of the browser tests (the core, the protocol and the
    // wasm-bindgen tests), as early as a check so that a wasm32-only error
    // fails fast; the browser tests later run these binaries. Built with the
    // browser tests' own package selection: `-p tawdi` alone resolved its
    // dependencies' features differently, and the wasm-bindgen tests built
    // rapier and the core for wasm32 a second time (docs/ci.md).
    step("the core and the browser tests build for wasm32-unknown-unknown");
    ensure_wasm_target()?;
    run(
        cargo().args(["test", "--no-run", "-p", "tawdi-tests", "--target", "wasm32-unknown-unknown"]),
        "wasm32 build of the core and the browser tests",
    )?;

    // Includes 30 s of fuzzing every parser of outside data
    // (fuzz/tests/every_parser_for_thirty_seconds.rs).
    step("native tests of the whole workspace (with 30 s of fuzzing every parser of outside data)");
    run(cargo().args(["test", "--workspace"]), "native tests")?;
    run(cargo().args(["test", "--manifest-path", XTASK]), "xtask's tests")?;

    // ARCHITECTURE.md's promise that a task is its core module and one
    // registry entry, kept: the core's toy task (its `toy-task` feature, in
    // a build of its own so that no other test sees it) through `tawdi
    // reproduce` and the reports (cli/tests/third_task.rs), and through the
    // app's settings and views (the app's tests over every registered task).
    step("a third task: the core's toy task through reproduce, the reports and the app");
    run(
        cargo().arg("test").args(TOY_SELECTION).args([
            "--test",
            "third_task",
            "--lib",
            "--",
            "the_toy_task",
            "every_task",
            "every_registered_task",
        ]),
        "the toy third task",
    )?;

    python_tests()?;

    web::test(installs)?;
    println!("[xtask] all tests passed in {:.0} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// The Python package's pins: what the virtual environment of the pytest
/// step installs (`python/pyproject.toml` builds with maturin 1.16).
const PYTHON_PINS: &[&str] = &["maturin==1.16.0", "gymnasium==1.4.0", "numpy==2.4.6", "pytest==9.2.0"];

/// The pytest suite of `python/` (the `tawdi` package: Gymnasium
/// environments, `tawdi.run`, the formats). In a virtual environment under
/// the target directory (`<target>/python-venv`, made with `python3` if
/// missing; the pins installed only when `pip freeze` lacks one), the wheel
/// built by maturin with the dev profile and installed, then `pytest
/// python/tests`. After the workspace's test build the wheel compiles only
/// pyo3, numpy and the bindings: `tawdi-workspace-hack` makes maturin's `-p
/// tawdi-python` resolve the core's dependencies as the test build does
/// ([`check_feature_alignment`], docs/ci.md). The suite runs
/// the test build's `task_resets` example and `tawdi` CLI
/// (`TAWDI_RUST_BIN_DIR`) for the values it compares with.
fn python_tests() -> Result<()> {
    step("the Python package: wheel (maturin) and its pytest suite in <target>/python-venv");
    let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root().join("target"));
    let venv = target.join("python-venv");
    let bin = venv.join("bin");
    if !bin.join("python").is_file() {
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        run(Command::new(&python).args(["-m", "venv"]).arg(&venv), "python3 -m venv")?;
    }
    let frozen = Command::new(bin.join("pip")).args(["freeze", "--all"]).output().context("running pip freeze")?;
    let frozen = String::from_utf8_lossy(&frozen.stdout).to_lowercase();
    let missing: Vec<&str> =
        PYTHON_PINS.iter().copied().filter(|p| !frozen.lines().any(|l| l.trim() == p.to_lowercase())).collect();
    if !missing.is_empty() {
        run(Command::new(bin.join("pip")).args(["install", "-q"]).args(&missing), "pip install (the pins)")?;
    }
    let wheels = target.join("python-wheels");
    let _ = std::fs::remove_dir_all(&wheels);
    run(
        Command::new(bin.join("maturin"))
            .args(["build", "--quiet", "--profile", "dev", "--manifest-path", "python/Cargo.toml", "--interpreter"])
            .arg(bin.join("python"))
            .arg("--out")
            .arg(&wheels)
            .current_dir(root()),
        "the wheel (maturin build)",
    )?;
    let wheel = std::fs::read_dir(&wheels)
        .context("reading the wheel folder")?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .context("maturin wrote no wheel")?;
    run(
        Command::new(bin.join("pip")).args(["install", "-q", "--force-reinstall", "--no-deps"]).arg(&wheel),
        "pip install the wheel",
    )?;
    // The Rust programs the suite compares with (the `tawdi` CLI, the
    // `task_resets` example) as `cargo test --workspace` builds them: fresh
    // after the native tests (a no-op then), built when `cargo xtask python`
    // runs alone. A `cargo run -p …` of them resolved the dependencies'
    // features for that package alone and compiled serde, rapier and the
    // core again (about 3 min of a cold run, docs/ci.md).
    run(cargo().args(["test", "--workspace", "--no-run"]), "the test build (the programs pytest runs)")?;
    // From the workspace root, so that `python/tawdi` (the sources without
    // the extension module) does not shadow the installed package.
    run(
        Command::new(bin.join("pytest"))
            .args(["-q", "-p", "no:cacheprovider", "python/tests"])
            .env("CARGO_TARGET_DIR", &target)
            .env("TAWDI_RUST_BIN_DIR", target.join("debug"))
            .current_dir(root()),
        "pytest python/tests",
    )
}

/// `cargo xtask fuzz`: the fuzzer's release build for `seconds` (a number of
/// seconds; checked by the fuzzer).
fn fuzz(seconds: &str) -> Result<()> {
    let mut cmd = cargo();
    cmd.args(["run", "-q", "--release", "-p", "tawdi-fuzz"]);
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

// ---------------------------------------------------------------------------
// The layering check: ARCHITECTURE.md's dependency rules, checked.
// ---------------------------------------------------------------------------

/// UI, windowing and browser crates.
const UI_AND_BROWSER: &[&str] = &["egui", "eframe", "winit", "web-sys", "js-sys", "wasm-bindgen"];

/// What the core must never depend on, even indirectly: no UI or browser
/// crate, no async runtime, no OS entropy, no other crate of this workspace.
const NOT_IN_CORE: &[&str] = &[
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
    "tawdi-static-server",
];

/// What the research library must never depend on: it is pure like the core
/// (it builds for wasm32 so the app can show the same findings and plots).
const NOT_IN_RESEARCH: &[&str] = &[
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
    "tawdi-static-server",
];

/// The robot library: no UI, no command line, no research reports.
const NOT_IN_BRIDGE: &[&str] =
    &["egui", "eframe", "winit", "web-sys", "clap", "tawdi-app", "tawdi-research", "tawdi-cli"];

/// The native scheduler: a library (no command line, no robot, no UI).
const NOT_IN_NATIVE_LIBRARY: &[&str] =
    &["egui", "eframe", "winit", "web-sys", "clap", "anyhow", "tawdi-app", "tawdi-bridge", "tawdi-cli"];

/// The native tools: no UI or browser crate and not the app.
const NOT_IN_NATIVE: &[&str] = &["egui", "eframe", "winit", "web-sys", "tawdi-app"];

/// The Python package: a library over the core and the protocol, like the
/// research library a user's program, so no UI, no command line, no robot.
const NOT_IN_PYTHON: &[&str] =
    &["egui", "eframe", "winit", "web-sys", "clap", "anyhow", "tawdi-app", "tawdi-bridge", "tawdi-cli"];

/// The features-only crate: no code, so nothing of this workspace (and no UI
/// crate: it is in the wheel's build).
const NOT_IN_WORKSPACE_HACK: &[&str] = &[
    "egui",
    "eframe",
    "winit",
    "web-sys",
    "tawdi",
    "tawdi-research",
    "tawdi-app",
    "tawdi-bridge",
    "tawdi-cli",
    "tawdi-static-server",
];

/// For which targets a crate's dependency tree is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Targets {
    /// Every target (`--target all`): crates that build for wasm32 too.
    All,
    /// The host only: native crates (an optional native dependency may have
    /// wasm32-only dependencies of its own, e.g. gilrs → web-sys).
    Host,
}

/// One crate of the workspace and its rules, as ARCHITECTURE.md states them.
#[derive(Debug)]
struct Layer {
    /// Its directory; ARCHITECTURE.md describes it in the paragraph that
    /// starts with ``**`<dir>/`…``, which must name every one of `deps`.
    dir: &'static str,
    /// Its package name.
    krate: &'static str,
    targets: Targets,
    /// Its direct normal and build dependencies, every feature on, exactly
    /// (a new dependency is added here and to ARCHITECTURE.md, or refused).
    deps: &'static [&'static str],
    /// Crates it must never depend on, directly or not (normal dependencies).
    never: &'static [&'static str],
    /// Its manifest when it is a workspace of its own (xtask), else `None`:
    /// a member of the project's workspace.
    own_workspace: Option<&'static str>,
}

/// Every crate of the workspace: adding a crate is adding its row (and its
/// paragraph in ARCHITECTURE.md).
#[rustfmt::skip]
const LAYERS: &[Layer] = &[
    Layer { dir: "core", krate: "tawdi", targets: Targets::All, deps: &["glam", "libm", "rand", "rand_pcg", "rapier2d", "serde", "serde_json", "thiserror"], never: NOT_IN_CORE, own_workspace: None },
    Layer { dir: "research", krate: "tawdi-research", targets: Targets::All, deps: &["tawdi", "serde", "serde_json", "thiserror"], never: NOT_IN_RESEARCH, own_workspace: None },
    Layer { dir: "app", krate: "tawdi-app", targets: Targets::All, deps: &["tawdi", "tawdi-research", "eframe", "egui_plot", "serde", "serde_json", "web-time", "log", "thiserror", "wasm-bindgen", "wasm-bindgen-futures", "js-sys", "gloo-file", "gloo-events", "web-sys"], never: &["tawdi-bridge", "tawdi-cli", "tawdi-static-server"], own_workspace: None },
    Layer { dir: "native-bridge", krate: "tawdi-bridge", targets: Targets::Host, deps: &["tawdi", "thiserror", "serde", "serde_json", "toml", "rand", "hmac", "sha2", "signal-hook", "mcap", "gilrs"], never: NOT_IN_BRIDGE, own_workspace: None },
    Layer { dir: "threads", krate: "tawdi-threads", targets: Targets::Host, deps: &["tawdi", "tawdi-research", "rayon", "thiserror"], never: NOT_IN_NATIVE_LIBRARY, own_workspace: None },
    Layer { dir: "cli", krate: "tawdi-cli", targets: Targets::Host, deps: &["tawdi", "tawdi-research", "tawdi-bridge", "tawdi-threads", "anyhow", "serde_json", "toml", "clap", "indicatif"], never: NOT_IN_NATIVE, own_workspace: None },
    Layer { dir: "tests", krate: "tawdi-tests", targets: Targets::All, deps: &["tawdi", "tawdi-research", "serde_json", "tawdi-static-server"], never: &["tawdi-app", "tawdi-bridge"], own_workspace: None },
    Layer { dir: "fuzz", krate: "tawdi-fuzz", targets: Targets::Host, deps: &["tawdi", "tawdi-bridge", "tawdi-research", "anyhow", "rand", "rand_pcg", "serde_json"], never: NOT_IN_NATIVE, own_workspace: None },
    Layer { dir: "python", krate: "tawdi-python", targets: Targets::Host, deps: &["tawdi", "tawdi-research", "serde_json", "thiserror", "pyo3", "numpy", "tawdi-workspace-hack"], never: NOT_IN_PYTHON, own_workspace: None },
    Layer { dir: "workspace-hack", krate: "tawdi-workspace-hack", targets: Targets::Host, deps: &["serde", "bitflags", "bytemuck", "either", "log", "smallvec", "matrixmultiply", "num-complex", "num-integer", "proc-macro2", "syn"], never: NOT_IN_WORKSPACE_HACK, own_workspace: None },
    Layer { dir: "static-server", krate: "tawdi-static-server", targets: Targets::Host, deps: &[], never: UI_AND_BROWSER, own_workspace: None },
    Layer { dir: "xtask", krate: "xtask", targets: Targets::Host, deps: &["anyhow", "tawdi-static-server", "wasm-bindgen-cli"], never: UI_AND_BROWSER, own_workspace: Some(XTASK) },
];

/// `cargo tree -p <krate> --all-features` with `args`, for the layer's targets.
fn tree(layer: &Layer, args: &[&str]) -> Result<String> {
    let mut cmd = cargo();
    cmd.args(["tree", "-p", layer.krate, "--all-features"]).args(args);
    if let Some(manifest) = layer.own_workspace {
        cmd.args(["--manifest-path", manifest]);
    }
    if layer.targets == Targets::All {
        cmd.args(["--target", "all"]);
    }
    let out = cmd.output().context("running cargo tree")?;
    if !out.status.success() {
        bail!("cargo tree -p {} failed: {}", layer.krate, String::from_utf8_lossy(&out.stderr));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The package names of `cargo tree --prefix none` lines (the first word of
/// each; section headers such as `[build-dependencies]` skipped).
fn package_names(tree: &str) -> Vec<&str> {
    tree.lines().filter_map(|l| l.split_whitespace().next()).filter(|w| !w.starts_with('[')).collect()
}

/// The paragraph of ARCHITECTURE.md about the crate in `dir`: the lines from
/// the one starting with ``**`<dir>/` `` up to the next blank line.
fn architecture_paragraph<'a>(doc: &'a str, dir: &str) -> Option<String> {
    let start = format!("**`{dir}/`");
    let mut lines = doc.lines().skip_while(|l| !l.starts_with(&start));
    let first: &'a str = lines.next()?;
    let mut text = first.to_string();
    for l in lines.take_while(|l| !l.trim().is_empty()) {
        text.push('\n');
        text.push_str(l);
    }
    Some(text)
}

/// What is wrong with one crate: `direct` are its direct dependencies,
/// `all` every crate in its tree, `paragraph` ARCHITECTURE.md's text on it.
fn layer_problems(layer: &Layer, direct: &[&str], all: &[&str], paragraph: Option<&str>) -> Vec<String> {
    let mut problems = Vec::new();
    let krate = layer.krate;
    for d in direct.iter().filter(|d| !layer.deps.contains(d)) {
        problems
            .push(format!("{krate} depends on {d}, which its row in xtask's LAYERS and ARCHITECTURE.md do not allow"));
    }
    for d in layer.deps.iter().filter(|d| !direct.contains(d)) {
        problems.push(format!("{krate} no longer depends on {d}: remove it from LAYERS and ARCHITECTURE.md"));
    }
    for b in layer.never.iter().filter(|b| all.contains(b)) {
        problems.push(format!("layering violation: {krate} depends on {b} (`cargo tree -p {krate} -i {b}`)"));
    }
    match paragraph {
        None => problems.push(format!("ARCHITECTURE.md has no paragraph starting with **`{}/`", layer.dir)),
        Some(p) => {
            let words: Vec<&str> = p.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-')).collect();
            for d in layer.deps.iter().filter(|d| !words.contains(d)) {
                problems.push(format!(
                    "ARCHITECTURE.md's paragraph on `{}/` does not name {krate}'s dependency {d}",
                    layer.dir
                ));
            }
        }
    }
    problems
}

fn check_layers() -> Result<()> {
    let t0 = Instant::now();
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).context("reading ARCHITECTURE.md")?;
    let members = cargo()
        .args(["tree", "--workspace", "--depth", "0", "--prefix", "none"])
        .output()
        .context("running cargo tree --workspace")?;
    if !members.status.success() {
        bail!("cargo tree --workspace failed: {}", String::from_utf8_lossy(&members.stderr));
    }
    let members = String::from_utf8_lossy(&members.stdout).into_owned();
    let mut problems = Vec::new();
    for m in package_names(&members) {
        if !LAYERS.iter().any(|l| l.krate == m && l.own_workspace.is_none()) {
            problems.push(format!("workspace crate {m} has no row in xtask's LAYERS (and ARCHITECTURE.md)"));
        }
    }
    for layer in LAYERS {
        let direct_tree = tree(layer, &["-e", "normal,build", "--depth", "1", "--prefix", "none"])?;
        let direct: Vec<&str> = package_names(&direct_tree).into_iter().skip(1).collect();
        let all_tree = tree(layer, &["-e", "normal", "--prefix", "none"])?;
        let all = package_names(&all_tree);
        let found = layer_problems(layer, &direct, &all, architecture_paragraph(&doc, layer.dir).as_deref());
        if found.is_empty() {
            let deps = if layer.deps.is_empty() { "std".to_string() } else { layer.deps.join(", ") };
            step(&format!("  {}: depends on {deps} only; never on {}", layer.krate, layer.never.join(", ")));
        }
        problems.extend(found);
    }
    if !problems.is_empty() {
        bail!("the layering check failed:\n  {}", problems.join("\n  "));
    }
    step(&format!("layering: ok ({:.0} s)", t0.elapsed().as_secs_f64()));
    Ok(())
}

// ---------------------------------------------------------------------------
// One build of the core for every native build of the test command.
// ---------------------------------------------------------------------------

/// The toy task's build (a package selection of its own, with the core's
/// `toy-task` feature). `tawdi-python` is in it for its feature alignment
/// (python/Cargo.toml): without it this selection resolved nalgebra's and
/// syn's features for the CLI and the app alone, and compiled rapier again.
const TOY_SELECTION: &[&str] = &[
    "-p",
    "tawdi-cli",
    "-p",
    "tawdi-app",
    "-p",
    "tawdi-python",
    "--features",
    "tawdi-cli/toy-task,tawdi-app/toy-task",
];

/// The wheel's build as maturin runs it (`-p tawdi-python` with the
/// `python` feature that pyproject.toml turns on; no dev-dependencies).
const WHEEL_SELECTION: &[&str] = &["-p", "tawdi-python", "--features", "tawdi-python/python"];

/// That the native builds after the workspace's test build (the toy task's,
/// the wheel's) resolve the same features for every registry crate the core
/// depends on, so cargo reuses the test build's serde, rapier and (for the
/// wheel) core instead of compiling them again: a cold run's 3 min each
/// (docs/ci.md). Read from `cargo tree`'s flat listing with features,
/// which resolves as the builds do, twice per build: every crate, and the
/// crates built for the target alone (a crate built for the host, by a
/// proc-macro or a build script, has a feature set of its own). Checked
/// against the builds' artifact hashes when written, and by removing a
/// feature on either side: it names the crate and the set (docs/ci.md).
fn check_feature_alignment() -> Result<()> {
    let t0 = Instant::now();
    let flat = |selection: &[&str], edges: &str| -> Result<String> {
        let out = cargo()
            .args(["tree", "--prefix", "none", "-f", "{p} [{f}]", "-e", edges])
            .args(selection)
            .output()
            .context("running cargo tree")?;
        if !out.status.success() {
            bail!("cargo tree {} failed: {}", selection.join(" "), String::from_utf8_lossy(&out.stderr));
        }
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    };
    let core = flat(&["-p", "tawdi"], "normal,build")?;
    let closure: Vec<&str> = feature_sets(&core).into_iter().map(|(p, _)| p).collect();
    // Two listings of each build: every crate (the host's proc-macros and
    // build scripts too), where each feature set must be one the test build
    // has, and the crates built for the target alone (`no-proc-macro`, no
    // build-dependencies), where it must be the test build's target set:
    // in the first listing alone, a target set equal to a host set of the
    // test build would pass (either without `use_std` did).
    let mut problems = Vec::new();
    for (side, host) in [("", true), (" (built for the target)", false)] {
        let edges = |dev: bool| {
            let mut e = vec!["normal"];
            if host {
                e.push("build");
            } else {
                e.push("no-proc-macro");
            }
            if dev {
                e.push("dev");
            }
            e.join(",")
        };
        let reference = flat(&["--workspace"], &edges(true))?;
        for (what, selection, dev) in
            [("the toy task's build", TOY_SELECTION, true), ("the wheel's build", WHEEL_SELECTION, false)]
        {
            for p in misaligned(&reference, &flat(selection, &edges(dev))?, &closure) {
                problems.push(format!("{what}{side}: {p}"));
            }
        }
    }
    if !problems.is_empty() {
        bail!(
            "a native build would compile the core's dependencies a second time; ask for the missing features in \
             workspace-hack/Cargo.toml:\n  {}",
            problems.join("\n  ")
        );
    }
    step(&format!("feature alignment: ok ({:.0} s)", t0.elapsed().as_secs_f64()));
    Ok(())
}

/// The registry crates of a flat `cargo tree -f "{p} [{f}]"` listing with
/// their feature sets, one entry per distinct (crate, features); workspace
/// crates (a path in parentheses) are left out: a selection may turn on
/// their features on purpose.
fn feature_sets(tree: &str) -> Vec<(&str, &str)> {
    let mut sets = Vec::new();
    for line in tree.lines() {
        let (Some(open), Some(close)) = (line.rfind('['), line.rfind(']')) else { continue };
        let mut words = line[..open].split_whitespace();
        let (Some(name), Some(version)) = (words.next(), words.next()) else { continue };
        if words.any(|w| w.starts_with('(') && w != "(proc-macro)" && w != "(*)") {
            continue;
        }
        let package = &line[..name.len() + 1 + version.len()];
        let set = (package, &line[open + 1..close]);
        if !sets.contains(&set) {
            sets.push(set);
        }
    }
    sets
}

/// What `other` resolves differently from `reference` for the crates in
/// `closure`: a feature set of a crate that the reference never builds.
fn misaligned(reference: &str, other: &str, closure: &[&str]) -> Vec<String> {
    let reference = feature_sets(reference);
    let mut found = Vec::new();
    for (package, features) in feature_sets(other) {
        if !closure.contains(&package) || reference.contains(&(package, features)) {
            continue;
        }
        let built: Vec<String> =
            reference.iter().filter(|(p, _)| *p == package).map(|(_, f)| format!("[{f}]")).collect();
        found.push(format!("{package} with [{features}]; the test build has {}", built.join(" and ")));
    }
    found
}

// ---------------------------------------------------------------------------
// Clippy and the docs.
// ---------------------------------------------------------------------------

/// `cargo xtask lint`, and the clippy half of `cargo xtask test`: warnings
/// denied, natively for every crate and target with every feature on (the
/// bridge's `gamepad`, which needs libudev), and for the core on wasm32.
///
/// One native pass with `--all-features` rather than a default pass and an
/// all-features pass: the second checked every crate that depends on the
/// bridge again (107 s of a cold run, docs/ci.md). The only code it no longer
/// lints is the `not(feature = "gamepad")` arm of the CLI's teleop source, a
/// one-line error the default-feature test build still compiles.
fn lint() -> Result<()> {
    step(
        "clippy, warnings denied: the whole workspace, every target, every feature (the bridge's gamepad teleop; the core's purity lint in core/clippy.toml)",
    );
    ensure_libudev()?;
    run(
        cargo().args(["clippy", "--workspace", "--all-targets", "--all-features", "--", "-D", "warnings"]),
        "clippy (native, every feature)",
    )?;
    run(cargo().args(["clippy", "--manifest-path", XTASK, "--all-targets", "--", "-D", "warnings"]), "clippy (xtask)")?;
    step("clippy, warnings denied: the core for wasm32-unknown-unknown");
    ensure_wasm_target()?;
    run(
        cargo().args(["clippy", "-p", "tawdi", "--target", "wasm32-unknown-unknown", "--", "-D", "warnings"]),
        "clippy (core, wasm32)",
    )
}

/// The API docs of every crate of the workspace, every rustdoc warning
/// denied: a broken intra-doc link, and a public item's link to a private
/// one (which renders as plain text in the published docs). Every feature
/// on, as clippy's pass: the same feature resolution, so rustdoc reuses
/// clippy's check build of the dependencies, and the gamepad teleop, the
/// Python bindings and the toy task are documented too.
fn doc() -> Result<()> {
    step("cargo doc --workspace --no-deps --all-features (and xtask), rustdoc warnings denied");
    run(
        cargo().args(["doc", "--workspace", "--no-deps", "--all-features"]).env("RUSTDOCFLAGS", "-D warnings"),
        "docs",
    )?;
    run(
        cargo()
            .args(["doc", "--manifest-path", XTASK, "--no-deps", "--document-private-items"])
            .env("RUSTDOCFLAGS", "-D warnings"),
        "docs (xtask)",
    )
}

/// libudev's development files, which gilrs (the bridge's `gamepad` feature)
/// links against on Linux: installed with apt-get if pkg-config does not
/// find them and we are root (as the browser tests install Chromium).
fn ensure_libudev() -> Result<()> {
    if !cfg!(target_os = "linux") {
        return Ok(());
    }
    let found = |name: &str| Command::new("pkg-config").args(["--exists", name]).status().is_ok_and(|s| s.success());
    if found("libudev") {
        step("libudev (for the gamepad feature): present");
        return Ok(());
    }
    let root_user = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root_user {
        bail!("the gamepad feature needs libudev's development files: apt-get install libudev-dev pkg-config");
    }
    step("installing libudev-dev and pkg-config (apt-get; the gamepad feature links libudev)");
    run(Command::new("apt-get").arg("update"), "apt-get update")?;
    run(
        Command::new("apt-get")
            .args(["install", "-y", "--no-install-recommends", "libudev-dev", "pkg-config"])
            .env("DEBIAN_FRONTEND", "noninteractive"),
        "apt-get install libudev-dev",
    )?;
    if !found("libudev") {
        bail!("libudev-dev is installed but pkg-config still does not find libudev");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const CORE: Layer = Layer {
        dir: "core",
        krate: "tawdi",
        targets: Targets::All,
        deps: &["libm", "serde"],
        never: NOT_IN_CORE,
        own_workspace: None,
    };

    const DOC: &str =
        "# A\n\n**`core/` — crate `tawdi`.** Depends on libm\nand serde.\n\n**`app/` — crate `tawdi-app`.** egui.\n";

    const REFERENCE: &str = "tawdi v0.1.0 (/w/core) []\nserde v1.0.230 [alloc,derive,rc,std]\n\
                             syn v2.0.1 [full]\nsyn v2.0.1 [full,visit] (*)\nsyn v2.0.1 [derive,full]\n";

    #[test]
    fn feature_sets_list_registry_crates_once_per_set() {
        assert_eq!(
            feature_sets(REFERENCE),
            [
                ("serde v1.0.230", "alloc,derive,rc,std"),
                ("syn v2.0.1", "full"),
                ("syn v2.0.1", "full,visit"),
                ("syn v2.0.1", "derive,full")
            ]
        );
        let proc_macro = "num-derive v0.5.1 (proc-macro) []\nx v1.0.0 (C:\\w\\x) [a]\nserde v1.0.230 [std] (*)\n";
        assert_eq!(feature_sets(proc_macro), [("num-derive v0.5.1", ""), ("serde v1.0.230", "std")]);
    }

    #[test]
    fn a_selection_with_the_reference_sets_is_aligned() {
        let other =
            "tawdi v0.1.0 (/w/core) [toy-task]\nserde v1.0.230 [alloc,derive,rc,std]\nsyn v2.0.1 [full,visit]\n";
        assert!(misaligned(REFERENCE, other, &["serde v1.0.230", "syn v2.0.1"]).is_empty());
    }

    #[test]
    fn a_feature_set_the_reference_never_builds_is_misaligned_in_the_closure_only() {
        let other = "serde v1.0.230 [derive,std]\nsyn v2.0.1 [full]\nlibc v0.2.1 [std]\n";
        let found = misaligned(REFERENCE, other, &["serde v1.0.230", "syn v2.0.1"]);
        assert_eq!(found, ["serde v1.0.230 with [derive,std]; the test build has [alloc,derive,rc,std]"]);
        assert!(misaligned(REFERENCE, other, &["syn v2.0.1"]).is_empty());
    }

    #[test]
    fn package_names_are_the_first_words_without_section_headers() {
        let tree = "tawdi v0.1.0 (/w/core)\nlibm v0.2.16\n[build-dependencies]\ncc v1.0 (*)\n";
        assert_eq!(package_names(tree), ["tawdi", "libm", "cc"]);
    }

    #[test]
    fn the_architecture_paragraph_ends_at_a_blank_line() {
        let p = architecture_paragraph(DOC, "core").unwrap();
        assert!(p.starts_with("**`core/`") && p.ends_with("and serde."), "{p}");
        assert!(architecture_paragraph(DOC, "app").unwrap().ends_with("egui."));
        assert_eq!(architecture_paragraph(DOC, "fuzz"), None);
    }

    #[test]
    fn a_crate_that_keeps_its_rules_has_no_problems() {
        let p = architecture_paragraph(DOC, "core");
        assert!(layer_problems(&CORE, &["libm", "serde"], &["tawdi", "libm", "serde"], p.as_deref()).is_empty());
    }

    #[test]
    fn an_unlisted_missing_or_forbidden_dependency_is_a_problem() {
        let p = architecture_paragraph(DOC, "core");
        let found = layer_problems(&CORE, &["libm", "tokio"], &["tawdi", "libm", "tokio"], p.as_deref());
        assert_eq!(found.len(), 3, "{found:?}");
        assert!(found[0].contains("depends on tokio, which"), "{found:?}");
        assert!(found[1].contains("no longer depends on serde"), "{found:?}");
        assert!(found[2].contains("layering violation: tawdi depends on tokio"), "{found:?}");
    }

    #[test]
    fn a_dependency_the_architecture_does_not_name_is_a_problem() {
        let doc = "**`core/` — crate `tawdi`.** Depends on libm and serde_json only.\n";
        let p = architecture_paragraph(doc, "core");
        let found = layer_problems(&CORE, &["libm", "serde"], &[], p.as_deref());
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].contains("does not name tawdi's dependency serde"), "{found:?}");
        let found = layer_problems(&CORE, &["libm", "serde"], &[], None);
        assert!(found[0].contains("no paragraph starting with **`core/`"), "{found:?}");
    }

    #[test]
    fn every_layer_has_a_distinct_crate_and_directory() {
        for (i, a) in LAYERS.iter().enumerate() {
            assert!(root().join(a.dir).join("Cargo.toml").is_file(), "{}", a.dir);
            for b in &LAYERS[i + 1..] {
                assert!(a.krate != b.krate && a.dir != b.dir, "{} / {}", a.krate, b.krate);
            }
        }
    }
}
