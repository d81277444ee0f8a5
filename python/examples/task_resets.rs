//! The Rust task's own resets, for the Python suite to compare with
//! (`python/tests/test_envs.py`): for a task and seeds, one line per seed,
//! `seed` then each entry of `s_0` as its `f32` bits in hex (exact).
//!
//! `cargo run -p tawdi-python --example task_resets -- reaching 0 1 2`

use std::process::ExitCode;

use tawdi::TaskKind;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((task, seeds)) = args.split_first() else {
        eprintln!("usage: task_resets <task> <seed>...");
        return ExitCode::from(2);
    };
    let kind: TaskKind = match task.parse() {
        Ok(k) => k,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let mut scenario = kind.scenario();
    for s in seeds {
        let Ok(seed) = s.parse::<u64>() else {
            eprintln!("seed {s:?} is not a u64");
            return ExitCode::from(2);
        };
        scenario.task.reset(seed);
        let mut obs = vec![0.0f32; kind.info().obs_dim];
        scenario.task.observe(&mut obs);
        let bits: Vec<String> = obs.iter().map(|v| format!("{:08x}", v.to_bits())).collect();
        println!("{seed} {}", bits.join(" "));
    }
    ExitCode::SUCCESS
}
