//! Cross-crate tests live in `tests/tests/`; this library holds shared helpers:
//! the run fingerprint compared between native and the browser, and (natively)
//! a tiny WebDriver client and static file server for the end-to-end page test.

use serde_json::{Value, json};
use tawdi::alg1::{Method, MethodConfig, run};
use tawdi::{PolicyConfig, TaskKind};

#[cfg(not(target_arch = "wasm32"))]
pub mod webdriver;

/// The seed of the parity runs.
pub const PARITY_SEED: u64 = 7;

/// A short protocol that still trains a policy and estimates Σ.
pub fn parity_config(task: TaskKind) -> MethodConfig {
    let defaults = task.scenario().defaults;
    MethodConfig {
        iterations: 2,
        tests_per_iteration: 2,
        policy: PolicyConfig { epochs: 4, ..Default::default() },
        ..MethodConfig::for_task(&defaults)
    }
}

/// FNV-1a, 64 bit: a fingerprint of bytes that is the same everywhere.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// What a run of `method` on `task` produced: every test achievement, every
/// Σ trace and training loss, bit for bit, and a hash of the trained
/// policy's safetensors bytes and of the data set's JSON Lines.
pub fn fingerprint(task: TaskKind, method: Method) -> Value {
    let config = parity_config(task);
    let record = run(&mut task.scenario(), method, &config, PARITY_SEED);
    let bits = |xs: &[f64]| xs.iter().map(|x| format!("{:016x}", x.to_bits())).collect::<Vec<_>>();
    let iterations: Vec<Value> = record
        .iterations
        .iter()
        .map(|it| {
            json!({
                "test_achievements": bits(&it.test_achievements),
                "collected_achievements": bits(&it.collected_achievements),
                "sigma_trace": bits(&[it.sigma_trace, it.next_sigma_trace]),
                "train_losses": bits(&it.train_losses),
                "policy_weights": bits(&it.policy_weights),
            })
        })
        .collect();
    let policy = record.policy.as_ref().map(|p| format!("{:016x}", fnv1a(&p.to_safetensors())));
    let dataset = record.dataset.to_jsonl().map(|s| format!("{:016x}", fnv1a(s.as_bytes()))).unwrap_or_default();
    let last =
        record.iterations.last().map(|it| it.test_achievements.iter().sum::<f64>() / it.test_achievements.len() as f64);
    json!({
        "task": task.name(),
        "method": method.name(),
        "seed": PARITY_SEED,
        // Human-readable, not compared bit for bit.
        "last_mean_test_achievement": last,
        "iterations": iterations,
        "policy_fnv1a": policy,
        "dataset_fnv1a": dataset,
    })
}

/// The methods whose runs are compared: the paper's method, a plain
/// baseline and DAgger (the three code paths: weighted + noise, uniform,
/// learner-driven).
pub const PARITY_METHODS: [Method; 3] = [Method::TawDi, Method::BcAll, Method::Dagger];

/// Fingerprints of every task × parity method, as in `tests/golden/parity.json`.
pub fn all_fingerprints() -> Value {
    let mut out = serde_json::Map::new();
    for task in TaskKind::ALL {
        for method in PARITY_METHODS {
            out.insert(format!("{}/{}", task.name(), method.name()), fingerprint(*task, method));
        }
    }
    Value::Object(out)
}

/// Compare fingerprints with the golden file; `Err` lists the differences.
pub fn compare_with_golden(actual: &Value, golden: &Value) -> Result<(), String> {
    let mut problems = Vec::new();
    let (Some(a), Some(g)) = (actual.as_object(), golden.as_object()) else {
        return Err("fingerprints are not JSON objects".into());
    };
    for (key, value) in a {
        match g.get(key) {
            None => problems.push(format!("{key}: missing from the golden file")),
            Some(gv) => {
                let mut av = value.clone();
                let mut gv = gv.clone();
                // Only the bit patterns count.
                av.as_object_mut().map(|o| o.remove("last_mean_test_achievement"));
                gv.as_object_mut().map(|o| o.remove("last_mean_test_achievement"));
                if av != gv {
                    problems.push(format!("{key}: differs\n  actual: {av}\n  golden: {gv}"));
                }
            }
        }
    }
    for key in g.keys() {
        if !a.contains_key(key) {
            problems.push(format!("{key}: in the golden file but not computed"));
        }
    }
    if problems.is_empty() { Ok(()) } else { Err(problems.join("\n")) }
}
