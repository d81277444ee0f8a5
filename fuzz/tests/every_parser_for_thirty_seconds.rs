//! `cargo xtask test`'s fuzzing pass: the fuzzer binary over every parser of
//! outside data for 30 s in total, run as a test of the workspace's test
//! build. As a test the binary is built with the dependencies (and their
//! features) of `cargo test --workspace`; built by `cargo run -p tawdi-fuzz`
//! it rebuilt rapier, the core and the bridge with other features, 110 s of a
//! cold CI run (docs/ci.md). `cargo xtask fuzz [seconds]` runs the release
//! build for longer.

use std::path::Path;
use std::process::Command;

#[test]
fn thirty_seconds_of_fuzzing_every_parser_find_no_panic_hang_or_failure() {
    let findings = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("target").join("fuzz-findings");
    let out = Command::new(env!("CARGO_BIN_EXE_tawdi-fuzz"))
        .args(["--seconds", "30", "--findings"])
        .arg(&findings)
        .output()
        .expect("the fuzzer starts");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{stderr}{stdout}");
    assert!(
        out.status.success(),
        "the fuzzer found something ({}; findings in {}):\n{stderr}{stdout}",
        out.status,
        findings.display()
    );
    // Every parser ran: one report line per target, each clean.
    let reports: Vec<&str> = stderr.lines().filter(|l| l.starts_with("[fuzz] ")).collect();
    assert_eq!(reports.len(), tawdi_fuzz::targets::all().len(), "{stderr}");
    assert!(reports.iter().all(|l| l.contains(" 0 panics, 0 hangs, 0 failures")), "{stderr}");
}
