//! `tawdi`: the project's native command line.
//!
//! - `tawdi reproduce …` runs the paper's protocol for every method over many
//!   seeds and writes `results.json` and SVG plots ([`reproduce`]).
//! - The excavator bridge commands (`emulate`, `teleop`, `record`, `train`,
//!   `deploy`, `replay`, `export`) link the same core to a robot.

mod report;
mod reproduce;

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
    /// Serve the core simulator as an emulated robot over UDP (fault knobs included).
    Emulate(tawdi_bridge::cli::EmulateArgs),
    /// Drive the robot by hand (keyboard, or gamepad with the `gamepad` feature), optionally recording.
    Teleop(tawdi_bridge::cli::TeleopArgs),
    /// Record demonstrations of iteration k with Σ_k injected (scripted demonstrators).
    Record(tawdi_bridge::cli::RecordArgs),
    /// Weights, policy π^k and Σ_{k+1} from recorded episodes (the simulator's own functions).
    Train(tawdi_bridge::cli::TrainArgs),
    /// Run a trained policy on the robot (deadman required).
    Deploy(tawdi_bridge::cli::DeployArgs),
    /// Replay a recorded episode on the robot, or --dry-run on the simulator.
    Replay(tawdi_bridge::cli::ReplayArgs),
    /// Export episodes to MCAP for Foxglove.
    Export(tawdi_bridge::cli::ExportArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Reproduce(args) => reproduce::main(args),
        Command::Emulate(args) => tawdi_bridge::cli::emulate(args),
        Command::Teleop(args) => tawdi_bridge::cli::teleop(args),
        Command::Record(args) => tawdi_bridge::cli::record(args),
        Command::Train(args) => tawdi_bridge::cli::train(args),
        Command::Deploy(args) => tawdi_bridge::cli::deploy(args),
        Command::Replay(args) => tawdi_bridge::cli::replay(args),
        Command::Export(args) => tawdi_bridge::cli::export(args),
    }
}
