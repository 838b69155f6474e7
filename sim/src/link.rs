//! An in-process serial link: a [`Device`] behind `std::io::Read + Write`, on any [`Clock`].
//!
//! It replaces the pty in unit tests and in the controller's own tests: the client writes request
//! bytes, which reach the device after their wire time; reply bytes become readable when the wire
//! model says they have arrived. On a [`crate::SimClock`] a read that would wait moves the clock
//! instead, so whole sessions run instantly and repeatably.

use crate::clock::{Clock, Nanos};
use crate::wire::{Device, Reply, wire_time};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::time::Duration;

/// A client's end of a serial line with `D` on the far end.
#[derive(Debug)]
pub struct ByteLink<D: Device, C: Clock> {
    device: D,
    clock: C,
    /// When the client's transmitter is free again (requests queue behind each other).
    tx_free: Nanos,
    pending: VecDeque<(Nanos, u8)>,
    replies: Vec<Reply>,
    timeout: Duration,
}

impl<D: Device, C: Clock> ByteLink<D, C> {
    /// A link to `device` on `clock`; reads give up after 10 ms without a byte.
    pub fn new(device: D, clock: C) -> Self {
        Self {
            device,
            clock,
            tx_free: 0,
            pending: VecDeque::new(),
            replies: Vec::new(),
            timeout: Duration::from_millis(10),
        }
    }

    /// How long a read waits for the first byte before `ErrorKind::TimedOut`.
    pub fn set_timeout(&mut self, t: Duration) {
        self.timeout = t;
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The device, mutably (to change state or faults mid-test).
    pub fn device_mut(&mut self) -> &mut D {
        &mut self.device
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// Bring the device up to the clock's present time (for observing state between transfers).
    pub fn sync(&mut self) {
        let now = self.clock.now();
        self.device.advance(now);
    }

    /// Bytes the device has put on the line that the client has not read yet, due or not.
    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }

    /// Drop everything not yet read (as a client's "discard input buffer").
    pub fn discard_input(&mut self) {
        let now = self.clock.now();
        self.pending.retain(|&(due, _)| due > now);
    }
}

/// What a client of an unplugged USB adapter gets.
fn unplugged() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "the link is unplugged")
}

impl<D: Device, C: Clock> Write for ByteLink<D, C> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let now = self.clock.now();
        if self.device.unplugged(now) {
            self.pending.clear();
            return Err(unplugged());
        }
        let arrive = now.max(self.tx_free) + wire_time(buf.len(), self.device.baud());
        self.tx_free = arrive;
        self.replies.clear();
        self.device.receive(arrive, buf, &mut self.replies);
        for r in self.replies.drain(..) {
            for (i, &b) in r.bytes.iter().enumerate() {
                self.pending.push_back((r.due(i), b));
            }
        }
        // Replies of different requests can interleave only if the device is buggy; keep order by time.
        self.pending.make_contiguous().sort_by_key(|p| p.0);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl<D: Device, C: Clock> Read for ByteLink<D, C> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        let start = self.clock.now();
        if self.device.unplugged(start) {
            self.pending.clear();
            return Err(unplugged());
        }
        let deadline = start + self.timeout.as_nanos() as Nanos;
        match self.pending.front() {
            Some(&(due, _)) if due <= deadline => self.clock.sleep_until(due),
            _ => {
                self.clock.sleep_until(deadline);
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "no reply from the device",
                ));
            }
        }
        let now = self.clock.now();
        let mut n = 0;
        while n < buf.len() {
            match self.pending.front() {
                Some(&(due, b)) if due <= now => {
                    buf[n] = b;
                    n += 1;
                    self.pending.pop_front();
                }
                _ => break,
            }
        }
        Ok(n)
    }
}
