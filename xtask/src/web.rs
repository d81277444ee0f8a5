//! The web parts of the project automation.
//!
//! - [`demo`] (`cargo xtask demo`): install trunk, binaryen (wasm-opt) and
//!   the wasm target if missing, build the release bundle, serve it on
//!   127.0.0.1.
//! - [`test()`] (called by `cargo xtask test`): install what the browser tests
//!   need if missing, run the wasm-bindgen tests in headless Chromium and the
//!   end-to-end page test.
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

/// `cargo xtask demo`: build the release bundle and serve it on 127.0.0.1.
pub fn demo() -> Result<()> {
    let root = crate::root();
    ensure_wasm_target()?;
    ensure_wasm_bindgen(&root)?;
    ensure_trunk()?;
    let binaryen = ensure_binaryen(&root)?;
    build_bundle(&root, &binaryen)?;
    let dist = root.join("dist");
    bundle_size(&dist)?;
    serve(&dist)
}

/// The browser half of `cargo xtask test`, after the tool installs that
/// [`start_tool_installs`] began have finished.
pub fn test(installs: ToolInstalls) -> Result<()> {
    let root = crate::root();
    let started = Instant::now();
    installs.finish()?;
    ensure_wasm_target()?;
    ensure_wasm_bindgen(&root)?;
    ensure_chromium()?;
    ensure_trunk()?;
    let binaryen = ensure_binaryen(&root)?;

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
        .env("CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER", "wasm-bindgen-test-runner")
        .env("CHROMEDRIVER", CHROMEDRIVER)
        .env("WASM_BINDGEN_TEST_TIMEOUT", "900");
    run(&mut wasm_tests, "wasm-bindgen tests")?;

    build_bundle(&root, &binaryen)?;
    bundle_size(&root.join("dist"))?;

    step("end-to-end page test in headless Chromium");
    run(&mut page_tests(&root, &[], &["--test-threads=1", "--skip", WHOLE_RUN_TEST]), "end-to-end page test")?;
    println!("[web] all browser tests passed in {:.0} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// `cargo xtask bench browser`: build the release bundle and time one whole
/// TAW-DI excavation run in headless Chromium beside the same run natively,
/// with the test binary in the release profile so that the native figure is
/// the optimised core's (docs/performance.md, Browser).
pub fn browser_bench() -> Result<()> {
    let root = crate::root();
    ensure_wasm_target()?;
    ensure_wasm_bindgen(&root)?;
    ensure_chromium()?;
    ensure_trunk()?;
    let binaryen = ensure_binaryen(&root)?;
    build_bundle(&root, &binaryen)?;
    bundle_size(&root.join("dist"))?;
    step("one whole TAW-DI excavation run in headless Chromium, and natively beside it");
    run(&mut page_tests(&root, &["--release"], &["--exact", WHOLE_RUN_TEST]), "the browser whole-run bench")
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

/// `cargo install trunk`. trunk's own release profile is fat LTO with one
/// codegen unit, most of a cold install's time; the tool only drives cargo,
/// wasm-bindgen and wasm-opt, so it is built without them (README, Set up).
fn install_trunk(niced: bool) -> Command {
    let mut c = cargo_install(niced);
    c.args(["trunk", "--version", TRUNK_VERSION, "--locked"])
        .env("CARGO_PROFILE_RELEASE_LTO", "false")
        .env("CARGO_PROFILE_RELEASE_CODEGEN_UNITS", "16");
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

/// The locked wasm-bindgen version, and whether the CLI and its test runner
/// of that version are installed.
fn wasm_bindgen_status(root: &Path) -> Result<(String, bool)> {
    let lock = std::fs::read_to_string(root.join("Cargo.lock")).context("reading Cargo.lock")?;
    let version = locked_wasm_bindgen_version(&lock).context("no wasm-bindgen in Cargo.lock")?;
    let have = version_of("wasm-bindgen").is_some_and(|v| v.ends_with(&version));
    Ok((version, have && version_of("wasm-bindgen-test-runner").is_some()))
}

fn install_wasm_bindgen(version: &str, niced: bool) -> Command {
    let mut c = cargo_install(niced);
    c.args(["wasm-bindgen-cli", "--version", version, "--force"]);
    c
}

fn ensure_wasm_bindgen(root: &Path) -> Result<()> {
    let (version, present) = wasm_bindgen_status(root)?;
    if present {
        step(&format!("wasm-bindgen-cli: {version}"));
        return Ok(());
    }
    step(&format!("installing wasm-bindgen-cli {version} (cargo install, a few minutes)"));
    run(&mut install_wasm_bindgen(&version, false), "cargo install wasm-bindgen-cli")
}

/// The `cargo install`s of the browser tests' tools (wasm-bindgen-cli,
/// trunk), started by [`start_tool_installs`] in the background and waited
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
    let (version, present) = wasm_bindgen_status(&root)?;
    if !present {
        commands.push((format!("cargo install wasm-bindgen-cli {version}"), install_wasm_bindgen(&version, niced)));
    }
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

/// `trunk build --release` with binaryen's bin directory first on PATH: trunk
/// runs its wasm-opt (`data-wasm-opt` in www/index.html) and writes the
/// bundle's integrity hashes after it.
fn build_bundle(root: &Path, binaryen_bin: &Path) -> Result<()> {
    step("building the release bundle: trunk build --release (dist/; wasm-opt -O2 included)");
    let start = Instant::now();
    let mut paths = vec![binaryen_bin.to_path_buf()];
    paths.extend(std::env::split_paths(&path_env()));
    let path = std::env::join_paths(paths).context("binaryen's directory cannot be on PATH")?;
    run(tool("trunk").current_dir(root).args(["build", "--release"]).env("PATH", path), "trunk build --release")?;
    step(&format!("bundle built in {:.0} s", start.elapsed().as_secs_f64()));
    Ok(())
}

/// Print the bundle's size, raw and gzip-compressed (`gzip -9`), per file and in total.
fn bundle_size(dist: &Path) -> Result<()> {
    let mut total = (0u64, 0u64);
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
        println!(
            "[web]   {:<40} {:>9.1} KiB raw {:>9.1} KiB gzip",
            path.file_name().unwrap_or_default().to_string_lossy(),
            raw as f64 / 1024.0,
            gz as f64 / 1024.0
        );
    }
    println!(
        "[web] bundle size: {:.2} MB raw, {:.2} MB gzip (budget 3 MB gzip)",
        total.0 as f64 / 1e6,
        total.1 as f64 / 1e6
    );
    Ok(())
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
    fn reads_the_locked_wasm_bindgen_version() {
        let lock = "[[package]]\nname = \"wasm-bindgen-macro\"\nversion = \"0.2.1\"\n\n[[package]]\nname = \"wasm-bindgen\"\nversion = \"0.2.130\"\n";
        assert_eq!(locked_wasm_bindgen_version(lock).as_deref(), Some("0.2.130"));
        assert_eq!(locked_wasm_bindgen_version("[[package]]\nname = \"serde\"\n"), None);
    }
}
