//! `tawdi reproduce --shard I/N` and `tawdi merge` end to end: a small grid
//! run whole and as three shards gives the same bytes, and merge refuses
//! what does not belong together, naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const GRID: [&str; 12] = [
    "--task",
    "reaching",
    "--seeds",
    "2",
    "--iterations",
    "2",
    "--epochs",
    "4",
    "--methods",
    "TAW-DI,DARTo,BCo",
    "--quiet",
    "--threads",
];

fn tawdi(args: &[&str], dirs: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tawdi")).args(args).args(dirs).env_remove("RUST_BACKTRACE").output().unwrap()
}

fn reproduce(extra: &[&str], out: &Path) -> Output {
    let mut args = vec!["reproduce"];
    args.extend(GRID);
    args.push("1");
    args.extend(extra);
    args.push("--out");
    tawdi(&args, &[out])
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tawdi-shards-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    v.sort();
    v
}

#[test]
fn three_shards_merge_to_the_bytes_of_the_unsharded_run_and_bad_sets_are_refused() {
    let root = scratch("merge");
    let whole = root.join("whole");
    assert!(reproduce(&[], &whole).status.success());
    let shard = |i: usize, n: usize| {
        let dir = root.join(format!("s{i}of{n}"));
        let o = reproduce(&["--shard", &format!("{i}/{n}")], &dir);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(dir.join("shard.json").exists() && !dir.join("shard.started").exists());
        dir
    };
    let s: Vec<PathBuf> = (0..3).map(|i| shard(i, 3)).collect();
    let merged = root.join("merged");
    let o = tawdi(&["merge", "--quiet", "--out", merged.to_str().unwrap()], &[&s[2], &s[0], &s[1]]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (files(&whole), files(&merged));
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{} differs between the whole run and the merged shards", x.0);
    }
    assert_eq!(a.len(), 6, "results.json, results.md and four plots");

    let refused = |dirs: &[&Path], want: &str| {
        let o = tawdi(&["merge", "--out", root.join("refused").to_str().unwrap()], dirs);
        assert!(!o.status.success(), "{dirs:?} merged");
        assert!(stderr(&o).contains(want), "{dirs:?}: {}", stderr(&o));
        assert!(!root.join("refused").join("results.json").exists());
    };
    refused(&[&s[0], &s[2]], "missing shard(s) [1] of 3");
    refused(&[&s[0], &s[1], &s[1], &s[2]], "shard 1 appears twice");
    // A shard of another protocol (other seeds) and of another split.
    let other = root.join("other");
    assert!(reproduce(&["--first-seed", "5", "--shard", "1/3"], &other).status.success());
    refused(&[&s[0], &other, &s[2]], "another protocol");
    let half = shard(0, 2);
    refused(&[&s[0], &s[1], &s[2], &half], "split into 3");
    // A shard that died: its marker and no shard.json.
    let dead = root.join("dead");
    std::fs::create_dir_all(&dead).unwrap();
    std::fs::write(dead.join("shard.started"), "shard 1/3 started\n").unwrap();
    refused(&[&s[0], &dead, &s[2]], "started but did not finish");
    refused(&[&s[0], &root.join("nowhere"), &s[2]], "no shard.json");
    std::fs::write(s[1].join("shard.json"), "{\"task\": \"reaching\"}").unwrap();
    refused(&[&s[0], &s[1], &s[2]], "not a tawdi shard file");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn absurd_shards_are_refused_at_the_command_line() {
    for bad in ["3/3", "0/0", "x", "1/"] {
        let o = reproduce(&["--shard", bad], &scratch("absurd"));
        assert!(!o.status.success(), "{bad}");
        assert!(stderr(&o).contains("I/N"), "{bad}: {}", stderr(&o));
    }
}
