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

/// Issue 34, items 6 and 7: `merge` reads regular files only, within a size
/// bound — a `shard.json` that is a symlink to /dev/zero (which grew to
/// 10.8 GB in 20 s) or a FIFO (which hung for ever) is refused at once, a
/// file over the bound too — and checks what a shard claims against what it
/// holds (E = tests = 10⁹ over jobs of 2 episodes merged with exit 0 and
/// printed "E = 1000000000 episodes").
#[test]
fn merge_reads_regular_files_within_the_bound_and_checks_what_shards_claim() {
    let root = scratch("claims");
    let good = root.join("good");
    let o = reproduce(&["--shard", "0/1"], &good);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(good.join("shard.json")).unwrap();
    let refused = |name: &str, make: &dyn Fn(&Path), want: &str| {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        make(&dir.join("shard.json"));
        let out = root.join(format!("{name}-out"));
        let o = tawdi(&["merge", "--quiet", "--out", out.to_str().unwrap()], &[&dir]);
        assert!(!o.status.success(), "{name} merged");
        assert!(stderr(&o).contains(want), "{name}: {}", stderr(&o));
        assert!(!out.join("results.md").exists(), "{name}: nothing written");
    };
    #[cfg(unix)]
    {
        refused("zero", &|p| std::os::unix::fs::symlink("/dev/zero", p).unwrap(), "not a regular file (a device)");
        let mkfifo = |p: &Path| {
            assert!(Command::new("mkfifo").arg(p).status().unwrap().success());
        };
        if Command::new("mkfifo").arg("--version").output().is_ok() {
            refused("fifo", &mkfifo, "not a regular file (a FIFO)");
        }
    }
    refused(
        "huge",
        &|p| std::fs::File::create(p).unwrap().set_len((256 << 20) + 1).unwrap(), // sparse: no disk used
        "larger than 268435456 bytes",
    );
    let claims = |from: &'static str, to: &'static str| {
        let t = text.replacen(from, to, 1);
        move |p: &Path| std::fs::write(p, &t).unwrap()
    };
    assert!(text.contains("\"episodes_per_iteration\":2") && text.contains("\"tests_per_iteration\":3"));
    refused(
        "claims-e",
        &claims("\"episodes_per_iteration\":2", "\"episodes_per_iteration\":1000000000"),
        "2 collected episodes under E = 1000000000",
    );
    refused(
        "claims-tests",
        &claims("\"tests_per_iteration\":3", "\"tests_per_iteration\":1000000000"),
        "3 test episodes under tests = 1000000000",
    );
    refused("claims-k", &claims("\"iterations\":2", "\"iterations\":4"), "2 iteration records under K = 4");
    // Through a symlink to a regular file, the good shard merges.
    let linked = root.join("linked");
    std::fs::create_dir_all(&linked).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(good.join("shard.json"), linked.join("shard.json")).unwrap();
    #[cfg(not(unix))]
    std::fs::copy(good.join("shard.json"), linked.join("shard.json")).unwrap();
    let o = tawdi(&["merge", "--quiet", "--out", root.join("merged").to_str().unwrap()], &[&linked]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&root);
}
