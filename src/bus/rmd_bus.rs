//! The issue-5 RMD backend behind the loop's [`Bus`] trait: 0xA4 absolute
//! position with the channel's speed cap each tick, the motors' own 0xB3
//! communication watchdog armed at start, present angles read at start so
//! the first command ramps from where each motor is, 0x80 to switch off.

use super::can::CanPort;
use super::rmd::{MotorSetup, Rmd};
use super::{Bus, BusChannel, BusError};

/// A chain of RMD motors as a [`Bus`].
pub struct RmdBus<P: CanPort> {
    motors: Rmd<P>,
    angles: Vec<i32>,
    /// The motors stop by themselves when no command arrives for this long.
    pub watchdog_ms: u32,
    /// The speed cap sent with each 0xA4, above the host's own limit.
    pub margin: f64,
}

impl<P: CanPort> RmdBus<P> {
    pub fn new(motors: Rmd<P>, watchdog_ms: u32) -> Self {
        RmdBus {
            motors,
            angles: Vec::new(),
            watchdog_ms,
            margin: 1.25,
        }
    }
}

impl<P: CanPort> Bus for RmdBus<P> {
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError> {
        // Native units are 0.01°; the speed cap is in whole dps.
        let setup: Vec<MotorSetup> = channels
            .iter()
            .map(|c| MotorSetup {
                id: c.id as u8,
                max_dps: (c.max_velocity / 100.0 * self.margin)
                    .ceil()
                    .clamp(1.0, 65535.0) as u16,
                watchdog_ms: self.watchdog_ms,
            })
            .collect();
        let missing = self.motors.start(&setup)?;
        if let Some(&id) = missing.first() {
            return Err(BusError::Timeout { id: u32::from(id) });
        }
        self.angles = vec![0; channels.len()];
        self.read(present)?;
        Ok(())
    }

    fn write(&mut self, targets: &[f64]) -> Result<(), BusError> {
        for (a, &t) in self.angles.iter_mut().zip(targets) {
            *a = t.round() as i32;
        }
        self.motors.write_positions(&self.angles)?;
        Ok(())
    }

    fn read(&mut self, present: &mut [f64]) -> Result<bool, BusError> {
        // The 0xA4 replies of the last write carry the angles (whole
        // degrees); no extra traffic is needed.
        for (i, p) in present.iter_mut().enumerate() {
            *p = self
                .motors
                .feedback(i)
                .map_or(f64::NAN, |f| f64::from(f.angle_centideg));
        }
        Ok(true)
    }

    fn torque(&mut self, on: bool) -> Result<(), BusError> {
        if !on {
            self.motors.motors_off()?;
        }
        Ok(())
    }
}
