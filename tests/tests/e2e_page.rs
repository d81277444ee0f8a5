//! End to end in a real headless Chromium: load the release bundle's page from
//! 127.0.0.1, wait for the app, check that the canvas shows the scene (not
//! blank, not an error), start a run through the URL hash and see it
//! progress; for every task. Screenshots are saved as artefacts.
//!
//! Needs the bundle in `dist/` (`cargo xtask demo --dist dist`; `trunk build
//! --release` makes the same) and chromedriver; run by `cargo xtask test`, or
//! by hand: `cargo xtask demo --dist dist && cargo test -p tawdi-tests --test
//! e2e_page -- --ignored --nocapture`.
//! Environment: `TAWDI_DIST` (default `<workspace>/dist`), `CHROMIUM`
//! (default `/usr/bin/chromium`), `CHROMEDRIVER` (default
//! `/usr/bin/chromedriver`), `TAWDI_ARTEFACTS` (default `<target>/tmp/e2e`).
#![cfg(not(target_arch = "wasm32"))]

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde_json::Value;
use tawdi::{Method, MethodConfig, PolicyConfig, TaskKind};
use tawdi_tests::webdriver::{ChromeDriver, Session, StaticServer};

/// The scene's background colour (`tasks::SCENE_BACKGROUND` in the app).
const SCENE_BACKGROUND: [u8; 3] = [24, 28, 36];

fn env_path(key: &str, default: &str) -> PathBuf {
    std::env::var_os(key).map(PathBuf::from).unwrap_or_else(|| PathBuf::from(default))
}

fn status(session: &Session) -> Value {
    let script = "var e = document.getElementById('tawdi-status'); return e ? e.textContent : null;";
    match session.execute(script) {
        Ok(Value::String(s)) => serde_json::from_str(&s).unwrap_or(Value::Null),
        _ => Value::Null,
    }
}

/// Poll the status element until `pred` holds; fail on an app error.
fn wait_for(session: &Session, what: &str, timeout: Duration, pred: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let s = status(session);
        if let Some(err) = s.get("error") {
            panic!("the app reported an error while waiting for {what}: {err}");
        }
        if pred(&s) {
            return s;
        }
        if start.elapsed() > timeout {
            let console = session.console().unwrap_or_default().join("\n");
            panic!("timed out after {timeout:?} waiting for {what}; last status {s}\nconsole:\n{console}");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Decode a PNG into (width, height, RGB pixels).
fn decode_png(bytes: &[u8]) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("screenshot is a PNG");
    let mut buf = vec![0; reader.output_buffer_size().expect("PNG size")];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    let channels = info.color_type.samples();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "8-bit screenshot");
    let pixels = buf[..info.buffer_size()].chunks(channels).map(|p| [p[0], p[1], p[2]]).collect();
    (info.width as usize, info.height as usize, pixels)
}

/// The screenshot shows the app's scene: not one flat colour, many colours
/// (text, plots, trajectories), and a good share of the scene background.
fn assert_scene_drawn(png_bytes: &[u8], label: &str) {
    let (w, h, pixels) = decode_png(png_bytes);
    assert!(w >= 800 && h >= 500, "{label}: screenshot is {w}×{h}");
    let mut counts = std::collections::HashMap::new();
    for p in &pixels {
        *counts.entry([p[0] >> 3, p[1] >> 3, p[2] >> 3]).or_insert(0usize) += 1;
    }
    let most = counts.values().copied().max().unwrap_or(0) as f64 / pixels.len() as f64;
    let near = |p: &[u8; 3], c: [u8; 3]| p.iter().zip(c).all(|(a, b)| (i16::from(*a) - i16::from(b)).abs() <= 3);
    let scene = pixels.iter().filter(|p| near(p, SCENE_BACKGROUND)).count() as f64 / pixels.len() as f64;
    println!(
        "{label}: {w}×{h}, {} colours (5-bit), largest colour {:.0} %, scene background {:.0} %",
        counts.len(),
        100.0 * most,
        100.0 * scene
    );
    assert!(counts.len() > 40, "{label}: only {} colours: blank page?", counts.len());
    assert!(most < 0.9, "{label}: {:.0} % of the page is one colour: blank page?", 100.0 * most);
    assert!(scene > 0.05, "{label}: the scene's background covers only {:.1} % of the page", 100.0 * scene);
}

#[test]
#[ignore = "needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver: run by `cargo xtask test`"]
fn page_loads_draws_the_scene_and_runs_from_the_hash() {
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    assert!(
        dist.join("index.html").is_file(),
        "no {}/index.html: run `cargo xtask demo --dist dist` first",
        dist.display()
    );
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let artefacts = env_path("TAWDI_ARTEFACTS", concat!(env!("CARGO_TARGET_TMPDIR"), "/e2e"));
    std::fs::create_dir_all(&artefacts).unwrap();

    let server = StaticServer::start(&dist).unwrap();
    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    println!("serving {} at {}; chromedriver at {}", dist.display(), server.url(""), driver.addr);

    for task in TaskKind::ALL {
        let name = task.name();
        let profile = std::env::temp_dir().join(format!("tawdi-e2e-profile-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&profile);
        let session = driver.session(&chromium.to_string_lossy(), 1400, 860, &profile).unwrap();

        // 1. Load the page and wait for the app's first frames.
        let t0 = Instant::now();
        session.navigate(&server.url(&format!("index.html#task={name}"))).unwrap();
        let ready = wait_for(&session, "the app's first frames", Duration::from_secs(120), |s| {
            s["app"] == "tawdi" && s["frames"].as_u64().unwrap_or(0) >= 1
        });
        println!(
            "{name}: app ready after {:.2} s; first frame at {} ms after navigation start",
            t0.elapsed().as_secs_f64(),
            ready["first_frame_ms"]
        );
        assert_eq!(ready["task"], name);
        assert_eq!(ready["status"], "ready", "{ready}");
        // The run computes in Web Workers (Chromium here has them): as many
        // as the cores minus the UI thread's, at least one.
        assert!(ready["workers"].as_u64().unwrap_or(0) >= 1, "no workers: {ready}");
        let panic = session.execute("return document.getElementById('tawdi-panic') ? document.getElementById('tawdi-panic').textContent : null").unwrap();
        assert!(panic.is_null(), "the page shows an error: {panic}");
        let shot = session.screenshot().unwrap();
        std::fs::write(artefacts.join(format!("{name}-ready.png")), &shot).unwrap();
        assert_scene_drawn(&shot, &format!("{name} ready"));

        // 2. Start a run through the URL hash and see it progress.
        // Reaching at watchable speed. Excavation in fast-forward: at
        // watchable speed the app computes only its ~8 ms frame budget per
        // frame, and a software-rendered frame here takes ~250 ms, so two
        // iterations of 12 episodes of 600 steps took 190–330 s of CI's page
        // tests; fast-forward fills half of each frame's interval. The speed
        // changes no result; `frame_rate_during_runs` measures both speeds.
        let (ff, spf) = if *task == TaskKind::Excavation { (1, 40) } else { (0, 3) };
        let hash = format!("task={name}&method=taw-di&K=3&E=2&epochs=20&seed=3&compare=0&run=1&ff={ff}&spf={spf}");
        session.execute(&format!("location.hash = '{hash}'; return null;")).unwrap();
        let running = wait_for(&session, "the run to start", Duration::from_secs(30), |s| {
            s["status"] == "running" || s["status"] == "finished"
        });
        assert_eq!(running["method"], "TAW-DI");
        let first = wait_for(&session, "two iterations", Duration::from_secs(600), |s| {
            s["iteration"].as_u64().unwrap_or(0) >= 2
        });
        let shot = session.screenshot().unwrap();
        let path = artefacts.join(format!("{name}-running.png"));
        std::fs::write(&path, &shot).unwrap();
        assert_scene_drawn(&shot, &format!("{name} running"));
        println!("{name}: screenshot mid-run saved to {}", path.display());
        let title = session.title().unwrap();
        assert!(title.contains(name) && title.contains("TAW-DI"), "title {title:?}");
        let k = first["iteration"].as_u64().unwrap();
        let n = first["trajectories"].as_u64().unwrap();
        let later = wait_for(&session, "more progress", Duration::from_secs(600), |s| {
            s["iteration"].as_u64().unwrap_or(0) > k
                || s["trajectories"].as_u64().unwrap_or(0) > n
                || s["status"] == "finished"
        });
        assert!(later["ticks"].as_u64() > first["ticks"].as_u64(), "{later}");
        assert!(later["run_error"].is_null(), "{later}");
        assert!(later["last_test_achievement"].is_number(), "{later}");
        println!(
            "{name}: during the run (ff={ff}, {spf} steps/frame) fps median {} (5th percentile {}) over {} frames, app work per frame {} ms (compute {} ms); iteration {} of {}; title {title:?}",
            later["fps_median"],
            later["fps_p5"],
            later["run_frames"],
            later["work_ms_median"],
            later["compute_ms_median"],
            later["iteration"],
            later["iterations"]
        );
        println!("{name}: the workers' traffic {}", later["worker_stats"]);
        drop(session);
        let _ = std::fs::remove_dir_all(&profile);
    }
}

/// Prints (does not assert) the frame rate at watchable speed and in
/// fast-forward during a run of each task, and the time to the first frame.
#[test]
#[ignore = "needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver: run by `cargo xtask test`"]
fn frame_rate_during_runs() {
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let server = StaticServer::start(&dist).unwrap();
    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("fps: machine load average before: {}", load.trim());
    for task in TaskKind::ALL {
        for ff in [0, 1] {
            let name = task.name();
            let profile = std::env::temp_dir().join(format!("tawdi-fps-profile-{}-{name}-{ff}", std::process::id()));
            let _ = std::fs::remove_dir_all(&profile);
            let session = driver.session(&chromium.to_string_lossy(), 1400, 860, &profile).unwrap();
            let hash = format!("task={name}&method=taw-di&K=10&seed=1&run=1&ff={ff}&spf=2");
            session.navigate(&server.url(&format!("index.html#{hash}"))).unwrap();
            // 120 frames, or 30 s of them: fast-forward on workers redraws
            // about once a second by design (docs/decisions.md §22).
            let t0 = Instant::now();
            let s = wait_for(&session, "frames of a run", Duration::from_secs(300), |s| {
                let frames = s["run_frames"].as_u64().unwrap_or(0);
                frames >= 120 || s["status"] == "finished" || (frames >= 10 && t0.elapsed() >= Duration::from_secs(30))
            });
            println!(
                "fps {name} {}: median {:.1}, 5th percentile {:.1} over {} frames; app work per frame {:.1} ms, of which compute {:.1} ms (medians); first frame {:.0} ms after navigation start",
                if ff == 1 { "fast-forward" } else { "watchable speed" },
                s["fps_median"].as_f64().unwrap_or(f64::NAN),
                s["fps_p5"].as_f64().unwrap_or(f64::NAN),
                s["run_frames"],
                s["work_ms_median"].as_f64().unwrap_or(f64::NAN),
                s["compute_ms_median"].as_f64().unwrap_or(f64::NAN),
                s["first_frame_ms"].as_f64().unwrap_or(f64::NAN),
            );
            drop(session);
            let _ = std::fs::remove_dir_all(&profile);
        }
    }
}

/// What each lesson step must run: its task and methods, the step's own
/// method last (`app/src/lesson.rs`, `STEPS`). `None`: the sandbox step.
const LESSON: [Option<(TaskKind, &[Method])>; 5] = [
    Some((TaskKind::Reaching, &[Method::BcAll])),
    Some((TaskKind::Reaching, &[Method::BcAll, Method::DartAll])),
    Some((TaskKind::Reaching, &[Method::BcAll, Method::DartAll, Method::TawDi])),
    Some((TaskKind::Excavation, &[Method::BcAll, Method::DartAll, Method::TawDi])),
    None,
];

/// A key of a `k=v&…` hash.
fn hash_value<'a>(hash: &'a str, key: &str) -> Option<&'a str> {
    hash.trim_start_matches('#').split('&').find_map(|p| p.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

fn mean(xs: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = xs.into_iter().fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

/// The numbers a lesson step reports for one method, computed here from a
/// native run of the core (`alg1::run`) on the configuration the step
/// reports: final test achievement (mean, worst), tr Σ at k = 1 and at the
/// last iteration, the final offset (reaching: mean final |y|; excavation:
/// mean deepest cut), the sub-optimal demonstrations' share of the weight.
fn native_numbers(task: TaskKind, method: Method, config: &str) -> Value {
    let num = |key: &str| -> f64 {
        hash_value(config, key).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{key} in {config}"))
    };
    let mut scenario = task.scenario();
    // The step uses the task's default support-point noise, so the core's
    // own scenario is the app's.
    assert_eq!(num("sigma"), task.demonstration_noise(), "{config}");
    let mc = MethodConfig {
        iterations: num("K") as usize,
        episodes_per_iteration: num("E") as usize,
        temperature: num("beta"),
        policy: PolicyConfig { epochs: num("epochs") as usize, ..Default::default() },
        ..MethodConfig::for_task(&scenario.defaults)
    };
    let run = tawdi::alg1::run(&mut scenario, method, &mc, num("seed") as u64);
    let last = run.iterations.last().expect("an iteration");
    let final_offset = mean(run.last_tests.iter().map(|t| (task.info().headline.of)(t).expect("a finished test")));
    let sub_optimal_weight = tawdi::weighting::weight_share(
        &run.dataset.trajectories,
        &last.policy_weights,
        tawdi::DemonstratorRole::SubOptimal.name(),
    );
    serde_json::json!({
        "method": method.name(),
        "final_achievement": mean(last.test_achievements.iter().copied()),
        "worst_achievement": last.test_achievements.iter().copied().fold(f64::INFINITY, f64::min),
        "sigma_first": run.iterations.get(1).map_or(0.0, |r| r.sigma_trace),
        "sigma_last": last.sigma_trace,
        "final_offset": final_offset,
        "sub_optimal_weight": sub_optimal_weight,
    })
}

/// The page's numbers equal the native ones (to 1e-9 relative: the core is
/// bit-identical in the browser, the tolerance only covers this test's own
/// arithmetic).
fn assert_same_numbers(page: &Value, native: &Value, label: &str) {
    assert_eq!(page["method"], native["method"], "{label}");
    for key in
        ["final_achievement", "worst_achievement", "sigma_first", "sigma_last", "final_offset", "sub_optimal_weight"]
    {
        let (a, b) = (page[key].as_f64(), native[key].as_f64());
        let (Some(a), Some(b)) = (a, b) else { panic!("{label}: {key}: page {} native {}", page[key], native[key]) };
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-6), "{label}: {key}: page {a} native {b}");
    }
}

/// The lesson, as a student walks it: the first visit opens it at step (a);
/// each step's run is started (its link with `run=1`), waited for, and the
/// numbers the step reports are checked against the core's for the same
/// configuration computed natively here; its sentences quote them. The step
/// survives a reload. Screenshots: `lesson-a.png` … `lesson-e.png`.
#[test]
#[ignore = "needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver: run by `cargo xtask test`"]
fn lesson_walks_its_steps_and_reports_the_cores_numbers() {
    let started = Instant::now();
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    assert!(
        dist.join("index.html").is_file(),
        "no {}/index.html: run `cargo xtask demo --dist dist` first",
        dist.display()
    );
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let artefacts = env_path("TAWDI_ARTEFACTS", concat!(env!("CARGO_TARGET_TMPDIR"), "/e2e"));
    std::fs::create_dir_all(&artefacts).unwrap();
    let server = StaticServer::start(&dist).unwrap();
    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    let profile = std::env::temp_dir().join(format!("tawdi-e2e-lesson-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    let session = driver.session(&chromium.to_string_lossy(), 1400, 860, &profile).unwrap();

    // The first visit: the lesson is open at step (a), nothing runs.
    session.navigate(&server.url("index.html")).unwrap();
    let s = wait_for(&session, "the app's first frames", Duration::from_secs(120), |s| {
        s["app"] == "tawdi" && s["frames"].as_u64().unwrap_or(0) >= 2
    });
    assert_eq!(s["lesson"]["shown"], true, "{s}");
    assert_eq!(s["lesson"]["step"], 1, "{s}");
    assert_eq!(s["lesson"]["is_step_config"], true, "{s}");
    assert_eq!(s["status"], "ready", "{s}");

    let mut cache: Vec<(String, Value)> = Vec::new();
    for (i, expected) in LESSON.iter().enumerate() {
        let n = i + 1;
        let letter = ["a", "b", "c", "d", "e"][i];
        let t = Instant::now();
        let Some((task, methods)) = expected else {
            // The sandbox step: nothing is set or run.
            session.execute(&format!("location.hash = 'lesson={n}'; return null;")).unwrap();
            let s = wait_for(&session, "the sandbox step", Duration::from_secs(30), |s| s["lesson"]["step"] == n);
            assert!(s["lesson"]["config"].is_null(), "{s}");
            std::thread::sleep(Duration::from_secs(2));
            let shot = session.screenshot().unwrap();
            std::fs::write(artefacts.join(format!("lesson-{letter}.png")), &shot).unwrap();
            assert_scene_drawn(&shot, &format!("lesson {letter}"));
            continue;
        };
        // The teacher's link to the step, with run=1 (the button does the
        // same); fast-forward so that the test does not wait for the
        // watchable speed.
        session.execute(&format!("location.hash = 'lesson={n}&run=1&ff=1'; return null;")).unwrap();
        // The step's configuration is on the page as soon as the step is
        // open: the native check runs on this machine's other core while the
        // browser runs the step (serially it added 77 s to the walk).
        let open = wait_for(&session, &format!("step {letter} to open"), Duration::from_secs(60), |s| {
            s["lesson"]["step"] == n && s["lesson"]["config"].is_string()
        });
        let config = open["lesson"]["config"].as_str().expect("the step's configuration").to_string();
        let missing: Vec<Method> = methods
            .iter()
            .copied()
            .filter(|m| !cache.iter().any(|(k, _)| *k == format!("{}:{config}", m.name())))
            .collect();
        let native_task = *task;
        let native_config = config.clone();
        let native = std::thread::spawn(move || {
            let t = Instant::now();
            let numbers: Vec<(Method, Value)> =
                missing.into_iter().map(|m| (m, native_numbers(native_task, m, &native_config))).collect();
            (numbers, t.elapsed().as_secs_f64())
        });
        let s = wait_for(&session, &format!("step {letter} to finish"), Duration::from_secs(1800), |s| {
            s["lesson"]["step"] == n && s["lesson"]["numbers"].is_array()
        });
        let browser_s = t.elapsed().as_secs_f64();
        assert_eq!(s["task"], task.name(), "{s}");
        assert_eq!(s["method"], methods.last().unwrap().name(), "{s}");
        assert_eq!(s["lesson"]["config"].as_str(), Some(config.as_str()), "{s}");
        let page = s["lesson"]["numbers"].as_array().unwrap();
        assert_eq!(page.len(), methods.len(), "{s}");
        let shot = session.screenshot().unwrap();
        std::fs::write(artefacts.join(format!("lesson-{letter}.png")), &shot).unwrap();
        assert_scene_drawn(&shot, &format!("lesson {letter}"));

        let t_wait = Instant::now();
        let (computed, native_s) = native.join().expect("the native check");
        let waited_s = t_wait.elapsed().as_secs_f64();
        for (m, v) in computed {
            cache.push((format!("{}:{config}", m.name()), v));
        }
        for (page_numbers, method) in page.iter().zip(methods.iter()) {
            let key = format!("{}:{config}", method.name());
            let native = &cache.iter().find(|(k, _)| *k == key).expect("computed above").1;
            assert_same_numbers(page_numbers, native, &format!("step {letter} {}", method.name()));
        }
        // The sentences quote the run's own numbers.
        let verdict: Vec<String> =
            s["lesson"]["verdict"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
        let me = page.last().unwrap();
        let quoted = match task {
            TaskKind::Reaching => format!("{:.2} m from the goal", -me["final_achievement"].as_f64().unwrap()),
            TaskKind::Excavation => format!("TAW-DI {:.0} kg", me["final_achievement"].as_f64().unwrap()),
            other => panic!("the lesson has no step on {other}"),
        };
        // Step (c) gives TAW-DI's distance to the millimetre.
        let quoted =
            if i == 2 { format!("{:.3} m from the goal", -me["final_achievement"].as_f64().unwrap()) } else { quoted };
        assert!(verdict.iter().any(|l| l.contains(&quoted)), "step {letter}: {verdict:?} should quote {quoted:?}");
        println!(
            "lesson {letter}: {:.1} s in the browser, native check {:.1} s beside it (then waited {:.1} s for it); {}\n  {}",
            browser_s,
            native_s,
            waited_s,
            config,
            verdict.join("\n  ")
        );

        // The step survives a reload (eframe's storage, localStorage): the
        // page opened without a hash comes back at this step.
        if i == 1 {
            session.navigate(&server.url("index.html")).unwrap();
            let s = wait_for(&session, "the reloaded page", Duration::from_secs(120), |s| {
                s["app"] == "tawdi" && s["frames"].as_u64().unwrap_or(0) >= 2
            });
            assert_eq!(s["lesson"]["shown"], true, "{s}");
            assert_eq!(s["lesson"]["step"], n, "the lesson step after a reload: {s}");
        }
    }
    println!("lesson: the whole walk took {:.0} s", started.elapsed().as_secs_f64());
    drop(session);
    let _ = std::fs::remove_dir_all(&profile);
}

/// Copy the directory `from` into `to`, recursively.
fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// Pixels of `rgb` (±24 per channel: the light dashed lines are
/// anti-aliased) at or below row `top` and right of column `left` of a
/// screenshot: where the Results view draws its plots.
fn colour_count(png_bytes: &[u8], rgb: [u8; 3], left: usize, top: usize) -> usize {
    let (w, _, pixels) = decode_png(png_bytes);
    let near = |p: &[u8; 3]| p.iter().zip(rgb).all(|(a, b)| (i16::from(*a) - i16::from(b)).abs() <= 24);
    pixels.iter().enumerate().filter(|(i, p)| i % w >= left && i / w >= top && near(p)).count()
}

/// A student opens a committed reproduction by its link,
/// `index.html#results=<path>`: the page shows its task, methods and seeds,
/// the findings equal the ones computed here from the same file with
/// `tawdi_research::findings`, and the plots are drawn (each method's
/// colour in the plot area of the screenshot). Then a foreign JSON (a
/// sigma.json) and a URL of another site are refused with a message while
/// the reproduction stays shown. Screenshot: `results-view.png`.
#[test]
#[ignore = "needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver: run by `cargo xtask test`"]
fn a_committed_reproduction_opens_by_link_with_its_findings_and_plots() {
    let started = Instant::now();
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    assert!(
        dist.join("index.html").is_file(),
        "no {}/index.html: run `cargo xtask demo --dist dist` first",
        dist.display()
    );
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let artefacts = env_path("TAWDI_ARTEFACTS", concat!(env!("CARGO_TARGET_TMPDIR"), "/e2e"));
    std::fs::create_dir_all(&artefacts).unwrap();

    // The site: the bundle as `cargo xtask demo --dist` writes it, with the
    // committed reproductions under results/, and a file put there by mistake.
    let site = std::env::temp_dir().join(format!("tawdi-e2e-results-site-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&site);
    copy_dir(&dist, &site);
    let json = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/results/excavation/results.json"))
        .unwrap();
    let published = std::fs::read_to_string(site.join("results/excavation/results.json"));
    assert_eq!(published.ok().as_ref(), Some(&json), "the bundle carries the committed reproduction");
    let sigma = r#"{ "format": "tawdi-sigma", "iteration": 1, "sigma": [[0.01, 0.0], [0.0, 0.02]], "trace": 0.03 }"#;
    std::fs::write(site.join("sigma.json"), sigma).unwrap();

    // What the page must show, computed natively from the same file.
    let results: tawdi::experiment::Results = serde_json::from_str(&json).unwrap();
    let findings = serde_json::to_value(tawdi_research::findings(&results)).unwrap();
    let methods: Vec<Method> = Method::ALL.into_iter().filter(|m| results.method(*m).is_some()).collect();
    let names: Vec<&str> = methods.iter().map(|m| m.name()).collect();
    let disturbed: Vec<&str> = methods.iter().filter(|m| m.injects_disturbance()).map(|m| m.name()).collect();

    let server = StaticServer::start(&site).unwrap();
    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    let profile = std::env::temp_dir().join(format!("tawdi-e2e-results-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    let session = driver.session(&chromium.to_string_lossy(), 1400, 860, &profile).unwrap();
    session.navigate(&server.url("index.html#results=results/excavation/results.json")).unwrap();
    let s = wait_for(&session, "the reproduction to be shown", Duration::from_secs(120), |s| {
        s["results"]["task"].is_string() && s["frames"].as_u64().unwrap_or(0) >= 3
    });
    let shown = &s["results"];
    println!(
        "results: shown after {:.1} s: {} from {}",
        started.elapsed().as_secs_f64(),
        shown["task"],
        shown["source"]
    );
    assert_eq!(shown["source"], "results/excavation/results.json", "{shown}");
    assert_eq!(shown["task"], results.task);
    assert_eq!(shown["seeds"], results.seeds.len());
    assert_eq!(shown["iterations"], results.iterations);
    assert_eq!(shown["methods"], serde_json::json!(names));
    assert_eq!(shown["findings"], findings, "the page's findings are the CLI's");
    assert!(s["results_error"].is_null(), "{s}");
    let plots = shown["plots"].as_array().unwrap();
    let curve_methods = |p: &Value| -> Vec<String> {
        p["curves"].as_array().unwrap().iter().map(|c| c["method"].as_str().unwrap().to_string()).collect()
    };
    assert_eq!(
        (plots[0]["id"].as_str(), curve_methods(&plots[0])),
        (Some("achievement"), names.iter().map(|n| n.to_string()).collect())
    );
    assert_eq!(
        (plots[1]["id"].as_str(), curve_methods(&plots[1])),
        (Some("disturbance"), disturbed.iter().map(|n| n.to_string()).collect())
    );
    for c in plots[..2].iter().flat_map(|p| p["curves"].as_array().unwrap()) {
        assert_eq!((c["points"].as_u64(), c["band"].as_bool()), (Some(results.iterations as u64), Some(true)), "{c}");
    }
    // What the runs recorded (issue 30): the raw estimate of the disturbed
    // methods and the sub-optimal share of the weighing ones, means without a band.
    let weighing: Vec<&str> =
        methods.iter().filter(|m| m.selection() != tawdi::alg1::Selection::Uniform).map(|m| m.name()).collect();
    assert_eq!(
        (plots[2]["id"].as_str(), curve_methods(&plots[2])),
        (Some("raw-estimate"), disturbed.iter().map(|n| n.to_string()).collect())
    );
    assert_eq!(
        (plots[3]["id"].as_str(), curve_methods(&plots[3])),
        (Some("sub-optimal-share"), weighing.iter().map(|n| n.to_string()).collect())
    );
    for c in plots[2..].iter().flat_map(|p| p["curves"].as_array().unwrap()) {
        let points = c["points"].as_u64().unwrap_or(0);
        assert!(points > 0 && points <= results.iterations as u64 && c["band"] == false, "{c}");
    }
    let references: Vec<&str> = results.demonstrators.keys().map(String::as_str).collect();
    assert_eq!(plots[0]["references"], serde_json::json!(references));
    let verdicts: Vec<String> = findings
        .as_array()
        .unwrap()
        .iter()
        .map(|f| format!("{} → {}", f["claim"].as_str().unwrap(), f["verdict"]))
        .collect();
    println!("results: findings on the page = native:\n  {}", verdicts.join("\n  "));
    let hash = session.execute("return location.hash;").unwrap();
    assert!(hash.as_str().is_some_and(|h| h.contains("results=results/excavation/results.json")), "hash {hash}");

    // The plots are drawn: every method's colour in the plot area (right of
    // the side panel, below the legend).
    std::thread::sleep(Duration::from_secs(1));
    let shot = session.screenshot().unwrap();
    std::fs::write(artefacts.join("results-view.png"), &shot).unwrap();
    let counts: Vec<(Method, usize)> =
        methods.iter().map(|m| (*m, colour_count(&shot, tawdi::palette::of(*m).rgb, 520, 160))).collect();
    println!(
        "results: pixels of each method's colour in the plot area: {}",
        counts.iter().map(|(m, n)| format!("{} {n}", m.name())).collect::<Vec<_>>().join(", ")
    );
    for (m, n) in &counts {
        assert!(*n >= 30, "{}: only {n} pixels of its colour in the plot area: is its curve drawn?", m.name());
    }

    // A foreign JSON by URL: a message, the reproduction stays.
    session.execute("location.hash = 'results=sigma.json'; return null;").unwrap();
    let s = wait_for(&session, "the sigma.json to be refused", Duration::from_secs(60), |s| {
        s["results_error"].as_str().is_some_and(|e| e.contains("sigma.json"))
    });
    let error = s["results_error"].as_str().unwrap();
    println!("results: refused: {error}");
    assert_eq!(
        error,
        "sigma.json was not opened: it is a sigma.json (a disturbance Σ), not a results.json of `tawdi reproduce`; the results shown stay."
    );
    assert_eq!(s["message"], error);
    assert_eq!(s["results"]["source"], "results/excavation/results.json", "{s}");
    assert_eq!(s["results"]["findings"], findings);
    // Another site: refused without a fetch.
    session.execute("location.hash = 'results=https://example.com/results.json'; return null;").unwrap();
    let s = wait_for(&session, "the other site to be refused", Duration::from_secs(30), |s| {
        s["results_error"].as_str().is_some_and(|e| e.contains("example.com"))
    });
    assert!(s["results_error"].as_str().unwrap().contains("is on another site"), "{s}");
    assert_eq!(s["results"]["source"], "results/excavation/results.json", "{s}");
    println!("results: the whole check took {:.0} s", started.elapsed().as_secs_f64());
    drop(session);
    let _ = std::fs::remove_dir_all(&profile);
    let _ = std::fs::remove_dir_all(&site);
}

/// The calling thread's on-CPU time in seconds (Linux), if available.
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// The `q` quantile (nearest rank) of `xs`.
fn quantile(xs: &[f64], q: f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One whole run in the page: wall time, frame rates and the app's own
/// frame statistics at its end.
struct PageRun {
    wall: f64,
    last: Value,
    fps_median: f64,
    fps_p5: f64,
    windows: usize,
    frames: u64,
    load_before: String,
    load_after: String,
}

/// One whole TAW-DI excavation run in a fresh page opened at `#{start}`
/// (which may set `workers=N`), in fast-forward as a student would press it.
fn whole_page_run(driver: &ChromeDriver, chromium: &str, server: &StaticServer, start: &str) -> PageRun {
    let profile = std::env::temp_dir().join(format!(
        "tawdi-e2e-whole-run-{}-{}",
        std::process::id(),
        start.replace(['=', '&'], "-")
    ));
    let _ = std::fs::remove_dir_all(&profile);
    let session = driver.session(chromium, 1400, 860, &profile).unwrap();
    let load = || std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim().to_string();
    session.navigate(&server.url(&format!("index.html#{start}"))).unwrap();
    wait_for(&session, "the app's first frames", Duration::from_secs(120), |s| {
        s["app"] == "tawdi" && s["frames"].as_u64().unwrap_or(0) >= 2
    });
    let load_before = load();
    let hash = "task=excavation&method=taw-di&compare=0&run=1&ff=1";
    session.execute(&format!("location.hash = '{hash}'; return null;")).unwrap();
    let t0 = Instant::now();
    let timeout = Duration::from_secs(15 * 60);
    let mut samples: Vec<(f64, u64)> = Vec::new();
    let last = loop {
        let s = status(&session);
        if let Some(err) = s.get("error") {
            panic!("the app reported an error during the run: {err}");
        }
        assert!(s["run_error"].is_null(), "the run stopped: {s}");
        let now = t0.elapsed().as_secs_f64();
        if let Some(f) = s["frames"].as_u64() {
            samples.push((now, f));
        }
        if s["status"] == "finished" {
            break s;
        }
        assert!(t0.elapsed() < timeout, "the run did not finish within {timeout:?}; last status {s}");
        std::thread::sleep(Duration::from_millis(250));
    };
    let wall = t0.elapsed().as_secs_f64();
    let load_after = load();
    assert_eq!((last["task"].as_str(), last["method"].as_str()), (Some("excavation"), Some("TAW-DI")), "{last}");
    // Frames per second in windows of at least one second.
    let mut fps = Vec::new();
    let mut from = samples.first().copied().unwrap_or((0.0, 0));
    for &(t, f) in &samples {
        if t - from.0 >= 1.0 {
            fps.push((f - from.1) as f64 / (t - from.0));
            from = (t, f);
        }
    }
    let frames = samples.last().map_or(0, |s| s.1) - samples.first().map_or(0, |s| s.1);
    drop(session);
    let _ = std::fs::remove_dir_all(&profile);
    PageRun {
        wall,
        last,
        fps_median: quantile(&fps, 0.5),
        fps_p5: quantile(&fps, 0.05),
        windows: fps.len(),
        frames,
        load_before,
        load_after,
    }
}

/// One whole TAW-DI excavation run at the page's default settings (K = 10,
/// E = 2, 100 epochs, the task's β, σ and tests per iteration, seed 1:
/// `RunConfig::for_task`, which is the native protocol's
/// `MethodConfig::for_task`), four ways in one bench, one after the other:
/// in the page on its default Web Workers (one per core), in the page in
/// the frame (`#workers=0`, the fallback), in the page on one worker fewer
/// (`#workers=N`: a core kept for the UI thread) and natively on one
/// thread in this process. Prints (does
/// not assert a time) each wall time, the frame rates over the run (the
/// test counts the page's frames each second), the UI thread's own work per
/// frame from the app's frame statistics (median and 95th percentile, over
/// the run and over the frames while a policy trained) and the ratios.
/// Asserts only that each page's last test achievement is the native run's.
#[test]
#[ignore = "a benchmark: needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver; run by `cargo xtask bench browser`"]
fn whole_excavation_run_wall_time_and_fps() {
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    assert!(
        dist.join("index.html").is_file(),
        "no {}/index.html: run `cargo xtask demo --dist dist` first",
        dist.display()
    );
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let server = StaticServer::start(&dist).unwrap();
    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    let chromium = chromium.to_string_lossy();
    let workers = whole_page_run(&driver, &chromium, &server, "task=excavation");
    let default_workers = workers.last["workers"].as_u64().unwrap_or(1);
    let fewer = default_workers.saturating_sub(1).max(1);
    println!("on workers: {:.1} s wall; the workers' traffic: {}", workers.wall, workers.last["worker_stats"]);
    let runs = [
        ("workers", workers),
        ("in the frame", whole_page_run(&driver, &chromium, &server, "task=excavation&workers=0")),
        // One worker fewer than the cores where the default takes them all
        // (#workers=N asks for exactly N): what the core kept for the UI
        // thread would cost.
        ("one worker fewer", whole_page_run(&driver, &chromium, &server, &format!("task=excavation&workers={fewer}"))),
    ];
    let ms = |v: &Value| v.as_f64().map_or("n/a".to_string(), |x| format!("{x:.1} ms"));
    for (name, r) in &runs {
        let last = &r.last;
        println!(
            "browser whole run, {name} ({} workers): {:.1} s wall (±0.25 s polling), {} iterations, {} trajectories; \
             fps over the run: median {:.1}, 5th percentile {:.1} ({} one-second windows, {} frames, mean {:.1}); \
             the UI thread's own work per frame over its last {} frames: median {}, 95th percentile {} (compute median {}); \
             while a policy trained: median {}, 95th percentile {}; load average before {}, after {}",
            last["workers"],
            r.wall,
            last["iterations"],
            last["trajectories"],
            r.fps_median,
            r.fps_p5,
            r.windows,
            r.frames,
            r.frames as f64 / r.wall,
            last["run_frames"],
            ms(&last["work_ms_median"]),
            ms(&last["work_ms_p95"]),
            ms(&last["compute_ms_median"]),
            ms(&last["training_work_ms_median"]),
            ms(&last["training_work_ms_p95"]),
            r.load_before,
            r.load_after,
        );
        println!("  {name}: the workers' traffic {}", last["worker_stats"]);
    }

    // The same run natively: the page's defaults are the protocol's.
    let task = TaskKind::Excavation;
    let mut scenario = task.scenario();
    let mc = MethodConfig::for_task(&scenario.defaults);
    assert_eq!((mc.iterations, mc.episodes_per_iteration, mc.policy.epochs), (10, 2, 100));
    let load_native = std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim().to_string();
    let c0 = thread_cpu_s();
    let n0 = Instant::now();
    let run = tawdi::alg1::run(&mut scenario, Method::TawDi, &mc, 1);
    let native_wall = n0.elapsed().as_secs_f64();
    let native_cpu = c0.zip(thread_cpu_s()).map(|(a, b)| b - a);
    let last_native = run.iterations.last().expect("an iteration");
    let native_achievement = mean(last_native.test_achievements.iter().copied());
    println!(
        "native whole run (same configuration, seed 1, one thread; this test binary built {}): {native_wall:.1} s wall, {} on-CPU; \
         load average before {load_native}",
        if cfg!(debug_assertions) {
            "in the dev profile (core at opt-level 1): use --release to compare"
        } else {
            "with --release"
        },
        native_cpu.map_or("n/a".to_string(), |c| format!("{c:.1} s")),
    );
    println!(
        "browser / native wall: workers {:.2}, in the frame {:.2}, one worker fewer {:.2}; in the frame / workers {:.2}",
        runs[0].1.wall / native_wall,
        runs[1].1.wall / native_wall,
        runs[2].1.wall / native_wall,
        runs[1].1.wall / runs[0].1.wall,
    );
    if let Ok(path) = std::env::var("TAWDI_BROWSER_BENCH_MD") {
        let f = |v: &Value| v.as_f64().map_or("n/a".to_string(), |x| format!("{x:.1}"));
        let mut md = format!(
            "# The browser bench: one whole TAW-DI excavation run\n\n\
             Generated by `cargo xtask bench browser` (`tests/tests/e2e_page.rs`, \
             `whole_excavation_run_wall_time_and_fps`) at {}; regenerate, do not edit. The page's \
             default excavation settings (K = 10, E = 2, 100 epochs, 10 tests per iteration, seed 1) \
             in fast-forward, in headless Chromium (software WebGL, 1400×860) on this machine ({} \
             cores), one run after the other; then the same run natively on one thread (test binary \
             built {}). The page's last test achievement equals the native run's in every page run (asserted).\n\n\
             | | workers | wall (s) | × native | fps median (p5) | UI work per frame p50 / p95 (ms) | while training p50 / p95 (ms) | load before → after |\n\
             |---|---|---|---|---|---|---|---|\n",
            std::env::var("TAWDI_BENCH_DATE").unwrap_or_else(|_| "an unrecorded date".into()),
            std::thread::available_parallelism().map_or(0, usize::from),
            if cfg!(debug_assertions) { "in the dev profile" } else { "with --release" },
        );
        for (name, r) in &runs {
            let l = &r.last;
            md.push_str(&format!(
                "| page, {name} | {} | {:.1} | {:.2} | {:.1} ({:.1}) | {} / {} | {} / {} | {} → {} |\n",
                l["workers"],
                r.wall,
                r.wall / native_wall,
                r.fps_median,
                r.fps_p5,
                f(&l["work_ms_median"]),
                f(&l["work_ms_p95"]),
                f(&l["training_work_ms_median"]),
                f(&l["training_work_ms_p95"]),
                r.load_before.split_whitespace().next().unwrap_or("?"),
                r.load_after.split_whitespace().next().unwrap_or("?"),
            ));
        }
        md.push_str(&format!(
            "| native, one thread | — | {native_wall:.1} | 1.00 | — | — | — | {} |\n\n\
             In the frame / on workers: {:.2}×. \"UI work per frame\" is the app's own code in a frame \
             of the run (filing the workers' answers, the scene's replay, the layout; not the \
             browser's painting), over the app's last 2000 frames; \"while training\" the same over \
             the frames while a policy was being trained.\n\n\
             Where the workers' time went (the page's `worker_stats`, seconds summed over the \
             workers): *busy* is from a request's sending to its answer's reading on the UI \
             thread; the workers' own clocks split it into the episodes, the updates (training π \
             and estimating Σ) and reading and writing the JSON; the rest of *busy* is the \
             messages' passage and the wait for the UI thread to take the answer. *Idle* is a \
             worker's wait between an answer and its next request.\n\n\
             | | workers | busy | episodes | updates | worker JSON | rest of busy | UI JSON write / read | idle | MB sent / received |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
            load_native.split_whitespace().next().unwrap_or("?"),
            runs[1].1.wall / runs[0].1.wall,
        ));
        for (name, r) in &runs {
            let p = &r.last["worker_stats"]["pool"];
            let g = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
            if p.is_null() {
                continue;
            }
            let w = &p["worker"];
            let own = g(&w["episode_s"]) + g(&w["update_s"]) + g(&w["read_s"]) + g(&w["write_s"]);
            md.push_str(&format!(
                "| page, {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} / {:.1} | {:.1} | {:.1} / {:.1} |\n",
                r.last["workers"],
                g(&p["busy_s"]),
                g(&w["episode_s"]),
                g(&w["update_s"]),
                g(&w["read_s"]) + g(&w["write_s"]),
                g(&p["busy_s"]) - own,
                g(&p["ui_write_s"]),
                g(&p["ui_read_s"]),
                g(&p["idle_s"]),
                g(&p["bytes_sent"]) / 1e6,
                g(&p["bytes_received"]) / 1e6,
            ));
        }
        std::fs::write(&path, md).unwrap_or_else(|e| panic!("writing {path}: {e}"));
        println!("wrote {path}");
    }
    for (name, r) in &runs {
        assert_eq!(r.last["iterations"].as_u64(), Some(mc.iterations as u64), "{name}: {}", r.last);
        let page_achievement = r.last["last_test_achievement"].as_f64().expect("the page's last test achievement");
        assert!(
            (page_achievement - native_achievement).abs() <= 1e-9 * native_achievement.abs().max(1e-6),
            "{name}: the page's last test achievement {page_achievement} is not the native run's {native_achievement}"
        );
    }
    assert!(runs[0].1.last["workers"].as_u64().unwrap_or(0) >= 1, "{}", runs[0].1.last);
    assert_eq!(runs[1].1.last["workers"].as_u64(), Some(0), "{}", runs[1].1.last);
    assert_eq!(runs[2].1.last["workers"].as_u64(), Some(fewer), "{}", runs[2].1.last);
}

/// Where no worker can start (here: a page that names no module script for
/// them, its `<link rel=modulepreload>` removed), the page says so, runs in
/// the frame and gets the same numbers: a short reaching run in
/// fast-forward, checked against the core's run natively; and `#workers=0`
/// asks for the frame on the page as it is.
#[test]
#[ignore = "needs the bundle in dist/ (cargo xtask demo --dist dist) and chromedriver: run by `cargo xtask test`"]
fn without_workers_the_page_runs_in_the_frame_says_so_and_gets_the_same_numbers() {
    let dist = env_path("TAWDI_DIST", concat!(env!("CARGO_MANIFEST_DIR"), "/../dist"));
    let chromium = env_path("CHROMIUM", "/usr/bin/chromium");
    let chromedriver = env_path("CHROMEDRIVER", "/usr/bin/chromedriver");
    let site = std::env::temp_dir().join(format!("tawdi-e2e-no-workers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&site);
    copy_dir(&dist, &site);
    let index = std::fs::read_to_string(site.join("index.html")).unwrap();
    let start = index.find("<link rel=\"modulepreload\"").expect("the bundle's page preloads its module script");
    let end = start + index[start..].find('>').unwrap() + 1;
    std::fs::write(site.join("index.html"), format!("{}{}", &index[..start], &index[end..])).unwrap();

    let task = TaskKind::Reaching;
    let mut scenario = task.scenario();
    let mc = MethodConfig {
        iterations: 2,
        episodes_per_iteration: 2,
        policy: PolicyConfig { epochs: 5, ..Default::default() },
        ..MethodConfig::for_task(&scenario.defaults)
    };
    let native = tawdi::alg1::run(&mut scenario, Method::TawDi, &mc, 4);
    let native_achievement = mean(native.iterations.last().unwrap().test_achievements.iter().copied());

    let driver = ChromeDriver::start(&chromedriver.to_string_lossy()).unwrap();
    for (dir, extra, reason) in [(&site, "", "no module script"), (&dist, "&workers=0", "workers=0")] {
        let server = StaticServer::start(dir).unwrap();
        let profile = std::env::temp_dir().join(format!("tawdi-e2e-no-workers-profile-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&profile);
        let session = driver.session(&chromium.to_string_lossy(), 1400, 860, &profile).unwrap();
        let hash = format!("task=reaching&method=taw-di&K=2&E=2&epochs=5&seed=4&compare=0&run=1&ff=1{extra}");
        session.navigate(&server.url(&format!("index.html#{hash}"))).unwrap();
        let last = wait_for(&session, "the run in the frame to finish", Duration::from_secs(300), |s| {
            s["status"] == "finished"
        });
        assert_eq!(last["workers"].as_u64(), Some(0), "{reason}: {last}");
        if extra.is_empty() {
            let message = last["message"].as_str().unwrap_or_default();
            assert!(
                message.contains("No workers here"),
                "{reason}: the page does not say it runs in the frame: {last}"
            );
        }
        let page = last["last_test_achievement"].as_f64().expect("a last test achievement");
        assert!(
            (page - native_achievement).abs() <= 1e-9 * native_achievement.abs().max(1e-6),
            "{reason}: page {page}, native {native_achievement}"
        );
        println!(
            "{reason}: in the frame, finished with the native run's achievement {page}; notice {:?}",
            last["message"]
        );
        drop(session);
        let _ = std::fs::remove_dir_all(&profile);
    }
    let _ = std::fs::remove_dir_all(&site);
}
