//! The rig's buses on real ports: issue 5's backends (dynamixel2, the
//! Maestro over a serial port, RMD over SocketCAN or SLCAN) behind the
//! loop's [`Bus`] trait, opened from the rig's bus settings.

use std::path::Path;

use super::can::{Slcan, SocketCan};
use super::dynamixel::{DxlError, Dynamixel, ServoSetup, Timing};
use super::maestro::{Board, Framing, Maestro};
use super::maestro_bus::MaestroBus;
use super::protocol2::{profile_acceleration, profile_velocity};
use super::rmd::Rmd;
use super::rmd_bus::RmdBus;
use super::{Bus, BusChannel, BusError};
use crate::rig::{BusKind, Rig};

/// Device profile limits are set this much above the host's, so the
/// servo's own profile is a net under the host's ramp, not a second ramp.
pub const PROFILE_MARGIN: f64 = 1.25;

fn dxl(e: DxlError) -> BusError {
    BusError::Io(std::io::Error::other(e.to_string()))
}

/// issue 5's dynamixel2 backend as a [`Bus`]. Servos that do not answer
/// Ping at start are left out (the rest of the face runs); they read NaN.
pub struct DynamixelBus {
    dxl: Dynamixel,
    goals: Vec<i32>,
}

impl DynamixelBus {
    pub fn new(dxl: Dynamixel) -> Self {
        DynamixelBus {
            dxl,
            goals: Vec::new(),
        }
    }
}

impl Bus for DynamixelBus {
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError> {
        let setups: Vec<ServoSetup> = channels
            .iter()
            .map(|c| ServoSetup {
                id: c.id as u8,
                model: None,
                min: c.min.floor() as i32,
                max: c.max.ceil() as i32,
                profile_velocity: profile_velocity(c.max_velocity * PROFILE_MARGIN),
                profile_acceleration: profile_acceleration(c.max_acceleration * PROFILE_MARGIN),
            })
            .collect();
        self.dxl.start(&setups).map_err(dxl)?;
        self.goals = vec![0; channels.len()];
        for (i, p) in present.iter_mut().enumerate() {
            *p = self
                .dxl
                .feedback(i)
                .map_or(f64::NAN, |f| f64::from(f.position));
        }
        Ok(())
    }

    fn write(&mut self, targets: &[f64]) -> Result<(), BusError> {
        for (g, &t) in self.goals.iter_mut().zip(targets) {
            *g = t.round() as i32;
        }
        self.dxl.write_goals(&self.goals).map_err(dxl)
    }

    fn read(&mut self, present: &mut [f64]) -> Result<bool, BusError> {
        self.dxl.read_feedback().map_err(dxl)?;
        for (i, p) in present.iter_mut().enumerate() {
            *p = match self.dxl.feedback(i) {
                Some(f) if self.dxl.misses(i) == 0 => f64::from(f.position),
                _ => f64::NAN,
            };
        }
        Ok(true)
    }

    fn torque(&mut self, on: bool) -> Result<(), BusError> {
        self.dxl.torque(on).map_err(dxl)
    }
}

/// The Mini Maestro with enough channels for the bus.
pub fn maestro_board(rig: &Rig, bus: usize) -> Board {
    match rig.bus_channels(bus).map(|c| c.id).max().unwrap_or(0) {
        0..=11 => Board::Mini12,
        12..=17 => Board::Mini18,
        _ => Board::Mini24,
    }
}

/// Open bus `bus` of `rig` on its port or interface.
pub fn open(rig: &Rig, bus: usize) -> Result<Box<dyn Bus>, BusError> {
    let b = &rig.buses[bus];
    let port = b.port.as_deref().unwrap_or("");
    Ok(match b.kind {
        BusKind::Dynamixel => {
            let timing = Timing {
                return_delay: (b.return_delay_us / 2).min(254) as u8,
                ..Timing::default()
            };
            let d =
                Dynamixel::open(Path::new(port), b.baud, b.channels.len(), timing).map_err(dxl)?;
            Box::new(DynamixelBus::new(d))
        }
        BusKind::Maestro => {
            let m = Maestro::open(
                port,
                b.baud,
                maestro_board(rig, bus),
                Framing::Pololu { device: b.device },
            )?;
            Box::new(MaestroBus::new(m))
        }
        BusKind::RmdSocketcan => {
            let iface = b.interface.as_deref().unwrap_or("can0");
            let s = SocketCan::open(iface)?;
            Box::new(RmdBus::new(Rmd::new(s, b.bitrate), watchdog_ms(rig)))
        }
        BusKind::RmdSlcan => {
            let s = Slcan::open(port, b.bitrate)?;
            Box::new(RmdBus::new(Rmd::new(s, b.bitrate), watchdog_ms(rig)))
        }
    })
}

/// The RMD motors' own watchdog: the rig's input watchdog, so a silent
/// controller and a silent source stop the head within the same time.
pub fn watchdog_ms(rig: &Rig) -> u32 {
    rig.safety
        .watchdog
        .as_millis()
        .clamp(1, u128::from(u32::MAX)) as u32
}
