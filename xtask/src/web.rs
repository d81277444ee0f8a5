//! The web parts of the project automation.
//!
//! - [`demo`] (`cargo xtask demo`): install binaryen (wasm-opt, from npm) and
//!   the wasm target if missing, build the release bundle ([`build_bundle`]:
//!   cargo, then wasm-bindgen linked into this binary, then wasm-opt -O2:
//!   what `trunk build --release` does, without installing trunk or
//!   wasm-bindgen-cli), serve it on 127.0.0.1; `--dist DIR` writes it to DIR
//!   for a static host instead.
//! - [`test()`] (called by `cargo xtask test`): install what the browser tests
//!   need if missing, run the wasm-bindgen tests in headless Chromium (the
//!   test runner is this binary's), check that `trunk build --release` of
//!   Trunk.toml still makes the same bundle, and run the end-to-end page test.
//!
//! Everything runs from the workspace root; `CARGO_TARGET_DIR` is honoured.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

const TRUNK_VERSION: &str = "0.21.14";
const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const WASM_TARGET: &str = "wasm32-unknown-unknown";
/// binaryen from npm (its wasm-opt runs under node). Trunk.toml pins
/// `[tools] wasm_opt = "version_132"`, so trunk takes this one from PATH and
/// refuses another version (Debian's binaryen 108 breaks the module).
const BINARYEN_VERSION: &str = "132.0.0";

/// The page test that times one whole excavation run in the browser: a
/// benchmark (it prints, asserts no time), run by `cargo xtask bench browser`
/// and skipped by `cargo xtask test`, whose warm run must stay short.
const WHOLE_RUN_TEST: &str = "whole_excavation_run_wall_time_and_fps";

/// The steps of `cargo xtask demo`, for its progress lines.
const DEMO_STEPS: usize = 4;

/// `cargo xtask demo [--dist DIR]`: build the release bundle and serve it on
/// 127.0.0.1, or write it to DIR (a folder a static host can serve as it is).
pub fn demo(args: &[String]) -> Result<()> {
    let root = crate::root();
    let dist = match args {
        [] => root.join("dist"),
        [flag, dir] if flag == "--dist" => PathBuf::from(dir),
        _ => bail!("usage: cargo xtask demo [--dist DIR]"),
    };
    let started = Instant::now();
    let progress = |n: usize, what: &str| {
        step(&format!("demo step {n}/{DEMO_STEPS} ({:.0} s so far): {what}", started.elapsed().as_secs_f64()))
    };
    progress(1, "the wasm32 target");
    ensure_wasm_target()?;
    progress(2, "binaryen's wasm-opt (npm; seconds)");
    let binaryen = ensure_binaryen(&root)?;
    progress(3, "the release bundle (cargo's progress bar below; about 6 min cold, wasm-opt 1–2 min after it)");
    build_bundle(&root, &binaryen, &dist)?;
    bundle_size(&dist)?;
    if args.is_empty() {
        progress(4, "serving");
        return serve(&dist);
    }
    progress(4, &format!("written to {} (any static file host serves it: docs/browser.md)", dist.display()));
    Ok(())
}

/// The browser half of `cargo xtask test`, after the tool installs that
/// [`start_tool_installs`] began have finished.
pub fn test(installs: ToolInstalls) -> Result<()> {
    let root = crate::root();
    let started = Instant::now();
    // Waited for first: measured cold, the page test beside trunk's
    // background install took 106 s longer and the install 378 s longer
    // than the wait they saved (docs/ci.md).
    installs.finish()?;
    ensure_wasm_target()?;
    ensure_chromium()?;
    ensure_trunk()?;
    let binaryen = ensure_binaryen(&root)?;
    let wasm_bindgen = wasm_bindgen_tools(&root)?;

    // The browser's numbers are compared with native ones computed now.
    let native = target_dir(&root).join("tmp").join("parity-native.json");
    std::fs::create_dir_all(native.parent().expect("has a parent"))?;
    step(&format!("native fingerprints for the native/browser parity test -> {}", native.display()));
    run(
        cargo(&root).args(["test", "--workspace", "--test", "parity"]).env("TAWDI_BLESS_TO", &native),
        "native parity run",
    )?;

    // The wasm32 test binaries were built by `cargo xtask test`'s early
    // wasm32 step, with this same package selection.
    step("wasm-bindgen tests in headless Chromium (the core trains and runs every task in the browser)");
    let mut wasm_tests = cargo(&root);
    wasm_tests
        .args(["test", "-p", "tawdi-tests", "--target", WASM_TARGET])
        .env("TAWDI_PARITY_GOLDEN", &native)
        .env("CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER", wasm_bindgen.join(TEST_RUNNER))
        .env("CHROMEDRIVER", CHROMEDRIVER)
        .env("WASM_BINDGEN_TEST_TIMEOUT", "900");
    run(&mut wasm_tests, "wasm-bindgen tests")?;

    let dist = root.join("dist");
    build_bundle(&root, &binaryen, &dist)?;
    bundle_size(&dist)?;

    trunk_builds_the_same_bundle(&root, &binaryen, &wasm_bindgen, &dist)?;

    step("end-to-end page test in headless Chromium");
    run(&mut page_tests(&root, &[], &["--test-threads=1", "--skip", WHOLE_RUN_TEST]), "end-to-end page test")?;
    println!("[web] all browser tests passed in {:.0} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// `cargo xtask bench browser`: build the release bundle and time one whole
/// TAW-DI excavation run in headless Chromium on the page's Web Workers and
/// in the frame, beside the same run natively, with the test binary in the
/// release profile so that the native figure is the optimised core's; the
/// table goes to `docs/browser-bench.md` (generated; docs/performance.md,
/// Browser).
pub fn browser_bench() -> Result<()> {
    let root = crate::root();
    ensure_wasm_target()?;
    ensure_chromium()?;
    let binaryen = ensure_binaryen(&root)?;
    build_bundle(&root, &binaryen, &root.join("dist"))?;
    bundle_size(&root.join("dist"))?;
    step("one whole TAW-DI excavation run in headless Chromium on workers, in the frame, and natively");
    let md = root.join("docs").join("browser-bench.md");
    let mut bench = page_tests(&root, &["--release"], &["--exact", WHOLE_RUN_TEST]);
    bench.env("TAWDI_BROWSER_BENCH_MD", &md);
    if let Ok(out) = Command::new("date").args(["-u", "+%Y-%m-%d %H:%M UTC"]).output() {
        bench.env("TAWDI_BENCH_DATE", String::from_utf8_lossy(&out.stdout).trim());
    }
    run(&mut bench, "the browser whole-run bench")?;
    step(&format!("wrote {}", md.display()));
    Ok(())
}

/// `cargo test <cargo_args> --workspace --test e2e_page -- --ignored
/// --nocapture <test_args>` against the bundle in `dist/`, with the
/// browser and driver the page tests use. The whole workspace is selected
/// (only the one test target is built) so that the dependencies' features
/// are those of the native test build and its artifacts are reused: with
/// `-p tawdi-tests` the native parity run rebuilt syn, rapier, the core and
/// the crates above it (103 s of a cold run, docs/ci.md).
fn page_tests(root: &Path, cargo_args: &[&str], test_args: &[&str]) -> Command {
    let mut e2e = cargo(root);
    e2e.arg("test")
        .args(cargo_args)
        .args(["--workspace", "--test", "e2e_page", "--", "--ignored", "--nocapture"])
        .args(test_args)
        .env("TAWDI_DIST", root.join("dist"))
        .env("CHROMIUM", CHROMIUM)
        .env("CHROMEDRIVER", CHROMEDRIVER);
    e2e
}

// ---------------------------------------------------------------------------
// Installing what is missing.
// ---------------------------------------------------------------------------

fn step(what: &str) {
    println!("[web] {what}");
    let _ = std::io::stdout().flush();
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| root.join("target"))
}

/// Cargo's bin directory, where `cargo install` puts tools.
fn cargo_bin_dir() -> PathBuf {
    let home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cargo"));
    home.join("bin")
}

/// PATH with cargo's bin directory first, so freshly installed tools are found.
fn path_env() -> std::ffi::OsString {
    let mut paths = vec![cargo_bin_dir()];
    if let Some(p) = std::env::var_os("PATH") {
        paths.extend(std::env::split_paths(&p));
    }
    std::env::join_paths(paths).unwrap_or_default()
}

fn tool(name: &str) -> Command {
    let mut c = Command::new(name);
    c.env("PATH", path_env());
    c
}

fn cargo(root: &Path) -> Command {
    let mut c = tool(&std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root);
    c
}

fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let status = cmd.status().with_context(|| format!("starting {what}"))?;
    if !status.success() {
        bail!("{what} failed ({status})");
    }
    Ok(())
}

/// The first line a tool prints for `--version`, if it runs.
fn version_of(name: &str) -> Option<String> {
    let out = tool(name).arg("--version").output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).lines().next().unwrap_or("").trim().to_string())
}

fn ensure_wasm_target() -> Result<()> {
    let installed = tool("rustup").args(["target", "list", "--installed"]).output().ok();
    let has = installed.is_some_and(|o| String::from_utf8_lossy(&o.stdout).lines().any(|l| l.trim() == WASM_TARGET));
    if has {
        step(&format!("{WASM_TARGET} target: installed"));
        return Ok(());
    }
    step(&format!("installing the {WASM_TARGET} target"));
    run(tool("rustup").args(["target", "add", WASM_TARGET]), "rustup target add")
}

fn trunk_present() -> Option<String> {
    version_of("trunk").filter(|v| v.contains(TRUNK_VERSION))
}

/// `cargo install`, at the lowest CPU priority (`nice -n 19 cargo install`)
/// when `niced`.
fn cargo_install(niced: bool) -> Command {
    let mut c = if niced {
        let mut c = tool("nice");
        c.args(["-n", "19", "cargo"]);
        c
    } else {
        tool("cargo")
    };
    c.arg("install");
    c
}

/// `cargo install trunk`, for the trunk check only (the demo does not use
/// it). trunk's own release profile is fat LTO with one codegen unit at
/// opt-level 3, most of a cold install's time; the tool only drives cargo,
/// wasm-bindgen and wasm-opt and hashes a few files, so it is built
/// unoptimised, without LTO or debug info (its run in the check takes the
/// same seconds). And without its default features: no TLS (rustls with
/// aws-lc-sys, a C build) and no update check, since the check runs it
/// `--offline` with the tools on PATH, so it never downloads. 217 s on an
/// idle 2-core machine (441 s optimised, 14–20 min with the defaults;
/// docs/ci.md).
fn install_trunk(niced: bool) -> Command {
    let mut c = cargo_install(niced);
    c.args(["trunk", "--version", TRUNK_VERSION, "--locked", "--no-default-features"])
        .env("CARGO_PROFILE_RELEASE_LTO", "false")
        .env("CARGO_PROFILE_RELEASE_CODEGEN_UNITS", "16")
        .env("CARGO_PROFILE_RELEASE_OPT_LEVEL", "0")
        .env("CARGO_PROFILE_RELEASE_DEBUG", "false");
    c
}

fn ensure_trunk() -> Result<()> {
    if let Some(v) = trunk_present() {
        step(&format!("trunk: {v}"));
        return Ok(());
    }
    step(&format!("installing trunk {TRUNK_VERSION} (cargo install, a few minutes)"));
    run(&mut install_trunk(false), "cargo install trunk")
}

/// The wasm-bindgen version in Cargo.lock: the CLI must be the same.
pub fn locked_wasm_bindgen_version(lock: &str) -> Option<String> {
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line.trim() == "name = \"wasm-bindgen\"" {
            let v = lines.next()?.trim().strip_prefix("version = \"")?.strip_suffix('"')?;
            return Some(v.to_string());
        }
    }
    None
}

/// The names under which this binary is the wasm-bindgen CLI and its test
/// runner ([`called_as_wasm_bindgen_tool`]).
const WASM_BINDGEN: &str = "wasm-bindgen";
const TEST_RUNNER: &str = "wasm-bindgen-test-runner";

/// When this binary was started as `wasm-bindgen` or
/// `wasm-bindgen-test-runner` (its copies by [`wasm_bindgen_tools`]), that
/// tool's run: the CLI of the `wasm-bindgen-cli` crate of Cargo.lock's
/// version, linked in.
pub fn called_as_wasm_bindgen_tool() -> Option<Result<()>> {
    let argv0 = std::env::args_os().next()?;
    let name = Path::new(&argv0).file_stem()?.to_str()?.to_string();
    match name.as_str() {
        WASM_BINDGEN => Some(wasm_bindgen_cli::wasm_bindgen::run_cli_with_args(std::env::args_os())),
        TEST_RUNNER => Some(wasm_bindgen_cli::wasm_bindgen_test_runner::run_cli_with_args(std::env::args_os())),
        WASM_OPT => Some(remembering_wasm_opt()),
        _ => None,
    }
}

/// The name under which this binary is binaryen's wasm-opt with a memory
/// ([`remembering_wasm_opt`]), for trunk in the trunk check; and where that
/// copy finds the real one and the kept outputs.
const WASM_OPT: &str = "wasm-opt";
const REAL_WASM_OPT: &str = "TAWDI_REAL_WASM_OPT";
const WASM_OPT_CACHE: &str = "TAWDI_WASM_OPT_CACHE";

/// wasm-opt for trunk's build in [`trunk_builds_the_same_bundle`]: an
/// optimisation (`--output=OUT -O<n> IN`, what trunk passes) of a module
/// whose output is kept ([`wasm_opt`]) copies it, anything else (trunk's
/// `--version`, a module or level not seen) runs the real wasm-opt. The
/// check still compares what trunk hands wasm-opt: a different module or
/// level is a miss, optimised afresh, and the wasm compared differs.
fn remembering_wasm_opt() -> Result<()> {
    let real = PathBuf::from(std::env::var_os(REAL_WASM_OPT).with_context(|| format!("{REAL_WASM_OPT} is not set"))?);
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let texts: Option<Vec<&str>> = args.iter().map(|a| a.to_str()).collect();
    let cache = std::env::var_os(WASM_OPT_CACHE).map(PathBuf::from);
    if let (Some((level, input, output)), Some(cache)) = (texts.as_deref().and_then(optimisation), cache) {
        wasm_opt(&real, &cache, level, Path::new(input), Path::new(output))?;
        return Ok(());
    }
    let status = Command::new(&real).args(&args).status().with_context(|| format!("starting {}", real.display()))?;
    if !status.success() {
        std::process::exit(status.code().unwrap_or(1));
    }
    Ok(())
}

/// `(level, input, output)` when `args` are exactly `--output=OUT`, `-O<n>`
/// and one input, in any order.
fn optimisation<'a>(args: &[&'a str]) -> Option<(&'a str, &'a str, &'a str)> {
    let [_, _, _] = args else { return None };
    let output = args.iter().find_map(|a| a.strip_prefix("--output="))?;
    let level = *args.iter().find(|a| a.len() == 3 && a.starts_with("-O"))?;
    let input = *args.iter().find(|a| !a.starts_with('-'))?;
    Some((level, input, output))
}

/// `wasm-opt <level> input --output=output` with binaryen's `real`
/// wasm-opt, or its output for this exact module kept in `cache` from the
/// last run: the same input, level and version give the same output, so a
/// run that changed no code (docs only) and trunk's check of the same
/// module save its one to two minutes. Only the last module's output is
/// kept. Whether it was kept.
fn wasm_opt(real: &Path, cache: &Path, level: &str, input: &Path, output: &Path) -> Result<bool> {
    let module = std::fs::read(input).with_context(|| format!("reading {}", input.display()))?;
    let kept = cache.join(format!("{:016x}-{}{level}-binaryen-{BINARYEN_VERSION}.wasm", fnv1a(&module), module.len()));
    if kept.is_file() {
        std::fs::copy(&kept, output).with_context(|| format!("copying {}", kept.display()))?;
        return Ok(true);
    }
    run(
        tool(real.to_str().unwrap_or("wasm-opt")).arg(format!("--output={}", output.display())).arg(level).arg(input),
        &format!("wasm-opt {level}"),
    )?;
    let _ = std::fs::remove_dir_all(cache);
    std::fs::create_dir_all(cache).with_context(|| format!("creating {}", cache.display()))?;
    // Written beside it and renamed: a run stopped while writing leaves no
    // torn module to be copied into the next bundle.
    let part = cache.join("writing.part");
    std::fs::copy(output, &part).with_context(|| format!("writing {}", part.display()))?;
    std::fs::rename(&part, &kept).with_context(|| format!("writing {}", kept.display()))?;
    Ok(false)
}

/// A directory holding `wasm-bindgen` and `wasm-bindgen-test-runner`:
/// copies of this binary (`<target>/tools/wasm-bindgen-<version>/`), for
/// the tools that call them by name (trunk, cargo's wasm32 test runner).
/// They are the crate's CLI, so they are the version of Cargo.lock's
/// wasm-bindgen (checked).
fn wasm_bindgen_tools(root: &Path) -> Result<PathBuf> {
    let lock = std::fs::read_to_string(root.join("Cargo.lock")).context("reading Cargo.lock")?;
    let version = locked_wasm_bindgen_version(&lock).context("no wasm-bindgen in Cargo.lock")?;
    let dir = target_dir(root).join("tools").join(format!("wasm-bindgen-{version}"));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for name in [WASM_BINDGEN, TEST_RUNNER] {
        copy_of_this_binary(&dir, name)?;
    }
    let shown = version_of(dir.join(WASM_BINDGEN).to_str().unwrap_or_default()).unwrap_or_default();
    if !shown.ends_with(&version) {
        bail!("the linked wasm-bindgen CLI says {shown:?}, but Cargo.lock's wasm-bindgen is {version}: pin the same");
    }
    step(&format!("{shown} and its test runner: linked into cargo xtask ({})", dir.display()));
    Ok(dir)
}

/// A copy of this binary named `name` in `dir` (which exists): this binary
/// is the tool of that name ([`called_as_wasm_bindgen_tool`]). Copied again
/// only when xtask was rebuilt since (a warm run keeps it).
fn copy_of_this_binary(dir: &Path, name: &str) -> Result<PathBuf> {
    let me = std::env::current_exe().context("the path of cargo xtask's binary")?;
    let built = std::fs::metadata(&me).with_context(|| format!("reading {}", me.display()))?;
    let copy = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    let current = std::fs::metadata(&copy)
        .is_ok_and(|c| c.len() == built.len() && matches!((c.modified(), built.modified()), (Ok(c), Ok(b)) if c >= b));
    if !current {
        let _ = std::fs::remove_file(&copy);
        std::fs::copy(&me, &copy).with_context(|| format!("copying {} to {}", me.display(), copy.display()))?;
    }
    Ok(copy)
}

/// The `cargo install` of the browser tests' one installed tool (trunk,
/// for the check that Trunk.toml still builds the bundle), started by [`start_tool_installs`] in the background and waited
/// for by [`test()`]. Dropped without [`ToolInstalls::finish`] (a native
/// check failed first), it stops them: no install outlives the run.
pub struct ToolInstalls {
    running: Option<Background>,
}

struct Background {
    thread: std::thread::JoinHandle<Result<()>>,
    child: std::sync::Arc<std::sync::Mutex<Option<std::process::Child>>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    log: PathBuf,
    started: Instant,
}

/// Start the `cargo install`s the browser tests will need, if any tool is
/// missing, in a background thread at the lowest CPU priority (`nice -n 19`),
/// so that on a cold machine they use the cores the native checks leave idle
/// (compiling one large crate, linking, single-threaded tests) instead of
/// running after them (docs/ci.md). Each install builds in cargo's own
/// temporary directory (not `CARGO_TARGET_DIR`, whose lock the native checks
/// hold) and writes to `<target>/tmp/tool-installs.log`. apt-get (Chromium,
/// libudev) stays in the foreground: two apt-gets at once would fight over
/// dpkg's lock. A machine that has the tools starts nothing.
pub fn start_tool_installs() -> Result<ToolInstalls> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};

    let root = crate::root();
    let niced = version_of("nice").is_some();
    let mut commands: Vec<(String, Command)> = Vec::new();
    if trunk_present().is_none() {
        commands.push((format!("cargo install trunk {TRUNK_VERSION}"), install_trunk(niced)));
    }
    if commands.is_empty() {
        return Ok(ToolInstalls { running: None });
    }
    let log = target_dir(&root).join("tmp").join("tool-installs.log");
    std::fs::create_dir_all(log.parent().expect("has a parent"))?;
    let names: Vec<&str> = commands.iter().map(|(n, _)| n.as_str()).collect();
    step(&format!("in the background at the lowest priority: {} (log: {})", names.join(", "), log.display()));
    let file = std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    let child: Arc<Mutex<Option<std::process::Child>>> = Arc::new(Mutex::new(None));
    let stop = Arc::new(AtomicBool::new(false));
    let (thread_child, thread_stop) = (Arc::clone(&child), Arc::clone(&stop));
    let thread = std::thread::spawn(move || -> Result<()> {
        for (name, mut c) in commands {
            if thread_stop.load(Ordering::SeqCst) {
                bail!("stopped before {name}");
            }
            c.env_remove("CARGO_TARGET_DIR")
                .stdin(std::process::Stdio::null())
                .stdout(file.try_clone()?)
                .stderr(file.try_clone()?);
            let t0 = Instant::now();
            *thread_child.lock().expect("not poisoned") = Some(c.spawn().with_context(|| format!("starting {name}"))?);
            let status = loop {
                let mut guard = thread_child.lock().expect("not poisoned");
                let polled = guard.as_mut().map(std::process::Child::try_wait);
                match polled {
                    Some(Ok(Some(status))) => {
                        *guard = None;
                        break status;
                    }
                    Some(Ok(None)) => {}
                    Some(Err(e)) => return Err(e).with_context(|| format!("waiting for {name}")),
                    None => bail!("{name} was stopped"),
                }
                drop(guard);
                std::thread::sleep(std::time::Duration::from_millis(500));
            };
            writeln!(&file, "[web] {name}: {status} after {:.0} s", t0.elapsed().as_secs_f64())?;
            if !status.success() {
                bail!("{name} failed ({status})");
            }
        }
        Ok(())
    });
    Ok(ToolInstalls { running: Some(Background { thread, child, stop, log, started: Instant::now() }) })
}

impl ToolInstalls {
    /// Wait for the background installs; on failure, the end of their log.
    fn finish(mut self) -> Result<()> {
        let Some(bg) = self.running.take() else { return Ok(()) };
        step("waiting for the background tool installs");
        let waited = Instant::now();
        let result = bg.thread.join().unwrap_or_else(|_| Err(anyhow::anyhow!("the install thread panicked")));
        let text = std::fs::read_to_string(&bg.log).unwrap_or_default();
        for l in text.lines().filter(|l| l.starts_with("[web] ")) {
            println!("{l}");
        }
        match result {
            Ok(()) => {
                step(&format!(
                    "background tool installs: done {:.0} s after they started (waited {:.0} s for them)",
                    bg.started.elapsed().as_secs_f64(),
                    waited.elapsed().as_secs_f64()
                ));
                Ok(())
            }
            Err(e) => {
                let tail: Vec<&str> = text.lines().rev().take(40).collect();
                for l in tail.iter().rev() {
                    eprintln!("  {l}");
                }
                Err(e.context(format!("a background tool install failed (whole log: {})", bg.log.display())))
            }
        }
    }
}

impl Drop for ToolInstalls {
    fn drop(&mut self) {
        if let Some(bg) = self.running.take() {
            bg.stop.store(true, std::sync::atomic::Ordering::SeqCst);
            if let Some(mut child) = bg.child.lock().ok().and_then(|mut g| g.take()) {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// The bin directory of binaryen `BINARYEN_VERSION`, installed from npm
/// under the target directory (`<target>/tools/binaryen-<version>`, not the
/// repository) if it is not there yet. Without npm, node and npm are
/// installed with apt-get (as Chromium is); if that fails too, the error
/// says what to install.
fn ensure_binaryen(root: &Path) -> Result<PathBuf> {
    let dir = target_dir(root).join("tools").join(format!("binaryen-{BINARYEN_VERSION}"));
    let bin = dir.join("node_modules").join(".bin");
    let wasm_opt = bin.join("wasm-opt");
    let major = BINARYEN_VERSION.split('.').next().unwrap_or(BINARYEN_VERSION);
    let works = || {
        let v = version_of(wasm_opt.to_str().unwrap_or_default());
        v.filter(|v| v.contains(&format!("(version_{major})")))
    };
    if let Some(v) = works() {
        step(&format!("wasm-opt: {v} ({})", bin.display()));
        return Ok(bin);
    }
    if version_of("npm").is_none() {
        step("npm is missing: installing nodejs and npm (apt-get) for binaryen's wasm-opt");
        let installed = run(tool("apt-get").arg("update"), "apt-get update").and_then(|()| {
            run(
                tool("apt-get").args(["install", "-y", "nodejs", "npm"]).env("DEBIAN_FRONTEND", "noninteractive"),
                "apt-get install nodejs npm",
            )
        });
        installed.context(
            "the release bundle is built with wasm-opt from npm's binaryen: install node and npm, \
             or put binaryen 132's wasm-opt on PATH and run trunk build --release yourself",
        )?;
    }
    step(&format!("installing binaryen {BINARYEN_VERSION} (npm) into {}", dir.display()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    run(
        tool("npm")
            .args(["install", "--no-save", "--no-audit", "--no-fund", "--prefix"])
            .arg(&dir)
            .arg(format!("binaryen@{BINARYEN_VERSION}")),
        "npm install binaryen",
    )?;
    let v = works().with_context(|| format!("{} does not run after npm install", wasm_opt.display()))?;
    step(&format!("wasm-opt: {v}"));
    Ok(bin)
}

fn ensure_chromium() -> Result<()> {
    if Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists() {
        step(&format!("chromium: {}", version_of(CHROMIUM).unwrap_or_else(|| "present".into())));
        return Ok(());
    }
    step("installing chromium and chromium-driver (apt-get)");
    run(tool("apt-get").arg("update"), "apt-get update")?;
    run(
        tool("apt-get").args(["install", "-y", "chromium", "chromium-driver"]).env("DEBIAN_FRONTEND", "noninteractive"),
        "apt-get install chromium",
    )
}

// ---------------------------------------------------------------------------
// Building, measuring and serving the bundle.
// ---------------------------------------------------------------------------

/// The app's binary and the bundle's file names' stem.
const APP: &str = "tawdi-app";

/// The release bundle in `dist`, as `trunk build --release` makes it from
/// `www/index.html` and Trunk.toml (the one code path of the demo, the tests
/// and the benches; [`trunk_builds_the_same_bundle`] checks trunk still
/// agrees): `cargo build --profile web` of the app for wasm32, wasm-bindgen
/// `--target web --no-typescript` (linked into this binary), `wasm-opt -O2`
/// (binaryen 132), file names with the content hash, and the index page with
/// trunk's loader script in place of its `data-trunk` link.
fn build_bundle(root: &Path, binaryen_bin: &Path, dist: &Path) -> Result<()> {
    let start = Instant::now();
    step("bundle 1/3: cargo build -p tawdi-app --profile web --target wasm32-unknown-unknown");
    run(
        cargo(root).args(["build", "-p", "tawdi-app", "--bin", APP, "--profile", "web", "--target", WASM_TARGET]),
        "cargo build of the app for wasm32",
    )?;
    let wasm = target_dir(root).join(WASM_TARGET).join("web").join(format!("{APP}.wasm"));
    let staging = target_dir(root).join("tmp").join("bundle");
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    step(&format!("bundle 2/3: wasm-bindgen --target web ({:.0} s so far)", start.elapsed().as_secs_f64()));
    // As trunk: `--out-name` is the app's name (it is written into the
    // module's imports), the hash goes into the file names afterwards.
    let args = ["wasm-bindgen", "--target=web", "--no-typescript"].map(std::ffi::OsString::from);
    let out = [format!("--out-dir={}", staging.display()), format!("--out-name={APP}")].map(Into::into);
    wasm_bindgen_cli::wasm_bindgen::run_cli_with_args(args.into_iter().chain(out).chain([wasm.into_os_string()]))
        .context("wasm-bindgen")?;
    step(&format!("bundle 3/3: wasm-opt -O2 ({:.0} s so far; 1–2 min)", start.elapsed().as_secs_f64()));
    let bg = staging.join(format!("{APP}_bg.wasm"));
    let optimised = staging.join("optimised.wasm");
    let cache = target_dir(root).join("tmp").join("wasm-opt-cache");
    if wasm_opt(&binaryen_bin.join("wasm-opt"), &cache, "-O2", &bg, &optimised)? {
        step("wasm-opt -O2: this module's output kept from the last bundle");
    }
    // The file names carry a hash of the module (any stable hash; trunk's is
    // SeaHash), so a new build never mixes with a cached old one.
    let bytes = std::fs::read(&optimised).with_context(|| format!("reading {}", optimised.display()))?;
    let name = format!("{APP}-{:016x}", fnv1a(&bytes));
    std::fs::remove_file(&bg)?;
    std::fs::rename(&optimised, staging.join(format!("{name}_bg.wasm")))?;
    std::fs::rename(staging.join(format!("{APP}.js")), staging.join(format!("{name}.js")))?;
    let page = std::fs::read_to_string(root.join("www").join("index.html")).context("reading www/index.html")?;
    let page = index_page(&page, &name)?;
    if !replaceable(dist) {
        bail!(
            "{} is a folder that holds something else than an earlier bundle: refusing to replace it (give \
             --dist a new or empty folder, or one an earlier `cargo xtask demo --dist` wrote)",
            dist.display()
        );
    }
    let _ = std::fs::remove_dir_all(dist);
    std::fs::create_dir_all(dist).with_context(|| format!("creating {}", dist.display()))?;
    copy_dir(&staging, dist)?;
    std::fs::write(dist.join("index.html"), page).with_context(|| format!("writing {}", dist.display()))?;
    let linked = copy_reproductions(&root.join("docs").join("results"), &dist.join("results"))?;
    step(&format!(
        "bundle built in {:.0} s: {} (with {linked} committed reproductions under results/, for #results= links)",
        start.elapsed().as_secs_f64(),
        dist.display()
    ));
    Ok(())
}

/// `www/index.html` with its `<link data-trunk rel="rust" …/>` replaced by
/// the module script trunk 0.21 writes for the bundle `name`, and its
/// copy of the committed reproductions (which [`build_bundle`] makes with
/// [`copy_reproductions`]) removed, as trunk removes its links. Any other
/// `data-trunk` link is an error: this pipeline would not build it.
fn index_page(page: &str, name: &str) -> Result<String> {
    let link = |rel: &str| -> Result<std::ops::Range<usize>> {
        let start = page
            .find(&format!("<link data-trunk rel=\"{rel}\""))
            .with_context(|| format!("www/index.html has no data-trunk {rel} link"))?;
        let end =
            start + page[start..].find("/>").with_context(|| format!("the data-trunk {rel} link is not closed"))?;
        Ok(start..end + 2)
    };
    let (rust, copy) = (link("rust")?, link("copy-dir")?);
    if !page[copy.clone()].contains("href=\"../docs/results\"") {
        bail!("www/index.html's copy-dir link is not ../docs/results, which cargo xtask demo copies");
    }
    let script = format!(
        "<link rel=\"modulepreload\" href=\"./{name}.js\" crossorigin=\"anonymous\">\n    \
         <link rel=\"preload\" href=\"./{name}_bg.wasm\" crossorigin=\"anonymous\" as=\"fetch\" type=\"application/wasm\">\n    \
         <script type=\"module\">\nimport init, * as bindings from './{name}.js';\n\
         const wasm = await init({{ module_or_path: './{name}_bg.wasm' }});\nwindow.wasmBindings = bindings;\n\
         dispatchEvent(new CustomEvent(\"TrunkApplicationStarted\", {{detail: {{wasm}}}}));\n</script>"
    );
    let mut out = page.to_string();
    let (first, second) = if rust.start < copy.start { (rust, copy) } else { (copy, rust) };
    for range in [second, first] {
        let with = if page[range.clone()].contains("rel=\"rust\"") { script.as_str() } else { "" };
        out.replace_range(range, with);
    }
    if out.contains("data-trunk") {
        bail!("www/index.html has a data-trunk link that cargo xtask demo does not build");
    }
    Ok(out)
}

/// Copy the files and folders of `from` (wasm-bindgen's output: the glue,
/// the wasm, any `snippets/` of inline JS) into `to`.
fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for entry in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let path = entry?.path();
        let target = to.join(path.file_name().expect("an entry has a name"));
        if path.is_dir() {
            copy_dir(&path, &target)?;
        } else {
            std::fs::copy(&path, &target).with_context(|| format!("copying {}", path.display()))?;
        }
    }
    Ok(())
}

/// The committed reproductions' `results.json` (every folder of
/// `docs/results/` that has one, sweeps' configurations included) into
/// `to`, in the same folders: the Results view opens them by link
/// (`#results=results/excavation/results.json`, same site only). Returns
/// how many.
fn copy_reproductions(from: &Path, to: &Path) -> Result<usize> {
    let mut n = 0;
    let mut dirs = vec![PathBuf::new()];
    while let Some(rel) = dirs.pop() {
        let dir = from.join(&rel);
        for entry in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
            let path = entry?.path();
            let name = path.file_name().expect("an entry has a name");
            if path.is_dir() {
                dirs.push(rel.join(name));
            } else if name == "results.json" {
                std::fs::create_dir_all(to.join(&rel))?;
                std::fs::copy(&path, to.join(&rel).join(name))
                    .with_context(|| format!("copying {}", path.display()))?;
                n += 1;
            }
        }
    }
    Ok(n)
}

/// Whether `dir` may be replaced by a new bundle: it does not exist, is
/// empty, or is an earlier bundle (an `index.html` and a `tawdi-app-…_bg.wasm`
/// and nothing but the bundle's files and its `results/`).
fn replaceable(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else { return !dir.exists() };
    let names: Vec<String> =
        entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    let ours = |n: &String| {
        n == "index.html"
            || n == "results"
            || n == "snippets"
            || (n.starts_with(&format!("{APP}-")) && (n.ends_with(".js") || n.ends_with("_bg.wasm")))
    };
    names.is_empty()
        || (names.iter().any(|n| n == "index.html")
            && names.iter().any(|n| n.ends_with("_bg.wasm"))
            && names.iter().all(ours))
}

/// FNV-1a, 64 bits: the bundle's file names change with its content.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// What decides whether trunk and [`build_bundle`] make the same bundle:
/// trunk's configuration and page, the profiles and the locked versions
/// (wasm-bindgen's among them), and xtask's own pipeline. The app's and the
/// core's code is not among them: both pipelines compile it with the same
/// cargo command and profile and pass the result through the same tools,
/// so a change there cannot make them differ. A warm run whose change is in
/// the code skips the check ([`trunk_builds_the_same_bundle`]'s stamp).
const PIPELINE_INPUTS: [&str; 7] = [
    "Trunk.toml",
    "www/index.html",
    "Cargo.toml",
    "Cargo.lock",
    "app/Cargo.toml",
    "xtask/Cargo.toml",
    "xtask/src/web.rs",
];

/// The bytes of [`PIPELINE_INPUTS`], each behind its name.
fn pipeline_inputs(root: &Path) -> Result<Vec<u8>> {
    let mut inputs = Vec::new();
    for file in PIPELINE_INPUTS {
        inputs.extend(file.as_bytes());
        inputs.extend(std::fs::read(root.join(file)).with_context(|| format!("reading {file}"))?);
    }
    Ok(inputs)
}

/// `trunk build --release` of Trunk.toml and www/index.html into
/// `<target>/tmp/trunk-dist`, with this binary's wasm-bindgen and binaryen's
/// wasm-opt on PATH: its wasm must be [`build_bundle`]'s, byte for byte (the
/// JS glue and the page differ only in names).
///
/// The pipelines' inputs ([`PIPELINE_INPUTS`]) are recorded in
/// `<target>/tmp/trunk-check.stamp` after a check that passed; when they are
/// the same the next time, the check is not repeated (trunk would run the
/// same cargo build, wasm-bindgen and wasm-opt, two minutes for the same
/// answer).
fn trunk_builds_the_same_bundle(root: &Path, binaryen_bin: &Path, wasm_bindgen: &Path, dist: &Path) -> Result<()> {
    let wasm_of = |dir: &Path| -> Result<Vec<u8>> {
        let found = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.extension().is_some_and(|e| e == "wasm"))
            .with_context(|| format!("no .wasm in {}", dir.display()))?;
        Ok(std::fs::read(found)?)
    };
    let ours = wasm_of(dist)?;
    let stamp_text =
        format!("trunk {TRUNK_VERSION}, binaryen {BINARYEN_VERSION}, inputs {:016x}\n", fnv1a(&pipeline_inputs(root)?));
    let stamp = target_dir(root).join("tmp").join("trunk-check.stamp");
    if std::fs::read_to_string(&stamp).is_ok_and(|s| s == stamp_text) {
        step(&format!(
            "trunk build --release of Trunk.toml: {} as at the last check, which passed",
            PIPELINE_INPUTS.join(", ")
        ));
        return Ok(());
    }
    step("trunk build --release of Trunk.toml: the same wasm as the bundle's");
    let out = target_dir(root).join("tmp").join("trunk-dist");
    // trunk's wasm-opt: this binary, which copies the bundle's kept output
    // when trunk hands it the same module and level (remembering_wasm_opt).
    let remembering = target_dir(root).join("tools").join("wasm-opt-remembering");
    std::fs::create_dir_all(&remembering).with_context(|| format!("creating {}", remembering.display()))?;
    copy_of_this_binary(&remembering, WASM_OPT)?;
    let mut paths = vec![remembering, wasm_bindgen.to_path_buf()];
    paths.extend(std::env::split_paths(&path_env()));
    let path = std::env::join_paths(paths).context("the tools' directories cannot be on PATH")?;
    run(
        tool("trunk")
            .current_dir(root)
            .args(["build", "--release", "--offline", "--dist"])
            .arg(&out)
            .env("PATH", path)
            .env(REAL_WASM_OPT, binaryen_bin.join("wasm-opt"))
            .env(WASM_OPT_CACHE, target_dir(root).join("tmp").join("wasm-opt-cache")),
        "trunk build --release",
    )?;
    let trunks = wasm_of(&out)?;
    if ours != trunks {
        bail!(
            "trunk's wasm ({} bytes, {}) differs from cargo xtask's ({} bytes, {}): the two ways of building \
             the bundle no longer agree (Trunk.toml, www/index.html or build_bundle changed)",
            trunks.len(),
            out.display(),
            ours.len(),
            dist.display()
        );
    }
    step(&format!("trunk's wasm is the bundle's, byte for byte ({} bytes)", ours.len()));
    std::fs::write(&stamp, stamp_text).with_context(|| format!("writing {}", stamp.display()))
}

/// The wasm module's size budget, gzip-compressed (`gzip -9`), in bytes:
/// what a student downloads before the page starts (issue 35). The
/// committed reproductions are not part of it: the Results view fetches
/// them from `results/` when one is opened.
const WASM_GZIP_BUDGET: u64 = 2_600_000;

/// Print the bundle's size, raw and gzip-compressed (`gzip -9`), per file
/// and in total, and fail when the wasm module is over [`WASM_GZIP_BUDGET`].
fn bundle_size(dist: &Path) -> Result<()> {
    let mut total = (0u64, 0u64);
    let mut wasm_gz = 0;
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dist)
        .with_context(|| format!("reading {}", dist.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    entries.sort();
    for path in entries {
        let raw = std::fs::metadata(&path)?.len();
        let gz = Command::new("gzip")
            .args(["-9", "-c"])
            .arg(&path)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| o.stdout.len() as u64);
        let gz = gz.unwrap_or(raw);
        total.0 += raw;
        total.1 += gz;
        if path.extension().is_some_and(|e| e == "wasm") {
            wasm_gz += gz;
        }
        println!(
            "[web]   {:<40} {:>9.1} KiB raw {:>9.1} KiB gzip",
            path.file_name().unwrap_or_default().to_string_lossy(),
            raw as f64 / 1024.0,
            gz as f64 / 1024.0
        );
    }
    let results = dir_bytes(&dist.join("results"));
    println!(
        "[web] bundle size: {:.2} MB raw, {:.2} MB gzip, the wasm {:.2} MB gzip (budget {:.1} MB); \
         and {:.2} MB of committed reproductions under results/, fetched when opened",
        total.0 as f64 / 1e6,
        total.1 as f64 / 1e6,
        wasm_gz as f64 / 1e6,
        WASM_GZIP_BUDGET as f64 / 1e6,
        results as f64 / 1e6
    );
    if wasm_gz > WASM_GZIP_BUDGET {
        bail!(
            "the wasm module is {:.2} MB gzip-compressed, over its budget of {:.1} MB (`wasm-opt --func-metrics` \
             names the largest functions)",
            wasm_gz as f64 / 1e6,
            WASM_GZIP_BUDGET as f64 / 1e6
        );
    }
    Ok(())
}

/// The bytes of every file below `dir` (0 when it is missing).
fn dir_bytes(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .map(|p| if p.is_dir() { dir_bytes(&p) } else { std::fs::metadata(&p).map_or(0, |m| m.len()) })
        .sum()
}

/// Serve `dist` on 127.0.0.1 (port 8080, or any free one) until interrupted,
/// with the workspace's one static file server (`static-server/`).
fn serve(dist: &Path) -> Result<()> {
    let server = tawdi_static_server::StaticServer::start_on(dist, 8080)
        .or_else(|_| tawdi_static_server::StaticServer::start(dist))
        .with_context(|| format!("serving {} on 127.0.0.1", dist.display()))?;
    println!("[web] serving {} — open {} (Ctrl-C to stop)", dist.display(), server.url(""));
    let _ = std::io::stdout().flush();
    server.wait();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_new_empty_or_earlier_bundle_folder_is_replaced() {
        let base = std::env::temp_dir().join(format!("xtask-dist-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        assert!(replaceable(&base.join("new")), "a folder that does not exist");
        std::fs::create_dir_all(base.join("empty")).unwrap();
        assert!(replaceable(&base.join("empty")));
        let bundle = base.join("bundle");
        std::fs::create_dir_all(bundle.join("results")).unwrap();
        for f in ["index.html", "tawdi-app-0123_bg.wasm", "tawdi-app-0123.js"] {
            std::fs::write(bundle.join(f), "x").unwrap();
        }
        assert!(replaceable(&bundle), "an earlier bundle");
        std::fs::write(bundle.join("notes.txt"), "mine").unwrap();
        assert!(!replaceable(&bundle), "a bundle folder with a file of someone's");
        let home = base.join("home");
        std::fs::create_dir_all(&home).unwrap();
        std::fs::write(home.join("index.html"), "a page of someone's").unwrap();
        assert!(!replaceable(&home), "a folder with an index.html but no bundle");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn the_page_gets_trunks_loader_and_loses_every_trunk_link() {
        let page = std::fs::read_to_string(crate::root().join("www").join("index.html")).unwrap();
        let out = index_page(&page, "tawdi-app-0123").unwrap();
        assert!(!out.contains("data-trunk"), "{out}");
        assert!(out.contains("import init, * as bindings from './tawdi-app-0123.js';"), "{out}");
        assert!(out.contains("'./tawdi-app-0123_bg.wasm'"), "{out}");
        assert!(out.contains("<canvas id=\"the_canvas_id\">"), "the rest of the page stays");
        let extra = page.replace("</head>", "<link data-trunk rel=\"css\" href=\"x.css\" />\n</head>");
        assert!(index_page(&extra, "x").unwrap_err().to_string().contains("does not build"));
        let moved = page.replace("href=\"../docs/results\"", "href=\"../elsewhere\"");
        assert!(index_page(&moved, "x").is_err());
    }

    #[test]
    fn only_trunks_optimisation_of_one_module_is_remembered() {
        let trunk = ["--output=/o/x.wasm", "-O2", "/s/x_bg.wasm"];
        assert_eq!(optimisation(&trunk), Some(("-O2", "/s/x_bg.wasm", "/o/x.wasm")));
        assert_eq!(optimisation(&["-Oz", "in.wasm", "--output=out.wasm"]), Some(("-Oz", "in.wasm", "out.wasm")));
        for other in [
            &["--version"][..],
            &["--output=o", "-O2", "a", "b"],
            &["--output=o", "-O2", "--debuginfo"],
            &["--output=o", "-O", "in"],
        ] {
            assert_eq!(optimisation(other), None, "{other:?}");
        }
    }

    #[test]
    fn reads_the_locked_wasm_bindgen_version() {
        let lock = "[[package]]\nname = \"wasm-bindgen-macro\"\nversion = \"0.2.1\"\n\n[[package]]\nname = \"wasm-bindgen\"\nversion = \"0.2.130\"\n";
        assert_eq!(locked_wasm_bindgen_version(lock).as_deref(), Some("0.2.130"));
        assert_eq!(locked_wasm_bindgen_version("[[package]]\nname = \"serde\"\n"), None);
    }
}
