//! Native and the browser give the same numbers for the same seed.
//!
//! Both sides compare their runs, bit for bit, with golden fingerprints:
//! - natively: `cargo test -p tawdi-tests --test parity`;
//! - in headless Chromium: `cargo test -p tawdi-tests --test parity
//!   --target wasm32-unknown-unknown` with
//!   `CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner`.
//!
//! `cargo xtask test` computes the native fingerprints first
//! (`TAWDI_BLESS_TO=<file>`) and builds the browser test against that file
//! (`TAWDI_PARITY_GOLDEN=<file>`, see `build.rs`): the browser is compared
//! with native in the same run. Without it, both compare with the checked-in
//! `tests/golden/parity.json`, produced natively by
//! `TAWDI_BLESS=1 cargo test -p tawdi-tests --test parity` (re-run that only
//! when the core's numbers change on purpose).

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

use tawdi::TaskKind;
use tawdi::alg1::{Session, run};

const GOLDEN: &str = include_str!(concat!(env!("OUT_DIR"), "/parity-golden.json"));

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn runs_match_the_golden_fingerprints() {
    let actual = tawdi_tests::all_fingerprints();
    #[cfg(not(target_arch = "wasm32"))]
    {
        let target = match (std::env::var_os("TAWDI_BLESS_TO"), std::env::var_os("TAWDI_BLESS")) {
            (Some(path), _) => Some(std::path::PathBuf::from(path)),
            (None, Some(_)) => Some(concat!(env!("CARGO_MANIFEST_DIR"), "/golden/parity.json").into()),
            (None, None) => None,
        };
        if let Some(path) = target {
            std::fs::write(&path, serde_json::to_string_pretty(&actual).unwrap() + "\n").unwrap();
            eprintln!("wrote the native fingerprints to {}", path.display());
            return;
        }
    }
    let golden: serde_json::Value = serde_json::from_str(GOLDEN).expect("the golden file is JSON");
    if let Err(e) = tawdi_tests::compare_with_golden(&actual, &golden) {
        panic!("{e}\n(if the core changed on purpose: TAWDI_BLESS=1 cargo test -p tawdi-tests --test parity)");
    }
}

/// The tick-based session the app uses gives the readable loop's numbers,
/// on every task (in the browser too).
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn sliced_session_equals_the_loop_on_every_task() {
    for task in TaskKind::ALL {
        let config = tawdi_tests::parity_config(*task);
        let method = tawdi::Method::TawDi;
        let reference = run(&mut task.scenario(), method, &config, 3);
        let mut session = Session::new(task.scenario(), method, config, 3);
        session.batches_per_tick = 2;
        session.run_to_end();
        assert_eq!(session.learner().history(), reference.iterations, "{}", task.name());
        assert!(session.learner().policy().is_some());
    }
}
