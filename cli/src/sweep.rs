//! Sweep files: the TOML edge of `tawdi reproduce --sweep FILE`.
//!
//! The format, its expansion into configurations and the report across
//! them are `tawdi_research::sweep`'s; here the file is read (bounded in
//! size), parsed from TOML into [`SweepSpec`] (unknown keys refused) and
//! checked against the parameter registry's domains, the ones the command
//! line's flags have, so a value `--epochs` refuses a sweep refuses too.

use std::path::Path;

use anyhow::Context;
use tawdi_bridge::args;
use tawdi_research::{Sweep, SweepSpec};

/// A sweep file is at most this large (a grid of thousands of values is a
/// few kB).
pub const MAX_SWEEP_FILE_BYTES: u64 = 1 << 20;

/// Read, parse and check the sweep file at `path`.
pub fn load(path: &Path) -> anyhow::Result<Sweep> {
    let size = std::fs::metadata(path).with_context(|| format!("reading sweep file {}", path.display()))?.len();
    if size > MAX_SWEEP_FILE_BYTES {
        anyhow::bail!("{}: {size} bytes, more than a sweep file can be ({MAX_SWEEP_FILE_BYTES})", path.display());
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading sweep file {}", path.display()))?;
    parse(&text).with_context(|| format!("sweep file {}", path.display()))
}

/// Parse and check a sweep file's text: each grid value within its
/// parameter's domain, the registry's that the command line's flags check
/// too ([`tawdi::parameter`]).
pub fn parse(text: &str) -> anyhow::Result<Sweep> {
    let spec: SweepSpec = toml::from_str(text).map_err(|e| anyhow::anyhow!("not a sweep file: {e}"))?;
    args::seeds(&spec.seeds.to_string()).map_err(|e| anyhow::anyhow!("seeds: {e}"))?;
    Ok(Sweep::new(spec)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(text: &str) -> String {
        format!("{:#}", parse(text).expect_err(text))
    }

    #[test]
    fn a_sweep_file_parses_with_every_key() {
        let s = parse(
            r#"
            task = "excavation"
            methods = ["TAW-DI", "DARTo", "DART*"]
            seeds = 4
            first_seed = 2
            [grid]
            temperature = [250, 500.0]
            demonstration_noise = [0.0, 0.15, 0.3]
            disturbance_scale = [1, 2]
            iterations = [10]
            episodes = [2]
            epochs = [100]
            tests = [10]
            "#,
        )
        .unwrap();
        assert_eq!(s.configurations.len(), 2 * 3 * 2);
        assert_eq!(s.configurations[0].key, "beta=250_sigma=0_alpha=1");
        assert_eq!(s.configurations[0].protocol.seeds, [2, 3, 4, 5]);
        assert_eq!(s.jobs().len(), 12 * 3 * 4);
        let symbols = parse("task = \"reaching\"\n[grid]\nbeta = [1]\nsigma = [0.1]\nalpha = [2]\nK = [3]\nE = [1]\n");
        let c = &symbols.unwrap().configurations[0].protocol;
        assert_eq!((c.config.temperature, c.config.disturbance_scale, c.config.iterations), (1.0, 2.0, 3));
        assert_eq!((c.config.episodes_per_iteration, c.demonstration_noise), (1, Some(0.1)));
    }

    #[test]
    fn unknown_keys_and_malformed_files_are_refused_by_name() {
        assert!(refused("task = \"reaching\"\nseed = 3\n").contains("unknown field `seed`"));
        assert!(
            refused("task = \"reaching\"\n[grid]\nlearning_rate = [1]\n").contains("unknown field `learning_rate`")
        );
        assert!(refused("task = \"reaching\"\n[grids]\n").contains("unknown field `grids`"));
        assert!(refused("task = \"digging\"\n").contains("unknown variant `digging`"));
        assert!(refused("task = \"reaching\"\nmethods = [\"NOPE\"]\n").contains("unknown method \"NOPE\""));
        assert!(refused("seeds = 3\n").contains("missing field `task`"));
        assert!(refused("task = \"reaching\"\n[grid]\nepochs = 10\n").contains("expected a sequence"));
        assert!(refused("task = \"reaching\"\n[grid\n").contains("not a sweep file"));
        assert!(
            refused("task = \"reaching\"\n[grid]\nbeta = [1]\ntemperature = [2]\n")
                .contains("is given under two names")
        );
    }

    #[test]
    fn empty_lists_duplicates_bad_values_and_huge_grids_are_refused_by_name() {
        let cases = [
            ("task = \"reaching\"\nmethods = []\n", "`methods` is an empty list"),
            ("task = \"reaching\"\n[grid]\ntests = []\n", "`grid.tests` is an empty list"),
            (
                "task = \"reaching\"\n[grid]\nalpha = [1, 2, 1.0]\n",
                "`grid.disturbance_scale (α)` lists 1 more than once",
            ),
            ("task = \"reaching\"\n[grid]\nbeta = [-1]\n", "value -1 is out of its domain"),
            ("task = \"reaching\"\n[grid]\nbeta = [nan]\n", "NaN is not a finite number"),
            ("task = \"reaching\"\n[grid]\nsigma = [inf]\n", "inf is not a finite number"),
            ("task = \"reaching\"\n[grid]\nsigma = [2.5]\n", "at most 2 m"),
            ("task = \"reaching\"\n[grid]\nalpha = [1001]\n", "at most 1000"),
            ("task = \"reaching\"\n[grid]\nK = [1001]\n", "at most 1000, a hundred times the paper's 10"),
            ("task = \"reaching\"\n[grid]\nK = [0]\n", "at least 1"),
            ("task = \"reaching\"\n[grid]\nepochs = [100001]\n", "at most 100000"),
            ("task = \"reaching\"\n[grid]\nE = [1001]\n", "at most 1000"),
            ("task = \"reaching\"\n[grid]\nK = [-1]\n", "\"-1\" is not a whole number ≥ 0"),
            ("task = \"reaching\"\nseeds = 0\n", "seeds: 0 is out of range: at least 1"),
            ("task = \"reaching\"\nseeds = 10001\n", "seeds: 10001 is out of range"),
            ("task = \"reaching\"\nseeds = 2000\n", "= 14000 runs, more than the 10000 one sweep may hold"),
        ];
        for (text, want) in cases {
            let err = refused(text);
            assert!(err.contains(want), "{text:?}: {err}");
        }
    }

    #[test]
    fn a_grid_of_a_million_configurations_is_refused_at_once() {
        let list = (1..=1000).map(|k| k.to_string()).collect::<Vec<_>>().join(", ");
        let text = format!("task = \"reaching\"\nseeds = 1\n[grid]\nK = [{list}]\nepochs = [{list}]\n");
        let started = std::time::Instant::now();
        let err = refused(&text);
        assert!(err.contains("1000000 configuration(s)") && err.contains("split it into several sweep files"), "{err}");
        assert!(started.elapsed() < std::time::Duration::from_secs(5), "refused in {:?}", started.elapsed());
    }

    #[test]
    fn every_example_sweep_parses_and_expands() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sweeps");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let s = load(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                assert!(s.configurations.len() > 1, "{}: a sweep of one configuration", path.display());
                n += 1;
            }
        }
        assert!(n >= 2, "examples/sweeps/ holds {n} sweep files");
        let alpha = load(&dir.join("alpha.toml")).unwrap();
        let keys: Vec<&str> = alpha.configurations.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(keys, ["alpha=1", "alpha=2", "alpha=4"]);
        let noise = load(&dir.join("noise.toml")).unwrap();
        let keys: Vec<&str> = noise.configurations.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(keys, ["sigma=0", "sigma=0.15", "sigma=0.3"]);
    }

    #[test]
    fn a_file_too_large_is_refused_before_it_is_read() {
        let path = std::env::temp_dir().join(format!("tawdi-sweep-large-{}.toml", std::process::id()));
        std::fs::write(&path, vec![b'#'; MAX_SWEEP_FILE_BYTES as usize + 1]).unwrap();
        let err = format!("{:#}", load(&path).unwrap_err());
        let _ = std::fs::remove_file(&path);
        assert!(err.contains("more than a sweep file can be"), "{err}");
    }
}
