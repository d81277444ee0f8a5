//! The excavation task's properties, measured: demonstrator levels and
//! depths, step cost, disturbed demonstrations at a quarter, half, once and
//! twice the Σ cap, and how well the 64-64 policy imitates the optimal
//! demonstrator (8 demonstrations to train, 2 held out).
//!
//! `cargo run --release -p tawdi --example excavation_diagnostics [seeds]`
//! (`EXCAVATION_PARAMS`, JSON, changes the task)
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_types,
    reason = "a program around the core, not the core: it times, reads the environment and writes files (core/clippy.toml)"
)]
use std::time::Instant;

use tawdi::excavation::ExcavationParams;
use tawdi::excavation::diagnostics::{
    demonstrations, imitation_cross_validation, imitation_fit, isotropic_sigma, summarize_outcomes,
};
use tawdi::linalg::Matrix;

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(10);
    // `EXCAVATION_PARAMS` (JSON, missing fields at their defaults) changes the task.
    let mut params = ExcavationParams::from_override(std::env::var("EXCAVATION_PARAMS").ok().as_deref())
        .unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
    if let Some(f) = std::env::args().nth(2).and_then(|a| a.parse().ok()) {
        params.digging_force_reference = f;
    }
    if let Some(r) = std::env::args().nth(3).and_then(|a| a.parse().ok()) {
        params.particle_radius = r;
    }
    if let Some(s) = std::env::args().nth(4).and_then(|a| a.parse().ok()) {
        params.support_point_noise = s;
    }
    let seeds: Vec<u64> = (0..n).collect();
    let cap = tawdi::excavation::scenario().defaults.max_disturbance_trace.unwrap_or(0.1);
    let t0 = Instant::now();
    let clean: Vec<_> = (0..2).map(|w| demonstrations(&params, w, &seeds, &Matrix::zeros(3))).collect();
    let secs = t0.elapsed().as_secs_f64();
    let steps = 2 * n as usize * params.horizon;
    println!(
        "particles {}  step cost {:.3} ms per control step ({} steps in {:.1} s)",
        tawdi::excavation::world::lattice(&params).len(),
        1e3 * secs / steps as f64,
        steps,
        secs
    );
    for (w, name) in ["optimal", "sub_optimal"].iter().enumerate() {
        let outcomes: Vec<_> = clean[w].iter().map(|(_, o)| o.clone()).collect();
        let (r, d) = summarize_outcomes(&outcomes);
        let rs: Vec<String> = outcomes.iter().map(|o| format!("{:.0}", o.achievement)).collect();
        let ds: Vec<String> = outcomes.iter().map(|o| format!("{:.2}", o.deepest_cut)).collect();
        println!("{name:12} R {:.0} ± {:.0} kg  [{}]", r.mean, r.std, rs.join(" "));
        println!("{name:12} deepest cut {:.2} ± {:.2} m  [{}]", d.mean, d.std, ds.join(" "));
    }
    let clean_mean = summarize_outcomes(&clean[0].iter().map(|(_, o)| o.clone()).collect::<Vec<_>>()).0.mean;
    // Twice the cap too: the cap is the largest trace that keeps ≥ 95 %
    // (docs/excavation.md), so the level above it should not.
    for level in [cap / 4.0, cap / 2.0, cap, 2.0 * cap] {
        let disturbed = demonstrations(&params, 0, &seeds, &isotropic_sigma(level));
        let outcomes: Vec<_> = disturbed.iter().map(|(_, o)| o.clone()).collect();
        let (r, d) = summarize_outcomes(&outcomes);
        let rs: Vec<String> = outcomes.iter().map(|o| format!("{:.0}", o.achievement)).collect();
        println!(
            "optimal at tr Σ = {level}: R {:.0} ± {:.0} kg ({:.1} % of clean), deepest {:.2} m, ≤ 0: {}  [{}]",
            r.mean,
            r.std,
            100.0 * r.mean / clean_mean,
            d.mean,
            outcomes.iter().filter(|o| o.achievement <= 0.0).count(),
            rs.join(" ")
        );
    }
    if n >= 10 {
        let trajs: Vec<_> = clean[0].iter().map(|(t, _)| t).collect();
        let fit = imitation_fit(&trajs[..8], &trajs[8..10], &Default::default());
        println!(
            "imitation (64-64, 8 train / 2 held out): in-sample MSE {:.5}, held-out {:.5}, label variance {:.4}",
            fit.in_sample_mse, fit.held_out_mse, fit.label_variance
        );
        let folds = imitation_cross_validation(&trajs[..10], 5, &Default::default());
        let mean = |f: fn(&tawdi::excavation::diagnostics::ImitationFit) -> f64| {
            folds.iter().map(f).sum::<f64>() / folds.len() as f64
        };
        let each: Vec<String> = folds.iter().map(|f| format!("{:.5}", f.held_out_mse)).collect();
        println!(
            "imitation, 5-fold (8 train / 2 held out each): in-sample MSE {:.5}, held-out {:.5} [{}], label variance {:.4}",
            mean(|f| f.in_sample_mse),
            mean(|f| f.held_out_mse),
            each.join(" "),
            mean(|f| f.label_variance)
        );
    }
}
