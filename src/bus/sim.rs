//! `--bus sim`: a rig's buses attached to animatron-sim's emulators in
//! process. Only the hardware is replaced: the same backend code encodes the
//! same bytes, and the emulator's byte link delivers them after their wire
//! time on the run's clock, so a run on the simulated clock is instant and
//! repeatable and a run on the real clock takes the time the wire takes.

use std::io::Write;

use animatron_sim::{ByteLink, Clock, DxlBus, Model, Recorder};

use super::BusError;
use super::protocol2::DxlBackend;
use crate::rig::{BusKind, Rig};

/// The link a simulated Dynamixel bus runs over.
pub type SimDxlLink<C> = ByteLink<Recorder<DxlBus>, C>;

/// Where an emulated servo rests before the run: part of the way from
/// neutral towards its lower limit, like a face that slumped when powered
/// off. Starting away from neutral is what shows the ramp from the present
/// position (no snap) in a run's report.
pub fn rest_position(rig: &Rig, channel: usize) -> f64 {
    let c = &rig.channels[channel];
    c.neutral + 0.3 * (c.min - c.neutral)
}

/// An emulated Dynamixel bus for bus `bus` of `rig`, each channel's servo
/// resting at [`rest_position`]. `record` receives the traffic as an
/// animatron-sim capture.
pub fn dynamixel<C: Clock>(
    rig: &Rig,
    bus: usize,
    clock: C,
    record: Option<Box<dyn Write + Send>>,
) -> Result<DxlBackend<SimDxlLink<C>>, BusError> {
    let b = &rig.buses[bus];
    if b.kind != BusKind::Dynamixel {
        return Err(BusError::Unsupported(
            "the simulator emulates Dynamixel buses so far; Maestro and RMD emulation lands with issue 5",
        ));
    }
    let mut emu = DxlBus::new(b.baud);
    for &i in &b.channels {
        let c = &rig.channels[i];
        let model = Model::from_name(c.model.name).unwrap_or(Model::Xl330M288);
        emu.add(model, c.id as u8, rest_position(rig, i).round() as i32);
    }
    let mut rec = Recorder::new(emu);
    if let Some(sink) = record {
        rec = rec.with_sink(sink);
    }
    let mut backend = DxlBackend::new(ByteLink::new(rec, clock));
    backend.return_delay_us = b.return_delay_us;
    Ok(backend)
}

/// A device shared between the link that drives it and whoever looks at it
/// after the run (the replay command reads its replayer's verdict).
pub struct Shared<D>(pub std::sync::Arc<std::sync::Mutex<D>>);

impl<D: animatron_sim::Device> animatron_sim::Device for Shared<D> {
    fn receive(&mut self, now: animatron_sim::clock::Nanos, bytes: &[u8], out: &mut Vec<animatron_sim::Reply>) {
        if let Ok(mut d) = self.0.lock() {
            d.receive(now, bytes, out);
        }
    }
    fn advance(&mut self, now: animatron_sim::clock::Nanos) {
        if let Ok(mut d) = self.0.lock() {
            d.advance(now);
        }
    }
    fn baud(&self) -> u32 {
        self.0.lock().map_or(0, |d| d.baud())
    }
    fn unplugged(&self, now: animatron_sim::clock::Nanos) -> bool {
        self.0.lock().is_ok_and(|d| d.unplugged(now))
    }
}
