//! `--bus sim`: a rig's buses attached to animatron-sim's emulators in
//! process. Only the hardware is replaced: the same backend code encodes the
//! same bytes, and the emulator's byte link delivers them after their wire
//! time on the run's clock, so a run on the simulated clock is instant and
//! repeatable and a run on the real clock takes the time the wire takes.

use std::io::Write;

use animatron_sim::can::{CanBus, RmdMotor, Slcan as SlcanEmu};
use animatron_sim::maestro::Maestro as MaestroEmu;
use animatron_sim::{ByteLink, Clock, DxlBus, Model, Recorder};

use super::can::Slcan;
use super::maestro::{Framing, Maestro, MaestroBus};
use super::protocol2::DxlBackend;
use super::rmd::{Rmd, RmdBus};
use super::{Bus, BusError};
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

/// The emulated servos of Dynamixel bus `bus` of `rig`, each at rest at
/// [`rest_position`].
pub fn emulated_dxl(rig: &Rig, bus: usize) -> DxlBus {
    let b = &rig.buses[bus];
    let mut emu = DxlBus::new(b.baud);
    for &i in &b.channels {
        let c = &rig.channels[i];
        let model = Model::from_name(c.model.name).unwrap_or(Model::Xl330M288);
        emu.add(model, c.id as u8, rest_position(rig, i).round() as i32);
    }
    emu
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
        return Err(BusError::Unsupported("not a Dynamixel bus"));
    }
    let mut rec = Recorder::new(emulated_dxl(rig, bus));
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
    fn receive(
        &mut self,
        now: animatron_sim::clock::Nanos,
        bytes: &[u8],
        out: &mut Vec<animatron_sim::Reply>,
    ) {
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

/// The emulated Maestro for bus `bus` of `rig`: the board [`super::hw::board_for`]
/// picks, each channel powered up at its configured home.
pub fn emulated_maestro(rig: &Rig, bus: usize) -> (MaestroEmu, super::maestro::Board) {
    let b = &rig.buses[bus];
    let board = super::hw::board_for(rig, b);
    let model = super::hw::emulated_board(board);
    let mut home = vec![0u16; model.channels()];
    for &i in &b.channels {
        let c = &rig.channels[i];
        if let Some(h) = home.get_mut(c.id as usize) {
            *h = c.home.round().clamp(0.0, 16383.0) as u16;
        }
    }
    (MaestroEmu::new(model, b.baud, b.device, &home), board)
}

/// An emulated CAN bus with one RMD motor per channel of bus `bus`, each at
/// its [`rest_position`].
pub fn emulated_can(rig: &Rig, bus: usize) -> CanBus {
    let b = &rig.buses[bus];
    let mut can = CanBus::new(b.bitrate);
    for &i in &b.channels {
        let c = &rig.channels[i];
        can.add(Box::new(RmdMotor::new(
            c.id as u8,
            rest_position(rig, i).round() as i64,
        )));
    }
    can
}

/// The link a simulated Maestro runs over.
pub type SimMaestroLink<C> = ByteLink<Recorder<MaestroEmu>, C>;

/// An emulated Mini Maestro (the smallest that has every channel of the
/// bus) for bus `bus` of `rig`, each channel at its home, driven by issue
/// 5's Maestro backend with the Pololu protocol and the rig's device number.
pub fn maestro<C: Clock>(
    rig: &Rig,
    bus: usize,
    clock: C,
    record: Option<Box<dyn Write + Send>>,
) -> Result<MaestroBus<SimMaestroLink<C>>, BusError> {
    let b = &rig.buses[bus];
    if b.kind != BusKind::Maestro {
        return Err(BusError::Unsupported("not a Maestro bus"));
    }
    let (emu, board) = emulated_maestro(rig, bus);
    let mut rec = Recorder::new(emu);
    if let Some(sink) = record {
        rec = rec.with_sink(sink);
    }
    let link = ByteLink::new(rec, clock);
    Ok(MaestroBus::new(Maestro::new(
        link,
        board,
        Framing::Pololu { device: b.device },
    )))
}

/// The emulator-backed [`Bus`] for any bus of `rig`.
pub fn any<C: Clock>(
    rig: &Rig,
    bus: usize,
    clock: C,
    record: Option<Box<dyn Write + Send>>,
) -> Result<Box<dyn Bus>, BusError> {
    match rig.buses[bus].kind {
        // Without a capture, no Recorder: it keeps every record in memory,
        // which a long show cannot afford.
        BusKind::Dynamixel if record.is_none() => {
            let b = &rig.buses[bus];
            let mut backend = DxlBackend::new(ByteLink::new(emulated_dxl(rig, bus), clock));
            backend.return_delay_us = b.return_delay_us;
            Ok(Box::new(backend))
        }
        BusKind::Dynamixel => Ok(Box::new(dynamixel(rig, bus, clock, record)?)),
        BusKind::Maestro => Ok(Box::new(maestro(rig, bus, clock, record)?)),
        BusKind::RmdSocketcan | BusKind::RmdSlcan => Ok(Box::new(rmd(rig, bus, clock, record)?)),
    }
}

/// The link a simulated SLCAN adapter with RMD motors behind it runs over.
pub type SimSlcanLink<C> = ByteLink<Recorder<SlcanEmu>, C>;

/// Serial rate of the emulated adapter standing in for a SocketCAN
/// interface: a USB CDC adapter ignores the baud, so it must not be the
/// bottleneck the rig's CAN bitrate is not.
pub const SOCKETCAN_STAND_IN_BAUD: u32 = 4_000_000;

/// RMD motors at rest on an emulated CAN bus behind an emulated SLCAN
/// adapter, driven by issue 5's SLCAN transport and RMD backend. An
/// `rmd-socketcan` bus runs the same RMD frames through the adapter too:
/// this kernel has no AF_CAN, and an in-process socket would need a
/// serving thread that the simulated clock cannot drive.
pub fn rmd<C: Clock>(
    rig: &Rig,
    bus: usize,
    clock: C,
    record: Option<Box<dyn Write + Send>>,
) -> Result<RmdBus<Slcan<SimSlcanLink<C>>>, BusError> {
    let b = &rig.buses[bus];
    if !b.kind.is_can() {
        return Err(BusError::Unsupported("not an RMD bus"));
    }
    let can = emulated_can(rig, bus);
    let serial = if b.kind == BusKind::RmdSlcan {
        b.baud
    } else {
        SOCKETCAN_STAND_IN_BAUD
    };
    let mut rec = Recorder::new(SlcanEmu::new(can, serial));
    if let Some(sink) = record {
        rec = rec.with_sink(sink);
    }
    let mut port = Slcan::start(ByteLink::new(rec, clock), b.bitrate)?;
    port.serial_baud = serial;
    Ok(RmdBus::new(
        Rmd::new(port, b.bitrate),
        super::hw::watchdog_ms(rig),
    ))
}
