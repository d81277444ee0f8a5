//! Issue 10, part A: every input from outside ends in a clear error, never a
//! panic, a hang or a lost file. Each test runs the real `tawdi` binary
//! with a deadline (a hang is a failure, the child is killed), or the
//! library on crafted files. Sockets: 127.0.0.1 only.

#[path = "../../native-bridge/tests/common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::dataset::{EpisodeFooter, EpisodeHeader, Rollout, Trajectory, trajectory_to_jsonl};

const TAWDI: &str = env!("CARGO_BIN_EXE_tawdi");

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Run {
    fn failed_cleanly(&self) -> bool {
        self.code.is_some_and(|c| c != 0 && c != 101) && !self.stderr.contains("panicked")
    }
}

/// Run `tawdi args…` (through `sh -c` when `shell_prefix` is given), with
/// a deadline: a command still running after `secs` is killed and the test
/// fails ("hangs").
fn run_with(args: &[&str], secs: u64, shell_prefix: Option<&str>) -> Run {
    let dir = common::scratch(&format!("run-{}", std::thread::current().name().unwrap_or("t").replace("::", "-")));
    let (out_p, err_p) = (dir.join("stdout"), dir.join("stderr"));
    let mut cmd = match shell_prefix {
        None => {
            let mut c = Command::new(TAWDI);
            c.args(args);
            c
        }
        Some(prefix) => {
            let quoted: Vec<String> = args.iter().map(|a| format!("'{}'", a.replace('\'', "'\\''"))).collect();
            let mut c = Command::new("sh");
            c.arg("-c").arg(format!("{prefix}; exec '{TAWDI}' {}", quoted.join(" ")));
            c
        }
    };
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_p).unwrap())
        .stderr(std::fs::File::create(&err_p).unwrap())
        .spawn()
        .expect("tawdi starts");
    let until = Instant::now() + Duration::from_secs(secs);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`tawdi {}` hangs (killed after {secs} s)", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let r = Run {
        code: status.code(),
        stdout: std::fs::read_to_string(&out_p).unwrap_or_default(),
        stderr: std::fs::read_to_string(&err_p).unwrap_or_default(),
    };
    let _ = std::fs::remove_dir_all(&dir);
    r
}

fn run(args: &[&str], secs: u64) -> Run {
    run_with(args, secs, None)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A reaching episode (2 observations, 2 actions) with `steps` steps.
fn episode(steps: usize, sigma: Vec<Vec<f64>>) -> Trajectory {
    let mut h = EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2);
    h.sigma = sigma;
    let mut tau = Trajectory::new(h);
    for t in 0..steps {
        let x = t as f32 * 0.01;
        tau.push(&[x, -x], &[0.5, 0.25], &[0.55, 0.2], 0);
    }
    tau.footer = EpisodeFooter { steps, achievement: -0.5, extra: Default::default() };
    tau
}

fn write_episode(dir: &Path, name: &str, tau: &Trajectory) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, trajectory_to_jsonl(tau).unwrap()).unwrap();
    p
}

#[test]
fn bad_numbers_on_the_command_line_are_usage_errors_not_panics_or_hangs() {
    let max = u64::MAX.to_string();
    let cases: Vec<Vec<&str>> = vec![
        vec!["record", "--answer-timeout-ms", "NaN"],
        vec!["record", "--answer-timeout-ms=-1"],
        vec!["record", "--answer-timeout-ms", "1e30"],
        vec!["record", "--rate-hz", "0"],
        vec!["record", "--rate-hz", "NaN"],
        vec!["record", "--rate-hz=-5"],
        vec!["record", "--rate-hz", "1e12"],
        vec!["record", "--episodes", "0"],
        vec!["record", "--first-episode", &max],
        vec!["record", "--iteration", &max],
        vec!["record", "--mocap-rate-hz", "inf"],
        vec!["deploy", "--policy", "x", "--rate-hz", "0"],
        vec!["deploy", "--policy", "x", "--episodes", &max],
        vec!["teleop", "--speed", "NaN"],
        vec!["teleop", "--episodes", "0"],
        vec!["teleop", "--speed=-1"],
        vec!["replay", "x.jsonl", "--rate-hz=-5"],
        vec!["train", "--epochs", &max],
        vec!["train", "--epochs", "0"],
        vec!["export", "x.jsonl", "--dt", "0"],
        vec!["export", "x.jsonl", "--dt", "NaN"],
        vec!["emulate", "--command-timeout-ms", "1e30"],
        vec!["emulate", "--delay-ms", "1e30"],
        vec!["emulate", "--jitter-ms", "inf"],
        vec!["emulate", "--drop-rate", "2"],
        vec!["emulate", "--rate-hz", "0"],
        vec!["emulate", "--duration-s", "NaN"],
        vec!["reproduce", "--iterations", "0"],
        vec!["reproduce", "--iterations", "100000000"],
        vec!["reproduce", "--iterations", "1e8"],
        vec!["reproduce", "--seeds", "18446744073709551615"],
        vec!["reproduce", "--seeds", "0"],
        vec!["reproduce", "--epochs", &max],
        vec!["reproduce", "--episodes", "0"],
        vec!["reproduce", "--tests", "0"],
        vec!["reproduce", "--threads", "0"],
        vec!["reproduce", "--temperature", "inf"],
        vec!["reproduce", "--disturbance-scale", "NaN"],
    ];
    for args in &cases {
        let r = run(args, 30);
        assert_eq!(r.code, Some(2), "{args:?} must be a usage error: {}", r.stderr);
        assert!(r.stderr.contains("invalid value"), "{args:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{args:?}: {}", r.stderr);
    }
    // The error says why the bound is there.
    let r = run(&["record", "--rate-hz", "1e12"], 30);
    assert!(r.stderr.contains("1 ms"), "{}", r.stderr);
}

#[test]
fn reproduce_refuses_a_seed_range_that_would_wrap() {
    let out = common::scratch("wrap");
    let max = u64::MAX.to_string();
    let r = run(&["reproduce", "--first-seed", &max, "--seeds", "2", "--out", s(&out)], 30);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("largest seed"), "{}", r.stderr);
    assert!(!out.join("results.json").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_zero_rate_in_the_config_file_is_refused_too() {
    let dir = common::scratch("cfgrate");
    let cfg = dir.join("bridge.toml");
    std::fs::write(&cfg, "rate_hz = 0.0\nrobot = \"127.0.0.1:9\"\n").unwrap();
    let r = run(&["record", "--config", s(&cfg), "--out", s(&dir.join("eps"))], 30);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("rate_hz"), "{}", r.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_refuses_a_huge_or_ragged_sigma_file_without_hanging() {
    let dir = common::scratch("sigmafile");
    for (name, sigma, expect) in [
        ("huge", "[[1e308,0],[0,1e308]]", "exceeds the cap"),
        ("ragged", "[[0.1,0],[0]]", "not square"),
        ("asym", "[[0.1,0.05],[0.0,0.1]]", "not symmetric"),
        ("indefinite", "[[0.1,0.3],[0.3,0.1]]", "positive semi-definite"),
        ("wrongdim", "[[0.1]]", "expected 2×2"),
        ("abovecap", "[[0.4,0],[0,0.4]]", "exceeds the cap"),
    ] {
        let p = dir.join(format!("{name}.json"));
        std::fs::write(&p, format!(r#"{{"format":"tawdi-sigma","iteration":0,"sigma":{sigma},"trace":0}}"#)).unwrap();
        // Reaching: 2 actions, cap 0.5 (the safety default). Nothing listens
        // on the robot address: the Σ must be refused before connecting.
        let r = run(
            &["record", "--task", "reaching", "--robot", "127.0.0.1:9", "--sigma", s(&p), "--out", s(&dir.join("e"))],
            30,
        );
        assert!(r.failed_cleanly(), "{name}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains(expect), "{name}: {}", r.stderr);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_refuses_a_huge_sigma_in_an_episode_header_without_hanging() {
    let dir = common::scratch("sigmaheader");
    let eps = dir.join("episodes");
    write_episode(&eps, "k00_e000_optimal.jsonl", &episode(5, vec![vec![1e308, 0.0], vec![0.0, 1e308]]));
    let r = run(&["train", "--episodes", s(&eps), "--out", s(&dir.join("model")), "--epochs", "2"], 60);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("exceeds the cap"), "{}", r.stderr);
    assert!(!dir.join("model").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_refuses_step_values_beyond_f32_instead_of_panicking() {
    let dir = common::scratch("f32");
    let eps = dir.join("episodes");
    let p = write_episode(&eps, "k00_e000_optimal.jsonl", &episode(5, vec![vec![0.0; 2]; 2]));
    let text = std::fs::read_to_string(&p).unwrap().replacen("0.55", "1e39", 1);
    std::fs::write(&p, text).unwrap();
    let r = run(&["train", "--episodes", s(&eps), "--out", s(&dir.join("model")), "--epochs", "2"], 60);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("non-finite value in executed"), "{}", r.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_without_a_policy_fails_and_leaves_the_old_outputs_alone() {
    let dir = common::scratch("nopolicy");
    let eps = dir.join("episodes");
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    std::fs::write(model.join("policy.safetensors"), b"the old policy").unwrap();
    // Zero steps: nothing to train on (the loss would be NaN).
    write_episode(&eps, "k00_e000_optimal.jsonl", &episode(0, vec![vec![0.0; 2]; 2]));
    write_episode(&eps, "k00_e001_sub_optimal.jsonl", &episode(0, vec![vec![0.0; 2]; 2]));
    let r = run(&["train", "--episodes", s(&eps), "--out", s(&model), "--epochs", "2"], 60);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("nothing was written"), "{}", r.stderr);
    let names: Vec<_> = std::fs::read_dir(&model).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("policy.safetensors")], "no sigma.json/train.json beside it");
    assert_eq!(std::fs::read(model.join("policy.safetensors")).unwrap(), b"the old policy");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_refuses_to_write_over_its_input() {
    let dir = common::scratch("selfexport");
    let eps = dir.join("episodes");
    let p = write_episode(&eps, "k00_e000_optimal.jsonl", &episode(3, vec![vec![0.0; 2]; 2]));
    let before = std::fs::read(&p).unwrap();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&p, dir.join("link.jsonl")).unwrap();
    let other = dir.join("sub/../episodes/k00_e000_optimal.jsonl");
    let mut cases: Vec<(String, String)> =
        vec![(s(&p).into(), s(&p).into()), (s(&p).into(), s(&other).into()), (s(&eps).into(), s(&p).into())];
    #[cfg(unix)]
    {
        cases.push((s(&p).into(), s(&dir.join("link.jsonl")).into()));
        cases.push((s(&dir.join("link.jsonl")).into(), s(&p).into()));
    }
    for (input, out) in &cases {
        let r = run(&["export", input, "-o", out], 30);
        assert!(r.failed_cleanly(), "export {input} -o {out}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains("refusing to write"), "{}", r.stderr);
        assert_eq!(std::fs::read(&p).unwrap(), before, "the recording is intact");
    }
    // A distinct output works, and says how many steps it used.
    let r = run(&["export", s(&eps), "-o", s(&dir.join("out.mcap"))], 30);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.stdout.contains("3 steps"), "{}", r.stdout);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn replay_dry_run_and_export_refuse_a_corrupt_file_unless_partial() {
    let dir = common::scratch("corruptcli");
    let p = write_episode(&dir, "k00_e000_optimal.jsonl", &episode(6, vec![vec![0.0; 2]; 2]));
    let mut lines: Vec<String> = std::fs::read_to_string(&p).unwrap().lines().map(String::from).collect();
    lines[5] = "{\"kind\":\"step\",\"t\":4,\"obs\":[0.04,".into(); // line 6 = step 4: corrupt
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let mcap = dir.join("x.mcap");
    for args in [vec!["replay", "--dry-run", s(&p)], vec!["export", s(&p), "-o", s(&mcap)]] {
        let r = run(&args, 30);
        assert!(r.failed_cleanly(), "{args:?}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains("line 6") && r.stderr.contains("--partial"), "{args:?}: {}", r.stderr);
        let mut with = args.clone();
        with.push("--partial");
        let r = run(&with, 30);
        assert_eq!(r.code, Some(0), "{with:?}: {}", r.stderr);
        assert!(r.stderr.contains("4 steps"), "{with:?} says how many steps it used: {}", r.stderr);
    }
    let v: serde_json::Value =
        serde_json::from_str(&run(&["replay", "--dry-run", "--partial", s(&p)], 30).stdout).unwrap();
    assert_eq!(v["steps_recorded"], 4);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A 1 GiB single line (a sparse file: no disk used) fails fast, under a
/// 512 MiB address-space limit: the readers never hold more than one
/// 16 MiB line.
#[cfg(unix)]
#[test]
fn a_gigabyte_line_fails_fast_with_bounded_memory() {
    let dir = common::scratch("gigaline");
    let eps = dir.join("episodes");
    std::fs::create_dir_all(&eps).unwrap();
    let big = eps.join("k00_e000_optimal.jsonl");
    std::fs::File::create(&big).unwrap().set_len(1 << 30).unwrap();
    let limit = Some("ulimit -v 524288");
    let mcap = dir.join("x.mcap");
    let model = dir.join("model");
    for args in [
        vec!["export", s(&big), "-o", s(&mcap)],
        vec!["replay", "--dry-run", s(&big)],
        vec!["train", "--episodes", s(&eps), "--out", s(&model)],
    ] {
        let t0 = Instant::now();
        let r = run_with(&args, 60, limit);
        assert!(r.failed_cleanly(), "{args:?}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains("longer than the limit"), "{args:?}: {}", r.stderr);
        println!("{:?}: failed in {:.2} s", args[0], t0.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_refuses_to_overwrite_complete_episodes_and_never_touches_a_partial() {
    let emu = common::emulator(TaskKind::Reaching);
    let robot = emu.addr.to_string();
    let dir = common::scratch("overwrite");
    let eps = dir.join("episodes");
    let record = |extra: &[&str]| {
        let mut args = vec!["record", "--robot", &robot, "--task", "reaching", "--rate-hz", "200"];
        args.extend_from_slice(&["--episodes", "1", "--answer-timeout-ms", "1000", "--out", s(&eps)]);
        args.extend_from_slice(extra);
        run(&args, 120)
    };
    let r = record(&[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let done = eps.join("k00_e000_optimal.jsonl");
    let before = std::fs::read(&done).unwrap();
    // Again: refused, the file untouched.
    let r = record(&["--seed", "5"]);
    assert!(r.failed_cleanly(), "{:?} {}", r.code, r.stderr);
    assert!(r.stderr.contains("--overwrite") && r.stderr.contains("k00_e000_optimal.jsonl"), "{}", r.stderr);
    assert_eq!(std::fs::read(&done).unwrap(), before);
    // Another iteration is another file: fine.
    assert_eq!(record(&["--iteration", "1"]).code, Some(0));
    // Another run's (or a crash's) .partial of the next episode is never touched.
    let partial = eps.join("k00_e001_sub_optimal.jsonl.partial");
    std::fs::write(&partial, b"{\"kind\":\"episode\"}\n").unwrap();
    for extra in [&["--first-episode", "1"][..], &["--first-episode", "1", "--overwrite"]] {
        let r = record(extra);
        assert!(r.failed_cleanly(), "{extra:?}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains("k00_e001_sub_optimal.jsonl.partial"), "names it: {}", r.stderr);
        assert_eq!(std::fs::read(&partial).unwrap(), b"{\"kind\":\"episode\"}\n");
    }
    // --overwrite replaces the complete episode.
    let r = record(&["--seed", "5", "--overwrite"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_ne!(std::fs::read(&done).unwrap(), before, "a new recording with another seed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_refuses_bad_numbers_in_the_training_config() {
    let dir = common::scratch("traincfg");
    let eps = dir.join("episodes");
    write_episode(&eps, "k00_e000_optimal.jsonl", &episode(4, vec![vec![0.0; 2]; 2]));
    for (table, expect) in [
        ("[training]\ntemperature = -1.0\n", "temperature"),
        ("[training.policy]\nepochs = 100000000\n", "epochs"),
        ("[training.policy]\nlearning_rate = 1e30\n", "learning_rate"),
    ] {
        let cfg = dir.join("bridge.toml");
        std::fs::write(&cfg, table).unwrap();
        let r = run(&["train", "--config", s(&cfg), "--episodes", s(&eps), "--out", s(&dir.join("model"))], 60);
        assert!(r.failed_cleanly(), "{table}: {:?} {}", r.code, r.stderr);
        assert!(r.stderr.contains(expect), "{table}: {}", r.stderr);
        assert!(!dir.join("model").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
