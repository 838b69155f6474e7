//! A SocketCAN-compatible socket without kernel CAN: a `SOCK_SEQPACKET` socket pair carrying 16-byte
//! `struct can_frame`s, with the simulated bus on the far end.
//!
//! The client end is an ordinary fd; `socketcan::CanSocket::from(OwnedFd)` wraps it, and its
//! `read_frame`/`write_frame` work unchanged (filters and loopback options do not: setsockopt
//! SOL_CAN_RAW fails on an AF_UNIX socket). Where vcan exists, the controller opens vcan0 instead and
//! the emulator is not needed on the kernel's side. Frames are answered at the bus's frame times on
//! the real clock.

use super::bus::CanBus;
use super::frame::{CanFrame, FRAME_SIZE};
use crate::clock::{Clock, RealClock};
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// A connected pair of SOCK_SEQPACKET sockets: (client, device).
pub fn socket_pair() -> io::Result<(OwnedFd, OwnedFd)> {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: socketpair fills two fds we then own.
    let r = unsafe {
        libc::socketpair(
            libc::AF_UNIX,
            libc::SOCK_SEQPACKET | libc::SOCK_CLOEXEC,
            0,
            fds.as_mut_ptr(),
        )
    };
    if r < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: both fds are fresh and owned by nobody else.
    Ok(unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) })
}

/// Write one frame to a socket fd.
pub fn write_frame(fd: &OwnedFd, f: &CanFrame) -> io::Result<()> {
    let b = f.to_bytes();
    // SAFETY: writing 16 bytes from a live buffer.
    let n = unsafe { libc::write(fd.as_raw_fd(), b.as_ptr().cast(), b.len()) };
    if n < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// Read one frame, waiting up to `timeout_ms` (negative: forever). `Ok(None)` on timeout or on a
/// datagram that is not a valid frame.
pub fn read_frame(fd: &OwnedFd, timeout_ms: i32) -> io::Result<Option<CanFrame>> {
    let mut p = libc::pollfd {
        fd: fd.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let r = unsafe { libc::poll(&mut p, 1, timeout_ms) };
    if r < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted {
            Ok(None)
        } else {
            Err(e)
        };
    }
    if r == 0 {
        return Ok(None);
    }
    if p.revents & (libc::POLLHUP | libc::POLLERR) != 0 && p.revents & libc::POLLIN == 0 {
        return Err(io::Error::new(
            io::ErrorKind::BrokenPipe,
            "CAN socket peer closed",
        ));
    }
    let mut b = [0u8; 72];
    // SAFETY: reading into a live buffer of its own length.
    let n = unsafe { libc::read(fd.as_raw_fd(), b.as_mut_ptr().cast(), b.len()) };
    if n < 0 {
        return Err(io::Error::last_os_error());
    }
    if n == 0 {
        return Err(io::Error::new(
            io::ErrorKind::BrokenPipe,
            "CAN socket peer closed",
        ));
    }
    Ok(if n as usize == FRAME_SIZE {
        CanFrame::from_bytes(&b[..FRAME_SIZE])
    } else {
        None
    })
}

/// The simulated bus served on the device end of a socket pair.
#[derive(Debug)]
pub struct CanSocketServer {
    bus: Arc<Mutex<CanBus>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<io::Result<()>>>,
    clock: RealClock,
}

impl CanSocketServer {
    /// Serve `bus`; returns the server and the client's socket.
    pub fn start(bus: CanBus) -> io::Result<(Self, OwnedFd)> {
        let (client, dev) = socket_pair()?;
        let bus = Arc::new(Mutex::new(bus));
        let stop = Arc::new(AtomicBool::new(false));
        let clock = RealClock::new();
        let (b, s, c) = (bus.clone(), stop.clone(), clock.clone());
        let thread = std::thread::Builder::new()
            .name("animatron-sim-can".into())
            .spawn(move || {
                while !s.load(Ordering::Relaxed) {
                    let f = match read_frame(&dev, 2) {
                        Ok(Some(f)) => f,
                        Ok(None) => {
                            if let Ok(mut b) = b.lock() {
                                b.advance(c.now());
                            }
                            continue;
                        }
                        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => return Ok(()),
                        Err(e) => return Err(e),
                    };
                    let now = c.now();
                    let replies = b
                        .lock()
                        .map_err(|_| io::Error::other("bus lock poisoned"))?
                        .send(now, &f);
                    for (t, r) in replies {
                        c.sleep_until(t);
                        write_frame(&dev, &r)?;
                    }
                }
                Ok(())
            })?;
        Ok((
            Self {
                bus,
                stop,
                thread: Some(thread),
                clock,
            },
            client,
        ))
    }

    /// The bus, shared with the server thread.
    pub fn bus(&self) -> &Arc<Mutex<CanBus>> {
        &self.bus
    }

    /// The server's clock.
    pub fn clock(&self) -> &RealClock {
        &self.clock
    }

    /// Stop serving.
    pub fn stop(mut self) -> io::Result<()> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> io::Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or_else(|_| Err(io::Error::other("CAN server thread panicked"))),
            None => Ok(()),
        }
    }
}

impl Drop for CanSocketServer {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}
