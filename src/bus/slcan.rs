//! SLCAN (Lawicel ASCII) framing, controller side: CAN frames as the text a
//! CANable-style USB adapter reads and writes on its serial port.
//!
//! Facts from ../shared/reference/animatronics-prior-art.md §9.4: commands end
//! in `\r`; the adapter answers `\r` for OK and BEL (0x07) for an error;
//! `tIIIL<data>` carries a standard frame; `S0`..`S8` pick the bitrate while
//! the channel is closed. Replies may carry a 4-hex-digit timestamp.

use super::rmd::CanFrame;

/// The `Sn` setup command for a bitrate, if SLCAN has one.
pub fn bitrate_command(bitrate: u32) -> Option<&'static str> {
    Some(match bitrate {
        10_000 => "S0\r",
        20_000 => "S1\r",
        50_000 => "S2\r",
        100_000 => "S3\r",
        125_000 => "S4\r",
        250_000 => "S5\r",
        500_000 => "S6\r",
        800_000 => "S7\r",
        1_000_000 => "S8\r",
        _ => return None,
    })
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// Append `tIIIL<data>\r` for a standard frame.
pub fn encode(frame: &CanFrame, out: &mut Vec<u8>) {
    out.push(b't');
    for shift in [8, 4, 0] {
        out.push(HEX[(frame.id >> shift) as usize & 0xF]);
    }
    let len = frame.len.min(8);
    out.push(b'0' + len);
    for &b in &frame.data[..len as usize] {
        out.push(HEX[(b >> 4) as usize]);
        out.push(HEX[(b & 0xF) as usize]);
    }
    out.push(b'\r');
}

fn hex(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// One line from the adapter (without its `\r`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Line {
    /// A received standard frame.
    Frame(CanFrame),
    /// `\r` alone, or `z`/`Z` (transmit acknowledged).
    Ok,
    /// Anything else (version strings, status flags, extended frames).
    Other,
}

/// Parse one line (without the `\r`). Extended and remote frames are
/// reported as `Other`: the RMD bus uses standard data frames only.
pub fn decode(line: &[u8]) -> Line {
    match line {
        [] | [b'z'] | [b'Z'] => Line::Ok,
        [b't', rest @ ..] if rest.len() >= 4 => {
            let id = (|| {
                Some(
                    ((hex(rest[0])? as u16) << 8)
                        | ((hex(rest[1])? as u16) << 4)
                        | hex(rest[2])? as u16,
                )
            })();
            let len = hex(rest[3]).filter(|&l| l <= 8);
            let (Some(id), Some(len)) = (id, len) else {
                return Line::Other;
            };
            let body = &rest[4..];
            // The data, optionally followed by a 4-digit timestamp.
            if body.len() != 2 * len as usize && body.len() != 2 * len as usize + 4 {
                return Line::Other;
            }
            let mut data = [0u8; 8];
            for i in 0..len as usize {
                match (hex(body[2 * i]), hex(body[2 * i + 1])) {
                    (Some(h), Some(l)) => data[i] = h << 4 | l,
                    _ => return Line::Other,
                }
            }
            Line::Frame(CanFrame { id, len, data })
        }
        _ => Line::Other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::rmd;

    #[test]
    fn the_documented_a4_frame() {
        let mut out = Vec::new();
        encode(&rmd::position(1, 36000, 500), &mut out);
        assert_eq!(out, b"t1418A400F401A08C0000\r");
        assert_eq!(bitrate_command(1_000_000), Some("S8\r"));
        assert_eq!(bitrate_command(800_000), Some("S7\r"));
        assert_eq!(bitrate_command(750_000), None);
    }

    #[test]
    fn decodes_frames_with_and_without_timestamp() {
        let want = CanFrame::new(0x241, [0xA4, 0x32, 0x64, 0x00, 0xF4, 0x01, 0x2D, 0x00]);
        assert_eq!(decode(b"t2418A4326400F4012D00"), Line::Frame(want));
        assert_eq!(decode(b"t2418A4326400F4012D00EA5F"), Line::Frame(want));
        assert_eq!(decode(b"z"), Line::Ok);
        assert_eq!(decode(b"t24"), Line::Other);
        assert_eq!(decode(b"t2419A4"), Line::Other);
        assert_eq!(decode(b"tXYZ1FF"), Line::Other);
    }
}
