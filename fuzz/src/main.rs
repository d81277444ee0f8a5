//! `tawdi-fuzz [--seconds S] [--seed N] [--per-input-ms M] [--findings DIR] [TARGET...]`:
//! fuzz every parser (or the named ones) for `S` seconds in total, print a
//! markdown table, exit non-zero on any panic, hang or broken round trip.
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use tawdi_fuzz::{Budget, quiet_panics, run_target, table, targets};

fn value<T: std::str::FromStr>(args: &mut impl Iterator<Item = String>, flag: &str) -> Result<T> {
    let v = args.next().with_context(|| format!("{flag} needs a value"))?;
    v.parse().ok().with_context(|| format!("{flag}: not a valid value: {v}"))
}

fn main() -> Result<()> {
    let mut seconds = 30.0f64;
    let mut seed = 1u64;
    let mut per_input_ms = 2000u64;
    let mut findings = PathBuf::from("target/fuzz-findings");
    let mut only: Vec<String> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => seconds = value(&mut args, "--seconds")?,
            "--seed" => seed = value(&mut args, "--seed")?,
            "--per-input-ms" => per_input_ms = value(&mut args, "--per-input-ms")?,
            "--findings" => findings = value(&mut args, "--findings")?,
            "-h" | "--help" => {
                println!("tawdi-fuzz [--seconds S] [--seed N] [--per-input-ms M] [--findings DIR] [TARGET...]");
                return Ok(());
            }
            t if !t.starts_with('-') => only.push(t.to_string()),
            other => bail!("unknown flag {other}"),
        }
    }
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 7.0 * 86400.0) {
        bail!("--seconds must be in (0, 604800] (one week), got {seconds}");
    }
    if !(1..=600_000).contains(&per_input_ms) {
        bail!("--per-input-ms must be in [1, 600000], got {per_input_ms}");
    }
    let all = targets::all();
    let names: Vec<&str> = all.iter().map(|t| t.name).collect();
    if let Some(bad) = only.iter().find(|n| !names.contains(&n.as_str())) {
        bail!("no target {bad}; targets: {}", names.join(", "));
    }
    let chosen: Vec<_> = all.iter().filter(|t| only.is_empty() || only.iter().any(|n| n == t.name)).collect();
    let budget = Budget {
        duration: Duration::from_secs_f64(seconds / chosen.len() as f64),
        per_input: Duration::from_millis(per_input_ms),
        ..Default::default()
    };
    quiet_panics();
    let mut reports = Vec::new();
    for (i, t) in chosen.iter().enumerate() {
        let r = run_target(t, &budget, seed.wrapping_add(i as u64), Some(&findings));
        eprintln!(
            "[fuzz] {}: {} inputs, {} panics, {} hangs, {} failures{}",
            r.target,
            r.inputs,
            r.panics,
            r.hangs,
            r.failures,
            r.first_finding.as_deref().map(|f| format!(" (first: {f})")).unwrap_or_default()
        );
        reports.push(r);
    }
    print!("{}", table(&reports));
    let total: u64 = reports.iter().map(|r| r.inputs).sum();
    println!("\n{total} inputs in {seconds:.0} s, seed {seed}, per-input limit {per_input_ms} ms");
    if reports.iter().any(|r| !r.clean()) {
        eprintln!("[fuzz] findings written to {}", findings.display());
        // A hung worker thread cannot be joined: leave without waiting for it.
        std::process::exit(1);
    }
    Ok(())
}
