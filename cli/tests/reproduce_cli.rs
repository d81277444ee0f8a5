//! `tawdi reproduce` end to end on a small protocol: the files exist and
//! results.json has the schema other tools read.

use std::process::Command;

#[test]
fn reproduce_writes_results_and_plots() {
    let out = std::env::temp_dir().join(format!("tawdi-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_tawdi"))
        .args(["reproduce", "--task", "reaching", "--seeds", "2", "--iterations", "2", "--epochs", "5"])
        .args(["--methods", "TAW-DI,DARTo,BC*", "--threads", "2", "--out"])
        .arg(&out)
        .status()
        .expect("tawdi runs");
    assert!(status.success());
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["task"], "reaching");
    assert_eq!(v["seeds"], serde_json::json!([0, 1]));
    assert_eq!(v["iterations"], 2);
    assert_eq!(v["episodes_per_iteration"], 2);
    for name in ["optimal", "sub_optimal"] {
        let d = &v["demonstrators"][name];
        assert!(d["mean"].is_number() && d["ci95"].as_array().unwrap().len() == 2, "{name}: {d}");
    }
    assert!(v["demonstrators"]["optimal"]["mean"].as_f64() > v["demonstrators"]["sub_optimal"]["mean"].as_f64());
    for m in ["TAW-DI", "DART°", "BC*"] {
        let r = &v["methods"][m];
        for series in ["achievement", "disturbance_trace"] {
            assert_eq!(r[series]["mean"].as_array().unwrap().len(), 2, "{m} {series}");
            let ci = r[series]["ci95"].as_array().unwrap();
            assert!(ci.iter().all(|c| c[0].as_f64() <= c[1].as_f64()), "{m} {series} {ci:?}");
        }
        assert_eq!(r["achievement"]["std"].as_array().unwrap().len(), 2);
    }
    assert!(v["methods"].get("TAW-BC").is_none(), "only the requested methods run");
    // BC* injects no disturbance; DART° estimates one after the first iteration.
    assert_eq!(v["methods"]["BC*"]["disturbance_trace"]["mean"][1], 0.0);
    assert!(v["methods"]["DART°"]["disturbance_trace"]["mean"][1].as_f64().unwrap() > 0.0);
    for f in ["achievement.svg", "convergence.svg", "disturbance.svg", "trajectories.svg", "results.md"] {
        let s = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(s.len() > 200, "{f}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// One run (one method, one seed): all the parallel work is its episodes,
/// spread over the threads; every thread count writes the same bytes.
#[test]
fn one_two_and_seven_threads_write_the_same_results_json() {
    let results = |threads: &str| -> String {
        let out = std::env::temp_dir().join(format!("tawdi-threads-{}-{threads}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let status = Command::new(env!("CARGO_BIN_EXE_tawdi"))
            .args(["reproduce", "--task", "reaching", "--seeds", "1", "--iterations", "3", "--epochs", "4"])
            .args(["--methods", "TAW-DI", "--quiet", "--threads", threads, "--out"])
            .arg(&out)
            .status()
            .expect("tawdi runs");
        assert!(status.success(), "{threads} threads");
        let text = std::fs::read_to_string(out.join("results.json")).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        text
    };
    let one = results("1");
    assert!(one.contains("\"TAW-DI\""), "{one}");
    for threads in ["2", "7"] {
        assert!(results(threads) == one, "{threads} threads wrote another results.json than 1 thread");
    }
}

#[test]
fn reproduce_rejects_bad_arguments() {
    for args in [
        &["reproduce", "--task", "juggling"][..],
        &["reproduce", "--methods", "NOPE"],
        &["reproduce", "--temperature", "-1"],
        &["reproduce", "--disturbance-scale", "-1"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_tawdi")).args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        assert!(!out.stderr.is_empty());
    }
}
