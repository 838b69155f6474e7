//! animatron-sim: the hardware, seen from outside.
//!
//! This crate stands in for the servo bus at the far right of the data flow
//! (`backend ─► port ─► device`). It knows nothing of animatron: it only speaks
//! the devices' wire protocols, so the controller's real backends cannot tell
//! it from hardware.
//!
//! - [`clock`]: real or simulated time, shared by everything below.
//! - [`wire`]: the [`Device`] trait and the wire-time model (10 bits per byte plus return delays).
//! - [`dxl`]: Dynamixel Protocol 2.0 X-series servos on a bus ([`DxlBus`]).
//! - [`can`]: CAN frames and bus, RMD-X motors, the SLCAN adapter, the socket-pair CAN socket.
//! - [`maestro`]: the Pololu Maestro ([`maestro::Maestro`]).
//! - [`physics`]: profile, lag, heat and overload.
//! - [`link`]: an in-process `Read + Write` link to a device ([`ByteLink`]).
//! - [`fault`]: scripted faults.
//! - [`capture`]: recording traffic, and replaying a recording to a client.
//! - [`pty`]: a device served on a pseudo-terminal ([`pty::PtyServer`]).
//! - [`rig`]: the device list file.

pub mod can;
pub mod capture;
pub mod clock;
pub mod dxl;
pub mod fault;
pub mod link;
pub mod maestro;
pub mod physics;
pub mod pty;
pub mod rig;
pub mod serve;
pub mod wire;

pub use capture::{Capture, Divergence, Recorder, Replayer};
pub use clock::{Clock, Nanos, RealClock, SimClock};
pub use dxl::{DxlBus, Model, ServoState};
pub use fault::{Fault, FaultKind, FaultPlan};
pub use link::ByteLink;
pub use pty::PtyServer;
pub use rig::DeviceList;
pub use wire::{Device, Reply};
