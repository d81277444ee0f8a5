//! `tawdi reproduce --sweep FILE` end to end: a small reaching sweep run
//! whole and as three shards merges to the same bytes, a configuration's
//! folder is what a plain `tawdi reproduce` of it writes, and merge refuses
//! shards of different sweeps.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// 2 configurations × 2 methods × 2 seeds, K = 2, 3 epochs, 1 test.
const SWEEP: &str = r#"
task = "reaching"
methods = ["TAW-DI", "DARTo"]
seeds = 2

[grid]
disturbance_scale = [1, 2]
iterations = [2]
epochs = [3]
tests = [1]
"#;

fn tawdi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tawdi")).args(args).env_remove("RUST_BACKTRACE").output().unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tawdi-sweeps-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file under `dir` (relative path, bytes), sorted.
fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.push((p.strip_prefix(root).unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

fn assert_same_tree(a: &Path, b: &Path) {
    let (x, y) = (tree(a), tree(b));
    assert_eq!(x.iter().map(|f| &f.0).collect::<Vec<_>>(), y.iter().map(|f| &f.0).collect::<Vec<_>>());
    for (f, g) in x.iter().zip(&y) {
        assert!(f.1 == g.1, "{} differs between {} and {}", f.0, a.display(), b.display());
    }
}

fn sweep(file: &Path, extra: &[&str], out: &Path) -> Output {
    let mut args = vec!["reproduce", "--sweep", path(file), "--quiet", "--threads", "1", "--out", path(out)];
    args.extend(extra);
    tawdi(&args)
}

#[test]
fn a_sweep_in_three_shards_merges_to_the_bytes_of_the_whole_sweep_and_other_sweeps_are_refused() {
    let root = scratch("merge");
    let file = root.join("sweep.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let whole = root.join("whole");
    let o = sweep(&file, &[], &whole);
    assert!(o.status.success(), "{}", stderr(&o));
    let files: Vec<String> = tree(&whole).into_iter().map(|f| f.0).collect();
    assert!(files.contains(&"sweep.json".to_string()) && files.contains(&"results.md".to_string()), "{files:?}");
    for key in ["alpha=1", "alpha=2"] {
        for f in ["results.json", "results.md", "achievement.svg", "trajectories.svg"] {
            assert!(files.contains(&format!("{key}/{f}")), "{key}/{f} missing: {files:?}");
        }
    }
    assert_eq!(files.len(), 2 + 2 * 6, "{files:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("| configuration | α |"), "the findings table is printed");

    let shards: Vec<PathBuf> = (0..3)
        .map(|i| {
            let dir = root.join(format!("s{i}"));
            let o = sweep(&file, &["--shard", &format!("{i}/3")], &dir);
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(dir.join("shard.json").exists() && !dir.join("shard.started").exists());
            dir
        })
        .collect();
    let merged = root.join("merged");
    let o = tawdi(&["merge", "--quiet", "--out", path(&merged), path(&shards[1]), path(&shards[2]), path(&shards[0])]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_tree(&whole, &merged);

    let refused = |dirs: &[&Path], want: &str| {
        let out = root.join("refused");
        let mut args = vec!["merge", "--out", path(&out)];
        args.extend(dirs.iter().map(|d| path(d)));
        let o = tawdi(&args);
        assert!(!o.status.success(), "{dirs:?} merged");
        assert!(stderr(&o).contains(want), "{dirs:?}: {}", stderr(&o));
        assert!(!out.join("sweep.json").exists() && !out.join("results.json").exists());
    };
    // A shard of another sweep (other α values).
    let other_file = root.join("other.toml");
    std::fs::write(&other_file, SWEEP.replace("[1, 2]", "[1, 3]")).unwrap();
    let other = root.join("other");
    assert!(sweep(&other_file, &["--shard", "1/3"], &other).status.success());
    refused(&[&shards[0], &other, &shards[2]], "another sweep");
    refused(&[&shards[0], &shards[2]], "missing shard(s) [1] of 3");
    // A single protocol's shard among a sweep's.
    let plain = root.join("plain");
    let o = tawdi(&[
        "reproduce",
        "--task",
        "reaching",
        "--seeds",
        "1",
        "--iterations",
        "1",
        "--epochs",
        "1",
        "--tests",
        "1",
        "--methods",
        "BCo",
        "--quiet",
        "--shard",
        "1/3",
        "--out",
        path(&plain),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    refused(&[&shards[0], &plain, &shards[2]], "not shards of the same kind");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_configuration_folder_holds_the_bytes_of_a_plain_reproduce_of_it() {
    let root = scratch("single");
    let file = root.join("one.toml");
    std::fs::write(
        &file,
        "task = \"reaching\"\nmethods = [\"TAW-DI\", \"BC*\"]\nseeds = 2\nfirst_seed = 3\n\
         [grid]\nsigma = [0.2]\nalpha = [2]\nK = [2]\nepochs = [3]\ntests = [1]\n",
    )
    .unwrap();
    let swept = root.join("sweep");
    let o = sweep(&file, &[], &swept);
    assert!(o.status.success(), "{}", stderr(&o));
    let plain = root.join("plain");
    let o = tawdi(&[
        "reproduce",
        "--task",
        "reaching",
        "--methods",
        "TAW-DI,BC*",
        "--seeds",
        "2",
        "--first-seed",
        "3",
        "--demonstration-noise",
        "0.2",
        "--disturbance-scale",
        "2",
        "--iterations",
        "2",
        "--epochs",
        "3",
        "--tests",
        "1",
        "--quiet",
        "--threads",
        "2",
        "--out",
        path(&plain),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_tree(&swept.join("single"), &plain);
    let md = std::fs::read_to_string(plain.join("results.md")).unwrap();
    assert!(md.contains("demonstration noise σ = 0.2 m"), "{md}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_bad_sweep_file_or_a_sweep_with_protocol_flags_is_refused_by_name() {
    let root = scratch("bad");
    let run = |text: &str, extra: &[&str]| {
        let file = root.join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let o = sweep(&file, extra, &root.join("out"));
        assert!(!o.status.success(), "{text:?} {extra:?} ran");
        assert!(!root.join("out").join("sweep.json").exists());
        stderr(&o)
    };
    assert!(run(SWEEP, &["--seeds", "3"]).contains("cannot be used with"));
    assert!(run("task = \"reaching\"\nseed = 2\n", &[]).contains("unknown field `seed`"));
    assert!(run("task = \"reaching\"\n[grid]\nalpha = []\n", &[]).contains("empty list"));
    assert!(run("task = \"reaching\"\n[grid]\nK = [5000]\n", &[]).contains("at most 1000"));
    let err = run("task = \"reaching\"\nseeds = 5000\n", &[]);
    assert!(err.contains("bad.toml") && err.contains("more than the 10000"), "{err}");
    let o = tawdi(&["reproduce", "--sweep", path(&root.join("missing.toml")), "--out", path(&root.join("out"))]);
    assert!(!o.status.success() && stderr(&o).contains("missing.toml"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&root);
}
