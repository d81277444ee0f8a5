//! `tawdi_bridge`: the same core on a real excavator.
//!
//! The bridge links the pure `tawdi` core (policy, weights, Σ estimate,
//! trajectories) to a robot over a documented wire protocol, and serves the
//! core's simulator as an emulated robot for tests on 127.0.0.1. Reading
//! order:
//!
//! - [`protocol`] and [`transport`]: datagrams (`docs/protocol.md`);
//! - [`emulator`]: the simulated robot with its fault knobs;
//! - [`link`]: the bridge's view of the robot (resets, commands, gaps);
//! - [`safety`]: the layer between every command source and the robot;
//! - [`clock`]: the fixed-rate control loop;
//! - [`episode`]: one episode, tick by tick; [`recorder`]: crash-safe logs;
//! - [`train`]: Alg. 1's updates from recorded episodes; [`replay`];
//! - sensors: [`natnet`] (motion capture → joint angles), [`depth`]
//!   (depth image → height profile), the mass sensor as a protocol message;
//! - [`teleop`]: operator input; [`mcap`]: export for Foxglove;
//! - [`args`]: the checks of every number on the command line and in the
//!   configuration; [`config`]: TOML; [`fsio`]: atomic writes and bounded
//!   reads; [`tasks`]: what the bridge needs of a task.
//!
//! A library without a command line: the `tawdi` binary (package
//! `tawdi-cli`) parses the flags and drives it. Tasks are
//! [`tawdi::TaskKind`]s throughout; names are parsed at the edges (the TOML
//! configuration, the CLI, a trajectory file's header, the robot's reset
//! acknowledgement). Threads and `std::net` only: no async runtime.

pub mod args;
pub mod clock;
pub mod config;
pub mod depth;
pub mod emulator;
pub mod episode;
pub mod fsio;
pub mod link;
pub mod mcap;
pub mod natnet;
pub mod protocol;
pub mod recorder;
pub mod replay;
pub mod safety;
pub mod tasks;
pub mod teleop;
pub mod train;
pub mod transport;
