//! Tuning aid for the reaching task: final achievement of a few methods for
//! several task parameterisations. `cargo run --release -p tawdi --example reaching_sweep`
use tawdi::alg1::{Method, MethodConfig, run};
use tawdi::reaching::{ReachingParams, scenario_with};
use tawdi::stats::summarize;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (noise, lambda, horizon) = (args[0], args[1], args[2] as usize);
    let params = ReachingParams { start_noise: noise, instability: lambda, horizon, ..Default::default() };
    let defaults = scenario_with(params.clone()).defaults;
    let config = MethodConfig::for_task(&defaults);
    for m in [Method::BcStar, Method::DartStar, Method::TawBc, Method::TawDi, Method::DartAll, Method::BcAll] {
        let fins: Vec<f64> = (0..6)
            .map(|s| {
                let r = run(&mut scenario_with(params.clone()), m, &config, s);
                summarize(&r.iterations.last().unwrap().test_achievements).mean
            })
            .collect();
        let traces: Vec<f64> = (0..1)
            .map(|s| run(&mut scenario_with(params.clone()), m, &config, s).iterations.last().unwrap().sigma_trace)
            .collect();
        println!(
            "noise {noise} λ {lambda} T {horizon} {:7} final {:.4} ± {:.4}  trΣ {:.5}",
            m.name(),
            summarize(&fins).mean,
            summarize(&fins).std,
            traces[0]
        );
    }
}
