//! Must-show 6 of issue 5: `kill -9` of the real `tawdi record` binary
//! mid-episode leaves a log readable up to its last flushed step, and
//! `replay` against the emulator with the same seed reproduces it. Also the
//! rest of the command line end to end (train, deploy, replay, export).

#[path = "../../native-bridge/tests/common/mod.rs"]
mod common;

use std::process::{Command, Stdio};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::dataset::Dataset;
use tawdi_bridge::replay::replay_on_robot;
use tawdi_bridge::tasks::default_safety;

const TAWDI: &str = env!("CARGO_BIN_EXE_tawdi");

fn count_lines(path: &std::path::Path) -> usize {
    std::fs::read(path).map(|b| b.iter().filter(|c| **c == b'\n').count()).unwrap_or(0)
}

#[test]
fn kill_9_mid_episode_keeps_every_flushed_step_and_replay_reproduces_it() {
    let emu = common::emulator(TaskKind::Excavation);
    let dir = common::scratch("kill9");
    let mut child = Command::new(TAWDI)
        .args(["record", "--robot", &emu.addr.to_string(), "--task", "excavation", "--rate-hz", "50"])
        .args(["--episodes", "1", "--seed", "11", "--answer-timeout-ms", "1000", "--out"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("tawdi record starts");
    let partial = dir.join("k00_e000_optimal.jsonl.partial");
    // Bounded wait until at least 40 steps (plus the header line) are on disk.
    let until = Instant::now() + Duration::from_secs(60);
    while count_lines(&partial) < 41 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().expect("SIGKILL"); // std's kill() is SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed, not finished");
    let bytes = std::fs::read(&partial).expect("the .partial log survives");
    assert!(!dir.join("k00_e000_optimal.jsonl").exists(), "never renamed: the episode was not complete");
    let rec = Dataset::recover_jsonl(&bytes);
    assert!(rec.complete.is_empty());
    let tau = rec.partial.expect("a partial episode");
    let complete_lines = bytes.iter().filter(|c| **c == b'\n').count();
    assert!(tau.len() >= 40, "{} steps", tau.len());
    assert_eq!(complete_lines, 1 + tau.len(), "every complete line is read back");
    if let Some(e) = &rec.error {
        assert!(e.to_string().contains("torn last line"), "only a torn last line may fail: {e}");
    }
    println!("killed after {} flushed steps", tau.len());

    // The robot (emulator) notices the dead recorder: its watchdog zeroes the velocity.
    let until = Instant::now() + Duration::from_secs(10);
    while emu.stats.watchdog_trips.load(Relaxed) == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(emu.stats.watchdog_trips.load(Relaxed), 1);
    assert_eq!(emu.applied(), vec![0.0; 3]);

    // Replay with the same seed reproduces the trajectory exactly.
    let mut link = common::link(&emu);
    let r =
        replay_on_robot(&mut link, &tau, TaskKind::Excavation, default_safety(TaskKind::Excavation), 500.0).unwrap();
    assert_eq!(r.steps_replayed, tau.len());
    assert_eq!(r.max_obs_error, 0.0, "{r:?}");

    // The same through the binary, on the robot and dry.
    for extra in [
        vec!["--robot".to_string(), emu.addr.to_string(), "--rate-hz".into(), "500".into()],
        vec!["--dry-run".to_string()],
    ] {
        let out = Command::new(TAWDI).arg("replay").arg(&partial).args(&extra).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["max_obs_error"], 0.0, "{v}");
        assert_eq!(v["steps_replayed"], tau.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// record → train → deploy → export, each by the binary, against the emulator.
#[test]
fn command_line_cycle() {
    let emu = common::emulator(TaskKind::Excavation);
    let dir = common::scratch("cli");
    let robot = emu.addr.to_string();
    let run = |args: &[&str]| {
        let out = Command::new(TAWDI).args(args).output().unwrap();
        assert!(out.status.success(), "tawdi {args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let eps = dir.join("episodes");
    let model = dir.join("model");
    let (eps_s, model_s) = (eps.to_str().unwrap(), model.to_str().unwrap());
    let rec = run(&[
        "record",
        "--robot",
        &robot,
        "--task",
        "excavation",
        "--rate-hz",
        "500",
        "--episodes",
        "2",
        "--out",
        eps_s,
    ]);
    assert_eq!(rec.matches("moved mass").count(), 2, "{rec}");
    let tr = run(&["train", "--episodes", eps_s, "--out", model_s, "--epochs", "5"]);
    assert!(tr.contains("iteration 0: 2 trajectories"), "{tr}");
    let sigma: serde_json::Value = serde_json::from_slice(&std::fs::read(model.join("sigma.json")).unwrap()).unwrap();
    assert_eq!(sigma["iteration"], 1);
    // Iteration 1 with Σ_1 injected.
    let sigma_path = model.join("sigma.json");
    let rec1 = run(&[
        "record",
        "--robot",
        &robot,
        "--task",
        "excavation",
        "--rate-hz",
        "500",
        "--episodes",
        "1",
        "--iteration",
        "1",
        "--sigma",
        sigma_path.to_str().unwrap(),
        "--out",
        eps_s,
    ]);
    assert!(rec1.contains("k01_e000"), "{rec1}");
    let policy = model.join("policy.safetensors");
    let dep = run(&[
        "deploy",
        "--robot",
        &robot,
        "--task",
        "excavation",
        "--rate-hz",
        "500",
        "--policy",
        policy.to_str().unwrap(),
        "--deadman",
        "held-on-loopback",
    ]);
    assert!(
        dep.contains("deploy 0: 600 steps") && dep.contains("moved mass") && !dep.contains("moved mass n/a"),
        "{dep}"
    );
    assert!(!dep.contains("ABORTED"), "{dep}");
    println!("{rec}{tr}{rec1}{dep}");
    let mcap = dir.join("out.mcap");
    run(&["export", eps_s, "-o", mcap.to_str().unwrap()]);
    let bytes = std::fs::read(&mcap).unwrap();
    let summary = tawdi_bridge::mcap::read_summary(&bytes).unwrap();
    assert_eq!(summary.message_count, 3 * (600 + 2), "{summary:?}");
    let per_topic = [("/tawdi/episode".to_string(), 3 * 2), ("/tawdi/step".to_string(), 3 * 600)].into();
    assert_eq!(summary.read_per_topic, per_topic);
    assert_eq!(summary.indexed_per_topic, per_topic);
    assert!(summary.chunk_indexes >= 1);
    // Refused: an always-held deadman on a non-loopback robot.
    let out = Command::new(TAWDI)
        .args([
            "deploy",
            "--robot",
            "192.0.2.1:47800",
            "--policy",
            policy.to_str().unwrap(),
            "--deadman",
            "held-on-loopback",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}
