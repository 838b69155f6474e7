//! Attach a rig's buses to their backends: the hardware the rig names, or
//! animatron-sim's emulators on a pseudo-terminal (serial buses) or a socket
//! pair (SocketCAN), so a dry run drives the same backend code over the same
//! bytes and timing as the robot (DESIGN.md, `--bus sim`).
//!
//! The in-process, simulated-clock path (`--sim-clock`) is [`super::sim`];
//! this module is the real-clock path, through the operating system's ports.

use std::any::Any;
use std::io::Write;
use std::path::Path;

use animatron_sim::PtyServer;
use animatron_sim::can::slcan::Slcan as SimSlcan;
use animatron_sim::can::socket::CanSocketServer;
use animatron_sim::capture::Recorder;
use animatron_sim::maestro::MaestroModel;

use super::can::{Slcan, SocketCan};
use super::dynamixel::{Dynamixel, DynamixelBus, Timing};
use super::maestro::{Board, Framing, Maestro, MaestroBus};
use super::rmd::{Rmd, RmdBus};
use super::{Bus, BusError};
use crate::rig::{BusConfig, BusKind, Rig};

/// Where the backends' ports lead.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The ports and interfaces the rig file names.
    Hardware,
    /// Emulators served on ptys and socket pairs.
    Emulated,
}

/// The backends of a rig, one per bus in rig order, and whatever must stay
/// alive while they run (the emulator servers).
pub struct Attached {
    pub backends: Vec<Box<dyn Bus>>,
    /// One line per bus: what it is attached to.
    pub described: Vec<String>,
    _keep: Vec<Box<dyn Any>>,
}

fn err(bus: &BusConfig, what: impl std::fmt::Display) -> BusError {
    BusError::Io(std::io::Error::other(format!("bus `{}`: {what}", bus.name)))
}

/// The Maestro board a bus needs: the smallest with enough channels.
/// A Micro is assumed only for six channels or fewer; a Mini used like one
/// loses nothing but Set Multiple Targets.
pub fn board_for(rig: &Rig, bus: &BusConfig) -> Board {
    let top = bus
        .channels
        .iter()
        .map(|&i| rig.channels[i].id)
        .max()
        .unwrap_or(0);
    match top {
        0..=5 => Board::Micro6,
        6..=11 => Board::Mini12,
        12..=17 => Board::Mini18,
        _ => Board::Mini24,
    }
}

/// The RMD communication-loss timeout: the rig's input watchdog.
pub(crate) fn watchdog_ms(rig: &Rig) -> u32 {
    rig.safety
        .watchdog
        .as_millis()
        .clamp(1, u128::from(u32::MAX)) as u32
}

/// The emulator of a Maestro board.
pub fn emulated_board(board: Board) -> MaestroModel {
    match board {
        Board::Micro6 => MaestroModel::Micro6,
        Board::Mini12 => MaestroModel::Mini12,
        Board::Mini18 => MaestroModel::Mini18,
        Board::Mini24 => MaestroModel::Mini24,
    }
}

/// The factory device number; a different one means several boards share a
/// line, which needs the Pololu protocol.
const DEFAULT_DEVICE: u8 = 12;

fn framing(bus: &BusConfig) -> Framing {
    if bus.device == DEFAULT_DEVICE {
        Framing::Compact
    } else {
        Framing::Pololu { device: bus.device }
    }
}

/// Serve `device` on a new pty, recording its traffic to `sink`; the
/// server stays in `keep` and the pty's path is returned.
fn serve<D: animatron_sim::Device + 'static>(
    bus: &BusConfig,
    device: D,
    sink: Option<Box<dyn Write + Send>>,
    keep: &mut Vec<Box<dyn Any>>,
) -> Result<String, BusError> {
    let mut rec = Recorder::new(device);
    if let Some(s) = sink {
        rec = rec.with_sink(s);
    }
    let server = PtyServer::start(rec, None).map_err(|e| err(bus, e))?;
    let path = server.path().display().to_string();
    keep.push(Box::new(server));
    Ok(path)
}

/// Attach every bus of `rig`. With `record`, each serial bus writes its
/// traffic as an animatron-sim capture and each CAN bus a candump log, to
/// the path `record_path(bus)` gives (emulated buses only: recording real
/// hardware needs a tap on the port).
pub fn attach(
    rig: &Rig,
    target: Target,
    record: &dyn Fn(usize) -> Option<Box<dyn Write + Send>>,
) -> Result<Attached, BusError> {
    let mut a = Attached {
        backends: Vec::new(),
        described: Vec::new(),
        _keep: Vec::new(),
    };
    for (bi, bus) in rig.buses.iter().enumerate() {
        let sink = record(bi);
        if bus.kind == BusKind::RmdSocketcan {
            let (backend, described) = match target {
                Target::Hardware => {
                    let iface = bus
                        .interface
                        .clone()
                        .or(bus.port.clone())
                        .unwrap_or_else(|| "can0".into());
                    let port =
                        SocketCan::open(&iface).map_err(|e| err(bus, format!("{iface}: {e}")))?;
                    (
                        port,
                        format!(
                            "bus `{}`: RMD on SocketCAN {iface} at {} bit/s",
                            bus.name, bus.bitrate
                        ),
                    )
                }
                Target::Emulated => {
                    let mut can = super::sim::emulated_can(rig, bi);
                    if let Some(s) = sink {
                        can.set_candump_sink(bus.interface.as_deref().unwrap_or("can0"), s);
                    }
                    let (server, fd) = CanSocketServer::start(can).map_err(|e| err(bus, e))?;
                    a._keep.push(Box::new(server));
                    (
                        SocketCan::from_fd(fd),
                        format!(
                            "bus `{}`: RMD on a SocketCAN socket pair (emulated, {} bit/s)",
                            bus.name, bus.bitrate
                        ),
                    )
                }
            };
            a.backends.push(Box::new(RmdBus::new(
                Rmd::new(backend, bus.bitrate),
                watchdog_ms(rig),
            )));
            a.described.push(described);
            continue;
        }
        // Serial buses: the rig's port, or a pty with the emulator behind it.
        let path = match target {
            Target::Hardware => bus
                .port
                .clone()
                .ok_or_else(|| err(bus, format!("a {} bus needs `port`", bus.kind)))?,
            Target::Emulated => match bus.kind {
                BusKind::Dynamixel => {
                    serve(bus, super::sim::emulated_dxl(rig, bi), sink, &mut a._keep)?
                }
                BusKind::Maestro => serve(
                    bus,
                    super::sim::emulated_maestro(rig, bi).0,
                    sink,
                    &mut a._keep,
                )?,
                _ => serve(
                    bus,
                    SimSlcan::new(super::sim::emulated_can(rig, bi), bus.baud),
                    sink,
                    &mut a._keep,
                )?,
            },
        };
        let (backend, described) = open_serial(rig, bus, &path)?;
        a.backends.push(backend);
        a.described.push(described);
    }
    Ok(a)
}

/// The real backend of a serial bus (Dynamixel, Maestro, SLCAN) on the port
/// at `path`, and a line saying so. Used for hardware, for emulators on a
/// pty, and for replaying a capture.
pub fn open_serial(
    rig: &Rig,
    bus: &BusConfig,
    path: &str,
) -> Result<(Box<dyn Bus>, String), BusError> {
    let n = bus.channels.len();
    Ok(match bus.kind {
        BusKind::Dynamixel => {
            let timing = Timing {
                return_delay: (bus.return_delay_us / 2).min(254) as u8,
                ..Timing::default()
            };
            let dxl =
                Dynamixel::open(Path::new(path), bus.baud, n, timing).map_err(|e| err(bus, e))?;
            let mut b = DynamixelBus::new(dxl);
            b.expected_models = bus
                .channels
                .iter()
                .map(|&i| super::dynamixel::model_number(rig.channels[i].model.name))
                .collect();
            (
                Box::new(b),
                format!(
                    "bus `{}`: Dynamixel on {path} at {} baud",
                    bus.name, bus.baud
                ),
            )
        }
        BusKind::Maestro => {
            let board = board_for(rig, bus);
            let m = Maestro::open(path, bus.baud, board, framing(bus)).map_err(|e| err(bus, e))?;
            let mut b = MaestroBus::new(m);
            let (again, baud) = (path.to_string(), bus.baud);
            b.reopen = Some(Box::new(move || {
                serialport::new(&again, baud)
                    .timeout(std::time::Duration::from_millis(20))
                    .open()
                    .map_err(std::io::Error::other)
            }));
            (
                Box::new(b),
                format!(
                    "bus `{}`: Maestro ({board:?}) on {path} at {} baud",
                    bus.name, bus.baud
                ),
            )
        }
        BusKind::RmdSlcan => {
            let mut port = Slcan::open(path, bus.bitrate).map_err(|e| err(bus, e))?;
            port.serial_baud = bus.baud;
            (
                Box::new(RmdBus::new(Rmd::new(port, bus.bitrate), watchdog_ms(rig))),
                format!(
                    "bus `{}`: RMD over SLCAN on {path} at {} bit/s",
                    bus.name, bus.bitrate
                ),
            )
        }
        BusKind::RmdSocketcan => return Err(err(bus, "an rmd-socketcan bus has no serial port")),
    })
}
