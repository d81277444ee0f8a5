//! Picks the golden fingerprints the parity test compares with:
//! `$TAWDI_PARITY_GOLDEN` if set (`cargo xtask test` points it at the native
//! fingerprints it has just computed, so the browser is compared with native
//! in the same run), else the checked-in `golden/parity.json`.

fn main() {
    println!("cargo:rerun-if-env-changed=TAWDI_PARITY_GOLDEN");
    let source = std::env::var("TAWDI_PARITY_GOLDEN").unwrap_or_else(|_| "golden/parity.json".to_string());
    println!("cargo:rerun-if-changed={source}");
    let out = std::path::Path::new(&std::env::var("OUT_DIR").expect("OUT_DIR")).join("parity-golden.json");
    let text = std::fs::read_to_string(&source).unwrap_or_else(|e| panic!("reading {source}: {e}"));
    std::fs::write(&out, text).expect("writing the golden copy");
}
