//! The paper's findings of every committed reproduction (`docs/results/`)
//! are the same in the browser as natively.
//!
//! Both sides parse each committed `results.json`, compute
//! `tawdi_research::findings` (the code behind `results.md` and the app's
//! Results view) and compare them with the checked-in
//! `tests/golden/findings.json`, made natively by
//! `TAWDI_BLESS=1 cargo test -p tawdi-tests --test findings`:
//! - natively: `cargo test -p tawdi-tests --test findings` (part of
//!   `cargo test --workspace`);
//! - in headless Chromium: `cargo test -p tawdi-tests --test findings
//!   --target wasm32-unknown-unknown` (run by `cargo xtask test`).
//!
//! A change of the findings on either side, or of a committed results.json,
//! fails one of them.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

use serde_json::Value;
use tawdi::experiment::Results;

/// The committed reproductions, by folder.
const REPRODUCTIONS: [(&str, &str); 5] = [
    ("reaching", include_str!("../../docs/results/reaching/results.json")),
    ("excavation", include_str!("../../docs/results/excavation/results.json")),
    ("excavation-in-sample", include_str!("../../docs/results/excavation-in-sample/results.json")),
    ("excavation-alpha2", include_str!("../../docs/results/excavation-alpha2/results.json")),
    ("excavation-alpha4", include_str!("../../docs/results/excavation-alpha4/results.json")),
];

const GOLDEN: &str = include_str!("../golden/findings.json");

/// `{folder: findings}` of every committed reproduction, computed here.
fn computed() -> Value {
    let mut out = serde_json::Map::new();
    for (name, json) in REPRODUCTIONS {
        let results: Results = serde_json::from_str(json).unwrap_or_else(|e| panic!("{name}: {e}"));
        let findings = tawdi_research::findings(&results);
        out.insert(name.to_string(), serde_json::to_value(&findings).expect("findings are JSON"));
    }
    Value::Object(out)
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn findings_of_the_committed_reproductions_match_the_golden_file() {
    let actual = computed();
    #[cfg(not(target_arch = "wasm32"))]
    if std::env::var_os("TAWDI_BLESS").is_some() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/golden/findings.json");
        std::fs::write(path, serde_json::to_string_pretty(&actual).unwrap() + "\n").unwrap();
        eprintln!("wrote the native findings to {path}");
        return;
    }
    let golden: Value = serde_json::from_str(GOLDEN).expect("the golden file is JSON");
    let names: Vec<&str> = REPRODUCTIONS.iter().map(|(n, _)| *n).collect();
    let golden_names: Vec<&String> = golden.as_object().expect("an object").keys().collect();
    assert_eq!(golden_names.len(), names.len(), "golden file has {golden_names:?}, the reproductions are {names:?}");
    for name in names {
        assert!(actual[name].as_array().is_some_and(|f| !f.is_empty()), "{name}: no findings");
        assert_eq!(
            actual[name], golden[name],
            "{name}: the findings differ from tests/golden/findings.json\n(if the findings or the committed results changed on purpose: TAWDI_BLESS=1 cargo test -p tawdi-tests --test findings)"
        );
    }
}

/// The committed `results.md` of each reproduction made by the current report
/// code is what that code renders from its committed `results.json`: a
/// report edited by hand, or report code changed without regenerating the
/// runs, fails here. Each configuration of the β sweep
/// (`excavation-beta/`) is such a report too.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn committed_reports_are_what_the_code_renders_from_their_results() {
    const REPORTS: [(&str, &str); 5] = [
        ("reaching", include_str!("../../docs/results/reaching/results.md")),
        ("excavation", include_str!("../../docs/results/excavation/results.md")),
        ("excavation-in-sample", include_str!("../../docs/results/excavation-in-sample/results.md")),
        ("excavation-alpha2", include_str!("../../docs/results/excavation-alpha2/results.md")),
        ("excavation-alpha4", include_str!("../../docs/results/excavation-alpha4/results.md")),
    ];
    macro_rules! beta {
        ($($m:literal),*) => {
            [$((
                concat!("excavation-beta/beta=", $m),
                include_str!(concat!("../../docs/results/excavation-beta/beta=", $m, "/results.json")),
                include_str!(concat!("../../docs/results/excavation-beta/beta=", $m, "/results.md")),
            )),*]
        };
    }
    let sweep = beta!("0.1", "0.3", "1", "3", "1000000");
    let reports = REPORTS.iter().map(|(name, md)| {
        let json = REPRODUCTIONS.iter().find(|(n, _)| n == name).map(|(_, j)| *j).expect("a committed results.json");
        (*name, json, *md)
    });
    for (name, json, committed) in reports.chain(sweep) {
        let results: Results = serde_json::from_str(json).unwrap_or_else(|e| panic!("{name}: {e}"));
        let rendered = tawdi_research::markdown::findings_markdown(&results);
        assert!(
            rendered == committed,
            "{name}: docs/results/{name}/results.md is not what the report code renders from its results.json \
             (regenerate the run with the command in docs/results/README.md)"
        );
    }
}
