//! The `Bus` trait and the backends: the last stage of the data flow, turning
//! one tick's channel targets (native device units) into bytes on a port and
//! reading positions back.
//!
//! A backend knows nothing of FAPs or rigs: it is handed [`BusChannel`]s (id
//! and limits in device units) once, at start, and then a slice of targets per
//! tick. Exactly one thread owns a backend (the control loop's bus thread), so
//! the trait needs `Send` but never `Sync`.
//!
//! - [`protocol2`]: our own Protocol 2.0 encoder and decoder (Sync Write, Sync
//!   Read, Write), generic over any `Read + Write` link, and the [`Bus`] the
//!   loop drives the in-process emulator with. The emulator in animatron-sim
//!   decodes with its own code, so the two check each other.
//! - [`memory`]: a test double that remembers what it was sent.
//! - [`sim`]: attaches a rig's buses to animatron-sim's emulators in process.
//! - [`dynamixel`] (on `dynamixel2`), [`maestro`] (on `serialport`), [`rmd`]
//!   over [`can`] (SocketCAN or [`slcan`]): the hardware backends, each behind
//!   [`Bus`].
//! - [`hw`]: attaches a rig's buses to those backends, on the rig's ports or
//!   on emulators behind ptys and socket pairs (`--bus sim`).

pub mod can;
pub mod capture;
pub mod dynamixel;
pub mod hw;
pub mod maestro;
pub mod memory;
pub mod ports;
pub mod protocol2;
pub mod rmd;
pub mod sim;
pub mod slcan;

use std::io;

/// What a backend needs to know of one channel, in the device's native unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusChannel {
    /// Dynamixel id, Maestro channel or RMD motor id.
    pub id: u32,
    pub min: f64,
    pub max: f64,
    /// Native units per second and per second squared (the host's limits;
    /// a device with its own profile limits gets these, with a margin).
    pub max_velocity: f64,
    pub max_acceleration: f64,
    /// Where a device that cannot report its position is assumed to be.
    pub home: f64,
}

/// A failed transfer. The variants carry no heap data so the tick can
/// report an error without allocating.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("i/o error on the bus: {0}")]
    Io(#[from] io::Error),
    #[error("device {id} did not answer in time")]
    Timeout { id: u32 },
    #[error("device {id}: {what}")]
    Protocol { id: u32, what: &'static str },
    #[error("device {id} reported error {code:#04x}{}", if *.alert { " with a hardware alert" } else { "" })]
    Device { id: u32, code: u8, alert: bool },
    #[error("{0}")]
    Unsupported(&'static str),
}

/// One bus backend. Called only from the bus's own thread.
pub trait Bus: Send {
    /// Prepare the devices before the first target: set the device's own
    /// limits where it has them, read present positions into `present` (NaN
    /// where the device cannot tell), then enable torque.
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError>;

    /// Send one tick's targets, one per channel in the order given to `start`.
    fn write(&mut self, targets: &[f64]) -> Result<(), BusError>;

    /// Read present positions into `present`. Returns `Ok(false)` when the
    /// device has no feedback (nothing is written). Channels that did not
    /// answer are set to NaN and the error names the first of them.
    fn read(&mut self, present: &mut [f64]) -> Result<bool, BusError>;

    /// Torque on or off on every channel.
    fn torque(&mut self, on: bool) -> Result<(), BusError>;

    /// The faults seen during the run, each once, worded for the operator
    /// with its device and kind (`servo 5 stopped answering at 1.23 s`).
    /// Called after the run, off the tick path.
    fn faults(&mut self) -> Vec<String> {
        Vec::new()
    }
}

impl<B: Bus + ?Sized> Bus for Box<B> {
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError> {
        (**self).start(channels, present)
    }
    fn write(&mut self, targets: &[f64]) -> Result<(), BusError> {
        (**self).write(targets)
    }
    fn read(&mut self, present: &mut [f64]) -> Result<bool, BusError> {
        (**self).read(present)
    }
    fn torque(&mut self, on: bool) -> Result<(), BusError> {
        (**self).torque(on)
    }
    fn faults(&mut self) -> Vec<String> {
        (**self).faults()
    }
}
