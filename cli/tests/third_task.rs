//! A third task is its core module and one registry entry: the core's toy
//! task (`toy-task` feature, run by `cargo xtask test` in a build of its own)
//! goes through `tawdi reproduce`, the findings, `results.md` and the plots
//! with no other file knowing it.
#![cfg(feature = "toy-task")]

use std::process::Command;

#[test]
fn the_toy_task_runs_through_reproduce_the_reports_and_the_plots() {
    let out = std::env::temp_dir().join(format!("tawdi-third-task-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_tawdi"))
        .args(["reproduce", "--task", "toy", "--seeds", "2", "--iterations", "3", "--epochs", "20"])
        .args(["--methods", "TAW-DI,DARTo,BCo,BC*", "--threads", "2", "--quiet", "--out"])
        .arg(&out)
        .status()
        .expect("tawdi runs");
    assert!(status.success());
    let json = std::fs::read_to_string(out.join("results.json")).unwrap();
    let results: tawdi::experiment::Results = serde_json::from_str(&json).unwrap();
    assert_eq!(results.task, "toy");
    let info = tawdi::TaskKind::Toy.info();
    // The demonstrators are the task's two roles, in their quality order.
    let [opt, sub] = [tawdi::DemonstratorRole::Optimal, tawdi::DemonstratorRole::SubOptimal]
        .map(|r| results.demonstrators[r.name()].mean);
    assert!(opt > sub, "optimal {opt} vs sub-optimal {sub}");
    for m in ["TAW-DI", "DART°", "BC°", "BC*"] {
        assert_eq!(results.methods[m].achievement.mean.len(), 3, "{m}");
    }
    // The report: findings computed, the diagnostics without limit columns
    // (the toy task has none), and the trajectory plot in the task's plane.
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("## Diagnostics") && md.contains("residual on sub-optimal"), "{md}");
    assert!(!md.contains("violation rate"), "no limit, no violation columns");
    assert!(!tawdi_research::findings(&results).is_empty());
    let svg = std::fs::read_to_string(out.join("trajectories.svg")).unwrap();
    assert!(svg.contains(info.plane.x_label) && svg.contains("goal"), "the plot draws the toy's plane");
    // The CLI's help lists it like the others.
    let help = Command::new(env!("CARGO_BIN_EXE_tawdi")).args(["reproduce", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("toy"));
    let _ = std::fs::remove_dir_all(&out);
}
