//! A test double for [`Bus`]: it moves each channel to its target at once
//! (or not at all, for a device without feedback) and remembers the last
//! targets and how many ticks it saw, without allocating per tick.

use std::io::{self, Read, Write};

use super::protocol2::{Encoder, inst};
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

/// A Dynamixel link that answers every Sync Read with canned status packets
/// and every other instruction with an empty status, from fixed buffers: the
/// protocol path without an emulator, for allocation tests and benchmarks.
pub struct CannedDxlLink {
    ids: Vec<u8>,
    replies: Vec<u8>,
    ack: Vec<u8>,
    out: Vec<u8>,
    pos: usize,
    serving: Serving,
}

#[derive(PartialEq)]
enum Serving {
    None,
    Positions,
    Ack(u8),
}

impl CannedDxlLink {
    pub fn new(ids: &[u8], position: u32) -> Self {
        let mut replies = Vec::new();
        let mut e = Encoder::new(64);
        for &id in ids {
            e.begin(id, inst::STATUS);
            e.push(0);
            e.push_u32(position);
            replies.extend_from_slice(e.finish());
        }
        CannedDxlLink {
            ids: ids.to_vec(),
            replies,
            ack: vec![0; 16],
            out: Vec::with_capacity(4096),
            pos: 0,
            serving: Serving::None,
        }
    }
}

impl Write for CannedDxlLink {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        self.out.clear();
        self.out
            .extend_from_slice(&b[..b.len().min(self.out.capacity())]);
        self.pos = 0;
        self.serving = match b.get(7) {
            Some(&inst::SYNC_READ) => Serving::Positions,
            Some(&inst::SYNC_WRITE) => Serving::None,
            _ => Serving::Ack(b[4]),
        };
        if let Serving::Ack(id) = self.serving {
            let mut e = Encoder::new(16);
            e.begin(id, inst::STATUS);
            e.push(0);
            let p = e.finish();
            self.ack[..p.len()].copy_from_slice(p);
            self.ack.truncate(p.len());
        }
        let _ = &self.ids;
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Read for CannedDxlLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let src: &[u8] = match self.serving {
            Serving::Positions => &self.replies,
            Serving::Ack(_) => &self.ack,
            Serving::None => &[],
        };
        let n = (src.len() - self.pos).min(buf.len());
        if n == 0 {
            return Err(io::Error::new(io::ErrorKind::TimedOut, "nothing to read"));
        }
        buf[..n].copy_from_slice(&src[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}
