//! Joint state from motion capture: NatNet frames → joint angles and velocities.
//!
//! OptiTrack Motive streams NatNet over UDP; the bridge turns its frames of
//! data into the excavator's joint state in three steps, one file each:
//!
//! - `wire.rs`: the packet format, [`decode_frame`] and [`encode_frame`]
//!   ([`Frame`], [`RigidBody`], [`Version`]; a packet that is not a usable
//!   frame is a [`NatNetError`]);
//! - `joints.rs`: rigid-body orientations → joint angles ([`Quat`],
//!   [`JointModel`]) and filtered joint velocities ([`VelocityEstimator`]),
//!   giving a [`JointState`]; [`chain_frame`] is the emulator's side;
//! - `receiver.rs`: the UDP socket that does both per datagram
//!   ([`MocapReceiver`]).

mod joints;
mod receiver;
mod wire;

pub use joints::{JointModel, JointState, Quat, VelocityEstimator, chain_frame, wrap};
pub use receiver::MocapReceiver;
pub use wire::{Frame, NAT_FRAMEOFDATA, NatNetError, RigidBody, Version, decode_frame, encode_frame};
