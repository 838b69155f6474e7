//! Capture and replay of serial traffic.
//!
//! A [`Recorder`] wraps any [`Device`] and logs every byte that crosses the link, with its direction
//! and time, into a [`Capture`]; the capture is a line-oriented text file (format below). A
//! [`Replayer`] is a [`Device`] built from a capture: it answers a client with the recorded replies
//! as long as the client sends the recorded requests, and reports the first [`Divergence`]. So a
//! session recorded against real hardware (or the emulator) reruns in CI.
//!
//! File format (`# animatron-sim serial capture v1`):
//!
//! ```text
//! # animatron-sim serial capture v1
//! baud 1000000
//! 0.000100000 > FFFFFD0001030001194E
//! 0.000740000 < FFFFFD000107005500060426655D
//! ```
//!
//! One record per line: the time in seconds (9 decimals) at which the last byte of the record had
//! arrived at its receiver, `>` for client to device or `<` for device to client, then the bytes in
//! hex (spaces allowed). `#` starts a comment; `baud N` gives the line rate. Consecutive records in
//! the same direction are one message split by the transport; the replayer joins them.

use crate::clock::Nanos;
use crate::wire::{Device, Reply, byte_time};
use std::fmt::Write as _;
use std::io::{self, Write};

/// Direction of a record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dir {
    /// Client to device (a request).
    ToDevice,
    /// Device to client (a reply).
    ToClient,
}

/// One captured chunk of bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Record {
    /// When its last byte had arrived at the receiver.
    pub t: Nanos,
    pub dir: Dir,
    pub bytes: Vec<u8>,
}

/// A whole capture.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Capture {
    pub baud: u32,
    pub records: Vec<Record>,
}

/// Errors reading a capture file.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("capture line {line}: {msg}")]
    Parse { line: usize, msg: String },
    #[error("capture: {0}")]
    Io(#[from] io::Error),
}

/// Hex of `b`, upper case, no spaces.
pub fn hex(b: &[u8]) -> String {
    let mut s = String::with_capacity(b.len() * 2);
    for x in b {
        let _ = write!(s, "{x:02X}");
    }
    s
}

/// Parse hex digits, ignoring spaces.
pub fn unhex(s: &str) -> Option<Vec<u8>> {
    let digits: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    if !digits.len().is_multiple_of(2) {
        return None;
    }
    digits
        .chunks(2)
        .map(|p| u8::from_str_radix(std::str::from_utf8(p).ok()?, 16).ok())
        .collect()
}

/// Format nanoseconds as seconds with 9 decimals.
pub fn secs(t: Nanos) -> String {
    format!("{}.{:09}", t / 1_000_000_000, t % 1_000_000_000)
}

/// Parse seconds with up to 9 decimals into nanoseconds.
pub fn parse_secs(s: &str) -> Option<Nanos> {
    let (int, frac) = s.split_once('.').unwrap_or((s, ""));
    if frac.len() > 9 || !frac.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    let i: u64 = int.parse().ok()?;
    let f: u64 = if frac.is_empty() {
        0
    } else {
        format!("{frac:0<9}").parse().ok()?
    };
    i.checked_mul(1_000_000_000)?.checked_add(f)
}

impl Capture {
    /// An empty capture of a line at `baud`.
    pub fn new(baud: u32) -> Self {
        Self {
            baud,
            records: Vec::new(),
        }
    }

    /// Write in the text format.
    pub fn write_to(&self, mut w: impl Write) -> io::Result<()> {
        writeln!(w, "# animatron-sim serial capture v1")?;
        writeln!(
            w,
            "# <time s> <dir> <hex>; '>' client to device, '<' device to client"
        )?;
        writeln!(w, "baud {}", self.baud)?;
        for r in &self.records {
            write_record(&mut w, r)?;
        }
        Ok(())
    }

    /// The text form as a string.
    pub fn to_text(&self) -> String {
        let mut v = Vec::new();
        self.write_to(&mut v).expect("writing to a Vec cannot fail");
        String::from_utf8(v).expect("ASCII")
    }

    /// Parse the text format.
    pub fn parse(text: &str) -> Result<Self, CaptureError> {
        let mut c = Capture::new(0);
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let l = raw.split('#').next().unwrap_or("").trim();
            if l.is_empty() {
                continue;
            }
            let bad = |msg: &str| CaptureError::Parse {
                line,
                msg: msg.to_string(),
            };
            if let Some(b) = l.strip_prefix("baud") {
                c.baud = b
                    .trim()
                    .parse()
                    .map_err(|_| bad("expected `baud N` with N a whole number"))?;
                continue;
            }
            let mut parts = l.splitn(3, ' ');
            let t = parts
                .next()
                .and_then(parse_secs)
                .ok_or_else(|| bad("expected a time in seconds"))?;
            let dir = match parts.next() {
                Some(">") => Dir::ToDevice,
                Some("<") => Dir::ToClient,
                _ => return Err(bad("expected direction '>' or '<' after the time")),
            };
            let bytes =
                unhex(parts.next().unwrap_or("")).ok_or_else(|| bad("expected hex bytes"))?;
            c.records.push(Record { t, dir, bytes });
        }
        if c.baud == 0 {
            return Err(CaptureError::Parse {
                line: 0,
                msg: "no `baud N` line".into(),
            });
        }
        Ok(c)
    }

    /// Read a capture file.
    pub fn load(path: &std::path::Path) -> Result<Self, CaptureError> {
        Self::parse(&std::fs::read_to_string(path)?)
    }
}

fn write_record(w: &mut impl Write, r: &Record) -> io::Result<()> {
    let d = if r.dir == Dir::ToDevice { '>' } else { '<' };
    writeln!(w, "{} {d} {}", secs(r.t), hex(&r.bytes))
}

/// A device that records its traffic.
pub struct Recorder<D: Device> {
    inner: D,
    capture: Capture,
    sink: Option<Box<dyn Write + Send>>,
    header_written: bool,
}

impl<D: Device> std::fmt::Debug for Recorder<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("records", &self.capture.records.len())
            .finish()
    }
}

impl<D: Device> Recorder<D> {
    /// Record `inner`'s traffic in memory.
    pub fn new(inner: D) -> Self {
        let baud = inner.baud();
        Self {
            inner,
            capture: Capture::new(baud),
            sink: None,
            header_written: false,
        }
    }

    /// Also stream every record to `sink` as it happens (the binary's `--capture FILE`).
    pub fn with_sink(mut self, sink: Box<dyn Write + Send>) -> Self {
        self.sink = Some(sink);
        self
    }

    /// The recorded capture so far.
    pub fn capture(&self) -> &Capture {
        &self.capture
    }

    /// The wrapped device.
    pub fn inner(&self) -> &D {
        &self.inner
    }

    /// The wrapped device, mutably.
    pub fn inner_mut(&mut self) -> &mut D {
        &mut self.inner
    }

    fn emit(&mut self, r: Record) {
        if let Some(s) = &mut self.sink {
            if !self.header_written {
                self.header_written = true;
                let _ = writeln!(
                    s,
                    "# animatron-sim serial capture v1\nbaud {}",
                    self.capture.baud
                );
            }
            let _ = write_record(s, &r);
            let _ = s.flush();
        }
        self.capture.records.push(r);
    }
}

impl<D: Device> Device for Recorder<D> {
    fn receive(&mut self, now: Nanos, bytes: &[u8], out: &mut Vec<Reply>) {
        self.emit(Record {
            t: now,
            dir: Dir::ToDevice,
            bytes: bytes.to_vec(),
        });
        let first = out.len();
        self.inner.receive(now, bytes, out);
        let recs: Vec<Record> = out[first..]
            .iter()
            .map(|r| Record {
                t: r.end(),
                dir: Dir::ToClient,
                bytes: r.bytes.clone(),
            })
            .collect();
        for rec in recs {
            self.emit(rec);
        }
    }
    fn advance(&mut self, now: Nanos) {
        self.inner.advance(now);
    }
    fn baud(&self) -> u32 {
        self.inner.baud()
    }
    fn unplugged(&self, now: Nanos) -> bool {
        self.inner.unplugged(now)
    }
}

/// Where a client first departed from the recorded session.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Divergence {
    /// When the differing byte arrived.
    pub t: Nanos,
    /// Offset of the first differing byte in the stream of all request bytes.
    pub offset: usize,
    /// Index of the recorded request (0-based) in which it happened.
    pub request: usize,
    /// The recorded request.
    pub expected: Vec<u8>,
    /// What the client sent for it (up to and including the bytes that differed).
    pub got: Vec<u8>,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "diverged at t={} s, request #{} (byte offset {} in the request stream): expected {}, got {}",
            secs(self.t),
            self.request,
            self.offset,
            hex(&self.expected),
            hex(&self.got)
        )
    }
}

struct Exchange {
    t_req: Nanos,
    request: Vec<u8>,
    replies: Vec<(Nanos, Vec<u8>)>,
    /// Offset of this request in the whole request stream.
    offset: usize,
}

/// A device that plays a capture back.
pub struct Replayer {
    baud: u32,
    exchanges: Vec<Exchange>,
    cur: usize,
    got: Vec<u8>,
    divergence: Option<Divergence>,
}

impl std::fmt::Debug for Replayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replayer")
            .field("at", &self.cur)
            .field("divergence", &self.divergence)
            .finish()
    }
}

impl Replayer {
    /// Build from a capture.
    pub fn new(c: &Capture) -> Self {
        let mut exchanges: Vec<Exchange> = Vec::new();
        let mut offset = 0;
        let mut last = None;
        for r in &c.records {
            match r.dir {
                Dir::ToDevice => {
                    if last == Some(Dir::ToDevice) {
                        let e = exchanges.last_mut().expect("a request precedes");
                        e.request.extend_from_slice(&r.bytes);
                        e.t_req = r.t;
                    } else {
                        exchanges.push(Exchange {
                            t_req: r.t,
                            request: r.bytes.clone(),
                            replies: Vec::new(),
                            offset,
                        });
                    }
                    offset += r.bytes.len();
                }
                Dir::ToClient => {
                    if let Some(e) = exchanges.last_mut() {
                        e.replies.push((r.t, r.bytes.clone()));
                    }
                }
            }
            last = Some(r.dir);
        }
        Self {
            baud: c.baud,
            exchanges,
            cur: 0,
            got: Vec::new(),
            divergence: None,
        }
    }

    /// Override the line rate (for a capture taken at another baud).
    pub fn set_baud(&mut self, baud: u32) {
        self.baud = baud;
    }

    /// The first divergence, if any.
    pub fn divergence(&self) -> Option<&Divergence> {
        self.divergence.as_ref()
    }

    /// Whether every recorded request has been received.
    pub fn finished(&self) -> bool {
        self.cur >= self.exchanges.len()
    }

    /// How many recorded requests have been matched.
    pub fn matched(&self) -> usize {
        self.cur
    }
}

impl Device for Replayer {
    fn receive(&mut self, now: Nanos, bytes: &[u8], out: &mut Vec<Reply>) {
        let bn = byte_time(self.baud);
        for &b in bytes {
            if self.divergence.is_some() {
                return;
            }
            let Some(e) = self.exchanges.get(self.cur) else {
                let offset = self
                    .exchanges
                    .last()
                    .map_or(0, |e| e.offset + e.request.len())
                    + self.got.len();
                self.got.push(b);
                self.divergence = Some(Divergence {
                    t: now,
                    offset,
                    request: self.cur,
                    expected: Vec::new(),
                    got: std::mem::take(&mut self.got),
                });
                return;
            };
            let i = self.got.len();
            self.got.push(b);
            if e.request[i] != b {
                self.divergence = Some(Divergence {
                    t: now,
                    offset: e.offset + i,
                    request: self.cur,
                    expected: e.request.clone(),
                    got: std::mem::take(&mut self.got),
                });
                return;
            }
            if self.got.len() == e.request.len() {
                // Keep the recorded spacing between the request and each reply.
                for (t, r) in &e.replies {
                    let end = now + t.saturating_sub(e.t_req);
                    let start = end.saturating_sub(r.len() as u64 * bn).max(now);
                    out.push(Reply {
                        start,
                        byte_ns: bn,
                        bytes: r.clone(),
                    });
                }
                self.got.clear();
                self.cur += 1;
            }
        }
    }
    fn advance(&mut self, _now: Nanos) {}
    fn baud(&self) -> u32 {
        self.baud
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trip() {
        let c = Capture {
            baud: 57600,
            records: vec![
                Record {
                    t: 1_000_000_123,
                    dir: Dir::ToDevice,
                    bytes: vec![0x84, 0x00, 0x70, 0x2E],
                },
                Record {
                    t: 2_000_000_000,
                    dir: Dir::ToClient,
                    bytes: vec![],
                },
            ],
        };
        assert_eq!(Capture::parse(&c.to_text()).unwrap(), c);
        assert!(
            Capture::parse("baud 9600\n1.0 > 8\n")
                .unwrap_err()
                .to_string()
                .contains("line 2")
        );
        assert!(Capture::parse("baud 9600\n1.0 ? 80\n").is_err());
    }

    #[test]
    fn replay_reports_divergence() {
        let c = Capture {
            baud: 1_000_000,
            records: vec![
                Record {
                    t: 100,
                    dir: Dir::ToDevice,
                    bytes: vec![1, 2],
                },
                Record {
                    t: 150,
                    dir: Dir::ToDevice,
                    bytes: vec![3],
                },
                Record {
                    t: 20_150,
                    dir: Dir::ToClient,
                    bytes: vec![9],
                },
                Record {
                    t: 30_000,
                    dir: Dir::ToDevice,
                    bytes: vec![4, 5],
                },
            ],
        };
        let mut r = Replayer::new(&c);
        let mut out = Vec::new();
        r.receive(5_000, &[1, 2, 3], &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].end(), 5_000 + 20_000);
        r.receive(9_000, &[4, 7], &mut out);
        let d = r.divergence().unwrap();
        assert_eq!(
            (d.offset, d.request, d.expected.clone(), d.got.clone()),
            (4, 1, vec![4, 5], vec![4, 7])
        );
    }
}
