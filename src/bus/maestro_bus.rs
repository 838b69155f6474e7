//! The issue-5 Maestro backend behind the loop's [`Bus`] trait: targets in
//! quarter-µs, the board's own speed and acceleration limits set before the
//! first target (a hobby servo reports nothing, so the board must not jump
//! at full speed), no feedback, and "torque off" as Set Target 0 (the board
//! stops sending pulses).

use std::io::{Read, Write};

use super::maestro::{ChannelSetup, Maestro, acceleration_units, speed_units};
use super::{Bus, BusChannel, BusError};

/// A Maestro board as a [`Bus`].
pub struct MaestroBus<P: Read + Write + Send> {
    board: Maestro<P>,
    targets: Vec<u16>,
    /// Board limits are set this much above the host's, so the board is a
    /// safety net that never shapes normal motion.
    pub margin: f64,
}

impl<P: Read + Write + Send> MaestroBus<P> {
    pub fn new(board: Maestro<P>) -> Self {
        MaestroBus {
            board,
            targets: Vec::new(),
            margin: 1.25,
        }
    }

    pub fn board(&self) -> &Maestro<P> {
        &self.board
    }

    pub fn board_mut(&mut self) -> &mut Maestro<P> {
        &mut self.board
    }
}

impl<P: Read + Write + Send> Bus for MaestroBus<P> {
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError> {
        // Native units are quarter-µs; the board's helpers take µs.
        let setup: Vec<ChannelSetup> = channels
            .iter()
            .map(|c| ChannelSetup {
                channel: c.id as u8,
                speed: speed_units(c.max_velocity / 4.0 * self.margin),
                acceleration: acceleration_units(c.max_acceleration / 4.0 * self.margin),
            })
            .collect();
        self.board.start(&setup)?;
        self.targets = vec![0; channels.len()];
        present.fill(f64::NAN);
        Ok(())
    }

    fn write(&mut self, targets: &[f64]) -> Result<(), BusError> {
        for (t, &v) in self.targets.iter_mut().zip(targets) {
            *t = v.round().clamp(1.0, 16383.0) as u16;
        }
        self.board.write_targets(&self.targets)?;
        Ok(())
    }

    fn read(&mut self, _present: &mut [f64]) -> Result<bool, BusError> {
        Ok(false)
    }

    fn torque(&mut self, on: bool) -> Result<(), BusError> {
        if !on {
            self.targets.fill(0);
            self.board.write_targets(&self.targets)?;
        }
        Ok(())
    }
}
