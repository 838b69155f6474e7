//! The compact binary frame a perception program streams to
//! `animatron/R/faps` and `animatron/R/baps` over Zenoh: a fixed
//! little-endian layout, so a 100 Hz stream costs a few hundred bytes a
//! frame and no JSON, and any language decodes it with one `struct` format.
//!
//! In the data flow: `Zenoh sample ─► decode (bounded, validated) ─►
//! Command::Faps / Command::Baps ─► the serve loop's stream layer`.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 2 | magic: `AF` (FAPs) or `AB` (BAPs), ASCII |
//! | 2 | 1 | version: 1 |
//! | 3 | 1 | flags: 0 (others refused, so a later version is not misread) |
//! | 4 | 4 | sequence number, u32, +1 per frame (wraps); gaps are counted as lost frames |
//! | 8 | 2 | n, u16: how many values follow (1 to 68 FAPs, 1 to 296 BAPs) |
//! | 10 | 6·n | n × (number u16, value f32): FAP 1–68 in FAPU, BAP 1–296 in the standard's units |
//!
//! Python: `struct.pack("<2sBBIH", b"AF", 1, 0, seq, n)` then `"<Hf"` per
//! value. The values are bounded as the WebSocket's (finite, within
//! ±[`MAX_STREAM_VALUE`]); a frame that breaks any rule is refused whole.

use crate::mpeg4::{bap, fap};

use super::command::Command;
use super::protocol::{MAX_STREAM_VALUE, MAX_STREAM_VALUES};

/// The header's length, bytes.
pub const HEADER: usize = 10;
/// One value's length, bytes.
pub const ENTRY: usize = 6;
/// The version this build reads and writes.
pub const VERSION: u8 = 1;
/// The longest frame: every BAP.
pub const MAX_FRAME: usize = HEADER + ENTRY * MAX_STREAM_VALUES;

/// Which stream a frame is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Faps,
    Baps,
}

impl Kind {
    fn magic(self) -> [u8; 2] {
        match self {
            Kind::Faps => *b"AF",
            Kind::Baps => *b"AB",
        }
    }

    fn most(self) -> usize {
        match self {
            Kind::Faps => fap::FAP_COUNT,
            Kind::Baps => MAX_STREAM_VALUES,
        }
    }
}

/// A decoded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub sequence: u32,
    pub command: Command,
}

/// Why a frame was refused, worded for the sender's log.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct BadFrame(pub String);

/// Encode `values` (number, value) as one frame. Numbers are not checked
/// here: the receiver refuses what it does not know.
pub fn encode(kind: Kind, sequence: u32, values: &[(u16, f32)], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&kind.magic());
    out.push(VERSION);
    out.push(0);
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&(values.len() as u16).to_le_bytes());
    for &(n, v) in values {
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decode one frame for stream `kind`.
pub fn decode(kind: Kind, bytes: &[u8]) -> Result<Frame, BadFrame> {
    let bad = |s: String| Err(BadFrame(s));
    if bytes.len() < HEADER {
        return bad(format!(
            "{} bytes: shorter than the {HEADER}-byte header",
            bytes.len()
        ));
    }
    if bytes.len() > MAX_FRAME {
        return bad(format!(
            "{} bytes: longer than the largest frame ({MAX_FRAME})",
            bytes.len()
        ));
    }
    if bytes[0..2] != kind.magic() {
        let want = String::from_utf8_lossy(&kind.magic()).into_owned();
        return bad(format!(
            "magic {:02x}{:02x}: expected `{want}` on this key",
            bytes[0], bytes[1]
        ));
    }
    if bytes[2] != VERSION {
        return bad(format!(
            "version {}: this build reads version {VERSION}",
            bytes[2]
        ));
    }
    if bytes[3] != 0 {
        return bad(format!("flags {:#04x}: expected 0", bytes[3]));
    }
    let sequence = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    let n = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    if n == 0 || n > kind.most() {
        return bad(format!("{n} values: expected 1 to {}", kind.most()));
    }
    if bytes.len() != HEADER + ENTRY * n {
        return bad(format!(
            "{} bytes for {n} values: expected {}",
            bytes.len(),
            HEADER + ENTRY * n
        ));
    }
    let entries = bytes[HEADER..].chunks_exact(ENTRY).map(|e| {
        (
            u16::from_le_bytes([e[0], e[1]]),
            f32::from_le_bytes([e[2], e[3], e[4], e[5]]) as f64,
        )
    });
    let check = |number: u16, v: f64| {
        if v.is_finite() && v.abs() <= MAX_STREAM_VALUE {
            Ok(())
        } else {
            Err(BadFrame(format!(
                "value {v} of {number}: expected a finite number within ±{MAX_STREAM_VALUE}"
            )))
        }
    };
    let command = match kind {
        Kind::Faps => {
            let mut v = Vec::with_capacity(n);
            for (number, x) in entries {
                let known = u8::try_from(number).ok().and_then(fap::by_number);
                let Some(info) = known else {
                    return bad(format!("FAP {number}: expected 1 to {}", fap::FAP_COUNT));
                };
                check(number, x)?;
                v.push((info.number, x));
            }
            Command::Faps(v)
        }
        Kind::Baps => {
            let mut v = Vec::with_capacity(n);
            for (number, x) in entries {
                if bap::by_id(number).is_none() {
                    return bad(format!("BAP {number}: expected 1 to {}", bap::BAP_COUNT));
                }
                check(number, x)?;
                v.push((number, x));
            }
            Command::Baps(v)
        }
    };
    Ok(Frame { sequence, command })
}

/// Frames received on one stream, and what the sequence numbers say was
/// lost between them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Sequence {
    pub frames: u64,
    /// Frames the sequence numbers skipped.
    pub lost: u64,
    /// Frames that came with a number already passed (late or repeated).
    pub out_of_order: u64,
    #[serde(skip)]
    last: Option<u32>,
}

impl Sequence {
    /// Count a frame numbered `n`.
    pub fn saw(&mut self, n: u32) {
        self.frames += 1;
        if let Some(last) = self.last {
            let step = n.wrapping_sub(last);
            // A step of more than half the range is a frame from before
            // the last one, not four billion lost.
            if step == 0 || step > u32::MAX / 2 {
                self.out_of_order += 1;
                return;
            }
            self.lost += u64::from(step - 1);
        }
        self.last = Some(n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_is_laid_out_as_documented() {
        let mut b = Vec::new();
        // open_jaw (FAP 3) at 300 FAPU, frame 7.
        encode(Kind::Faps, 7, &[(3, 300.0)], &mut b);
        // Worked by hand: "AF", 1, 0, 7 LE, 1 LE, 3 LE, 300.0f32 = 0x43960000 LE.
        assert_eq!(
            b,
            [
                b'A', b'F', 1, 0, 7, 0, 0, 0, 1, 0, 3, 0, 0x00, 0x00, 0x96, 0x43
            ]
        );
        let f = decode(Kind::Faps, &b).unwrap();
        assert_eq!(f.sequence, 7);
        assert_eq!(f.command, Command::Faps(vec![(3, 300.0)]));
    }

    #[test]
    fn bad_frames_are_refused_whole_with_the_reason() {
        let mut b = Vec::new();
        encode(Kind::Faps, 0, &[(3, 300.0), (69, 1.0)], &mut b);
        assert!(decode(Kind::Faps, &b).unwrap_err().0.contains("FAP 69"));
        encode(Kind::Faps, 0, &[(3, f32::NAN)], &mut b);
        assert!(decode(Kind::Faps, &b).unwrap_err().0.contains("finite"));
        encode(Kind::Faps, 0, &[(3, 2.0e6)], &mut b);
        assert!(decode(Kind::Faps, &b).is_err());
        // A BAP frame on the FAP key.
        encode(Kind::Baps, 0, &[(1, 5.0)], &mut b);
        assert!(decode(Kind::Faps, &b).unwrap_err().0.contains("magic"));
        assert!(decode(Kind::Baps, &b).is_ok());
        // A count that disagrees with the length.
        encode(Kind::Faps, 0, &[(3, 1.0)], &mut b);
        b.pop();
        assert!(
            decode(Kind::Faps, &b)
                .unwrap_err()
                .0
                .contains("expected 16")
        );
        assert!(decode(Kind::Faps, &b[..4]).is_err());
        encode(Kind::Baps, 0, &[(297, 1.0)], &mut b);
        assert!(decode(Kind::Baps, &b).unwrap_err().0.contains("BAP 297"));
        encode(Kind::Faps, 0, &[], &mut b);
        assert!(decode(Kind::Faps, &b).is_err());
        let mut v2 = Vec::new();
        encode(Kind::Faps, 0, &[(3, 1.0)], &mut v2);
        v2[2] = 2;
        assert!(decode(Kind::Faps, &v2).unwrap_err().0.contains("version 2"));
    }

    #[test]
    fn sequence_numbers_count_what_was_lost() {
        let mut s = Sequence::default();
        for n in [u32::MAX - 1, u32::MAX, 0, 1, 4, 3, 5] {
            s.saw(n);
        }
        // 1 → 4 skips 2 and 3; 3 then arrives late; the wrap loses nothing.
        assert_eq!((s.frames, s.lost, s.out_of_order), (7, 2, 1));
    }
}

/// What a ROS 2 message becomes on the way through `zenoh-bridge-ros2dds`:
/// CDR, a 4-byte encapsulation header (`00 01 00 00`: little-endian plain
/// CDR) and the message's fields. A figure takes a `std_msgs/msg/String`
/// on `cmd` (the JSON inside it) and a `std_msgs/msg/UInt8MultiArray` with
/// an empty layout on `faps`/`baps` (our frame inside it), beside the
/// plain payloads: JSON never starts with a 0 byte, and a frame starts with
/// `A`, so the two cannot be confused. Anything else is refused.
pub mod cdr {
    use super::BadFrame;

    /// Little-endian plain CDR (XCDR1), the encapsulation ROS 2 uses.
    pub const HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

    /// Whether `b` is CDR-encapsulated at all (its first byte is 0).
    pub fn is_cdr(b: &[u8]) -> bool {
        b.first() == Some(&0)
    }

    fn header(b: &[u8]) -> Result<&[u8], BadFrame> {
        match b.get(..4) {
            Some(h) if h == HEADER => Ok(&b[4..]),
            Some([0, 0, ..]) => Err(BadFrame(
                "big-endian CDR: expected the little-endian encapsulation 00 01 00 00".into(),
            )),
            _ => Err(BadFrame(
                "a CDR payload shorter than its header, or not plain CDR".into(),
            )),
        }
    }

    fn u32_at(b: &[u8], at: usize) -> Result<usize, BadFrame> {
        b.get(at..at + 4)
            .map(|x| u32::from_le_bytes([x[0], x[1], x[2], x[3]]) as usize)
            .ok_or_else(|| BadFrame("a CDR message cut short".into()))
    }

    /// The text of a `std_msgs/msg/String`.
    pub fn string(b: &[u8]) -> Result<&str, BadFrame> {
        let body = header(b)?;
        let n = u32_at(body, 0)?;
        // The length counts the terminating NUL.
        let s = body
            .get(4..4 + n)
            .filter(|s| n >= 1 && s[n - 1] == 0)
            .ok_or_else(|| BadFrame(format!("a CDR string of {n} bytes in a shorter message")))?;
        std::str::from_utf8(&s[..n - 1])
            .map_err(|_| BadFrame("a CDR string that is not UTF-8".into()))
    }

    /// The data of a `std_msgs/msg/UInt8MultiArray` whose layout has no
    /// dimensions (as `ros2 topic pub` and rclpy send it by default).
    pub fn bytes(b: &[u8]) -> Result<&[u8], BadFrame> {
        let body = header(b)?;
        let dims = u32_at(body, 0)?;
        if dims != 0 {
            return Err(BadFrame(format!(
                "a UInt8MultiArray with {dims} layout dimension(s): send the frame with an empty layout"
            )));
        }
        // data_offset (ignored: the frame is all of data), then data's length.
        let n = u32_at(body, 8)?;
        body.get(12..12 + n)
            .ok_or_else(|| BadFrame(format!("{n} data bytes in a shorter message")))
    }

    /// `text` as a `std_msgs/msg/String`, for a ROS 2 subscriber of status.
    pub fn from_string(text: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(text.len() + 9);
        out.extend_from_slice(&HEADER);
        out.extend_from_slice(&(text.len() as u32 + 1).to_le_bytes());
        out.extend_from_slice(text.as_bytes());
        out.push(0);
        out
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn ros_messages_are_unwrapped_as_the_bridge_wraps_them() {
            // std_msgs/String "{}" by hand: header, length 3 (with the NUL), '{', '}', 0.
            let s = [0, 1, 0, 0, 3, 0, 0, 0, b'{', b'}', 0];
            assert_eq!(string(&s).unwrap(), "{}");
            assert_eq!(from_string("{}"), s);
            assert!(string(&s[..9]).is_err());
            // UInt8MultiArray, empty layout: dims 0, data_offset 0, 2 bytes "AF".
            let a = [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, b'A', b'F'];
            assert_eq!(bytes(&a).unwrap(), b"AF");
            let mut dims = a;
            dims[4] = 1;
            assert!(bytes(&dims).unwrap_err().0.contains("empty layout"));
            assert!(
                string(&[0, 0, 0, 0, 1, 0, 0, 0, 0])
                    .unwrap_err()
                    .0
                    .contains("big-endian")
            );
            assert!(is_cdr(&s) && !is_cdr(b"{\"type\":\"neutral\"}") && !is_cdr(b"AF"));
        }
    }
}
