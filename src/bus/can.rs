//! CAN transports for the RMD backend: SocketCAN (`can0`, `vcan0`) through
//! the `socketcan` crate, and SLCAN adapters (CANable-style USB sticks)
//! through `serialport`. Both carry the same [`CanFrame`]s, so the RMD code
//! above them does not know which one the rig chose.
//!
//! This machine's kernel has no AF_CAN; the SocketCAN path is exercised
//! through a SOCK_SEQPACKET socket pair wrapped as a `CanSocket`, which reads
//! and writes the same 16-byte `can_frame` records (crates.md §4).

use std::io::{self, Read, Write};
use std::os::fd::OwnedFd;
use std::time::{Duration, Instant};

use socketcan::{EmbeddedFrame, Socket, StandardId};

use super::rmd::CanFrame;
use super::slcan;

/// A CAN interface as the RMD backend needs it: send a frame, wait for one.
pub trait CanPort: Send {
    fn send(&mut self, frame: &CanFrame) -> io::Result<()>;
    /// The next frame, or `None` when `timeout` passes first.
    fn recv(&mut self, timeout: Duration) -> io::Result<Option<CanFrame>>;
    /// Time the transport itself adds to carry `frames` frames each way
    /// (a serial line to an adapter); read deadlines add it to the CAN time.
    fn line_time(&self, _frames: usize) -> Duration {
        Duration::ZERO
    }
}

/// SocketCAN through the `socketcan` crate.
pub struct SocketCan {
    socket: socketcan::CanSocket,
}

impl SocketCan {
    /// Open an interface by name (`can0`, `vcan0`).
    pub fn open(interface: &str) -> io::Result<Self> {
        Ok(SocketCan {
            socket: socketcan::CanSocket::open(interface)?,
        })
    }

    /// Wrap a socket that already carries `can_frame` records (a socket
    /// pair in tests, or a socket handed over by a supervisor).
    pub fn from_fd(fd: OwnedFd) -> Self {
        SocketCan {
            socket: socketcan::CanSocket::from(fd),
        }
    }
}

impl CanPort for SocketCan {
    fn send(&mut self, frame: &CanFrame) -> io::Result<()> {
        let id = StandardId::new(frame.id).ok_or_else(|| io::Error::other("CAN id above 0x7FF"))?;
        let f = socketcan::CanFrame::new(id, frame.payload())
            .ok_or_else(|| io::Error::other("CAN frame longer than 8 bytes"))?;
        self.socket.write_frame(&f)
    }

    fn recv(&mut self, timeout: Duration) -> io::Result<Option<CanFrame>> {
        match self.socket.read_frame_timeout(timeout) {
            Ok(f) => {
                let id = match f.id() {
                    socketcan::Id::Standard(s) => s.as_raw(),
                    socketcan::Id::Extended(_) => return Ok(None),
                };
                let mut data = [0u8; 8];
                let d = f.data();
                data[..d.len().min(8)].copy_from_slice(&d[..d.len().min(8)]);
                Ok(Some(CanFrame {
                    id,
                    len: d.len().min(8) as u8,
                    data,
                }))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}

/// An SLCAN adapter on a serial port.
pub struct Slcan<P: Read + Write + Send> {
    port: P,
    line: Vec<u8>,
    out: Vec<u8>,
    /// Bytes read past the end of the last line.
    pending: Vec<u8>,
    /// The serial rate to the adapter (USB CDC adapters ignore it and are
    /// faster; a TTL adapter is this slow).
    pub serial_baud: u32,
}

impl Slcan<Box<dyn serialport::SerialPort>> {
    /// Open the adapter's serial port, set the CAN bitrate and open the channel.
    pub fn open(path: &str, bitrate: u32) -> io::Result<Self> {
        let port = serialport::new(path, 115_200)
            .timeout(Duration::from_millis(5))
            .open()
            .map_err(io::Error::other)?;
        Slcan::start(port, bitrate)
    }
}

impl<P: Read + Write + Send> Slcan<P> {
    /// Close (in case a previous run left it open), set the bitrate, open.
    pub fn start(port: P, bitrate: u32) -> io::Result<Self> {
        let setup = slcan::bitrate_command(bitrate).ok_or_else(|| {
            io::Error::other(format!(
                "SLCAN has no setting for {bitrate} bit/s; use 10k, 20k, 50k, 100k, 125k, 250k, 500k, 800k or 1M"
            ))
        })?;
        let mut s = Slcan {
            port,
            line: Vec::with_capacity(64),
            out: Vec::with_capacity(64),
            pending: Vec::with_capacity(256),
            serial_baud: 115_200,
        };
        s.port.write_all(b"C\r")?;
        s.expect_ok("C")?;
        s.port.write_all(setup.as_bytes())?;
        s.expect_ok(setup.trim_end())?;
        s.port.write_all(b"O\r")?;
        s.expect_ok("O")?;
        Ok(s)
    }

    fn expect_ok(&mut self, what: &str) -> io::Result<()> {
        let deadline = Instant::now() + Duration::from_millis(200);
        loop {
            match self.read_line(deadline)? {
                Some(LineEnd::Ok) => return Ok(()),
                // Closing a channel that is not open is refused with BEL by
                // Lawicel adapters; that is the state we wanted.
                Some(LineEnd::Bell) if what == "C" => return Ok(()),
                Some(LineEnd::Bell) => {
                    return Err(io::Error::other(format!(
                        "SLCAN adapter refused `{what}` (BEL)"
                    )));
                }
                Some(LineEnd::Text) => continue,
                // C on an already-closed channel may answer BEL or nothing.
                None if what == "C" => return Ok(()),
                None => {
                    return Err(io::Error::new(
                        io::ErrorKind::TimedOut,
                        format!("SLCAN adapter did not answer `{what}`"),
                    ));
                }
            }
        }
    }

    /// Read up to the next `\r` or BEL into `self.line`.
    fn read_line(&mut self, deadline: Instant) -> io::Result<Option<LineEnd>> {
        self.line.clear();
        loop {
            if let Some(pos) = self.pending.iter().position(|&b| b == b'\r' || b == 0x07) {
                let end = self.pending[pos];
                self.line.extend_from_slice(&self.pending[..pos]);
                self.pending.drain(..=pos);
                return Ok(Some(match (end, self.line.is_empty()) {
                    (0x07, _) => LineEnd::Bell,
                    (_, true) => LineEnd::Ok,
                    _ => LineEnd::Text,
                }));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            let mut buf = [0u8; 64];
            match self.port.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => self.pending.extend_from_slice(&buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut
                            | io::ErrorKind::WouldBlock
                            | io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(e),
            }
        }
    }
}

enum LineEnd {
    Ok,
    Bell,
    Text,
}

impl<P: Read + Write + Send> CanPort for Slcan<P> {
    fn line_time(&self, frames: usize) -> Duration {
        // A data frame is `tIIIL` + 16 hex digits + CR, 22 bytes, and the
        // adapter may acknowledge each with `z\r`: 24 bytes each way.
        Duration::from_nanos(
            (frames as u64 * 2 * 24 * 10 * 1_000_000_000).div_ceil(self.serial_baud.max(1) as u64),
        )
    }

    fn send(&mut self, frame: &CanFrame) -> io::Result<()> {
        self.out.clear();
        slcan::encode(frame, &mut self.out);
        self.port.write_all(&self.out)
    }

    fn recv(&mut self, timeout: Duration) -> io::Result<Option<CanFrame>> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.read_line(deadline)? {
                None => return Ok(None),
                Some(LineEnd::Text) => {
                    if let slcan::Line::Frame(f) = slcan::decode(&self.line) {
                        return Ok(Some(f));
                    }
                }
                // Transmit acknowledgements and errors are not frames.
                Some(_) => {}
            }
        }
    }
}
