//! `tawdi`: the project's native command line, a thin layer over the
//! libraries (clap lives only here).
//!
//! - `tawdi reproduce …` runs the paper's protocol for every method over many
//!   seeds and writes `results.json`, `results.md` and SVG plots
//!   ([`reproduce`], over `tawdi_research`); `--shard I/N` runs a slice of it
//!   and `tawdi merge` joins the slices; `--sweep FILE` runs a grid of
//!   configurations ([`sweep`]: the TOML edge).
//! - The excavator bridge commands (`emulate`, `teleop`, `record`, `train`,
//!   `deploy`, `replay`, `export`) link the same core to a robot ([`robot`],
//!   over `tawdi_bridge`).

mod files;
mod parameters;
mod progress;
mod reproduce;
mod robot;
mod sweep;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "tawdi", version, about = "TAW-DI: robust imitation learning from demonstrations of mixed quality")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's protocol for every method over N seeds; write results.json and plots.
    Reproduce(reproduce::Args),
    /// Merge the shards of a `reproduce --shard I/N` split into one report.
    Merge(reproduce::MergeArgs),
    /// Serve the core simulator as an emulated robot over UDP (fault knobs included).
    Emulate(robot::EmulateArgs),
    /// Drive the robot by hand (keyboard, or gamepad with the `gamepad` feature), optionally recording.
    Teleop(robot::TeleopArgs),
    /// Record demonstrations of iteration k with Σ_k injected (scripted demonstrators).
    Record(robot::RecordArgs),
    /// Weights, policy π^k and Σ_{k+1} from recorded episodes (the simulator's own functions).
    Train(robot::TrainArgs),
    /// Run a trained policy on the robot (deadman required).
    Deploy(robot::DeployArgs),
    /// Replay a recorded episode on the robot, or --dry-run on the simulator.
    Replay(robot::ReplayArgs),
    /// Export episodes to MCAP for Foxglove.
    Export(robot::ExportArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Reproduce(args) => reproduce::main(args),
        Command::Merge(args) => reproduce::merge(args),
        Command::Emulate(args) => robot::emulate(args),
        Command::Teleop(args) => robot::teleop(args),
        Command::Record(args) => robot::record(args),
        Command::Train(args) => robot::train(args),
        Command::Deploy(args) => robot::deploy(args),
        Command::Replay(args) => robot::replay(args),
        Command::Export(args) => robot::export(args),
    }
}
