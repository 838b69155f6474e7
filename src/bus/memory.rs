//! A test double for [`Bus`]: it moves each channel to its target at once
//! (or not at all, for a device without feedback) and remembers the last
//! targets and how many ticks it saw, without allocating per tick.

use super::{Bus, BusChannel, BusError};

/// An in-memory bus.
#[derive(Debug, Default)]
pub struct MemoryBus {
    /// Positions the devices report at start (NaN: no feedback).
    pub initial: Vec<f64>,
    /// Whether `read` reports positions.
    pub feedback: bool,
    pub positions: Vec<f64>,
    pub last_targets: Vec<f64>,
    pub writes: u64,
    pub torque: Option<bool>,
}

impl MemoryBus {
    /// A bus whose devices start at `initial` and report their positions.
    pub fn new(initial: Vec<f64>) -> Self {
        MemoryBus {
            positions: initial.clone(),
            initial,
            feedback: true,
            ..Default::default()
        }
    }
}

impl Bus for MemoryBus {
    fn start(&mut self, channels: &[BusChannel], present: &mut [f64]) -> Result<(), BusError> {
        if self.initial.len() != channels.len() {
            self.initial = channels.iter().map(|c| c.home).collect();
        }
        self.positions = self.initial.clone();
        self.last_targets = vec![f64::NAN; channels.len()];
        if self.feedback {
            present.copy_from_slice(&self.positions);
        } else {
            present.fill(f64::NAN);
        }
        self.torque = Some(true);
        Ok(())
    }

    fn write(&mut self, targets: &[f64]) -> Result<(), BusError> {
        self.last_targets.copy_from_slice(targets);
        self.positions.copy_from_slice(targets);
        self.writes += 1;
        Ok(())
    }

    fn read(&mut self, present: &mut [f64]) -> Result<bool, BusError> {
        if !self.feedback {
            return Ok(false);
        }
        present.copy_from_slice(&self.positions);
        Ok(true)
    }

    fn torque(&mut self, on: bool) -> Result<(), BusError> {
        self.torque = Some(on);
        Ok(())
    }
}
