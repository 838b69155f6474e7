//! What the robot shows: servo positions mapped back through each channel's
//! inverse map to the FAPs they stand for, so a picture of the robot's face
//! can sit beside the face the input asked for and limits, lag and
//! calibration show as a visible gap.

use super::Rig;
use super::map::{Map, Param};
use crate::mpeg4::FapFrame;

/// The FAP a channel shows, and how: the parameter its map reads first, and
/// whether that one parameter accounts for the whole position.
fn primary_fap(rig: &Rig, map: &Map) -> Option<(u8, bool)> {
    let (param, alone) = match map {
        Map::Linear { terms, .. } => (terms.first()?.0, terms.len() == 1),
        Map::Table { param, .. } => (*param, true),
    };
    match rig.params.get(param)? {
        Param::Fap(n) => Some((*n, alone)),
        Param::Bap(_) => None,
    }
}

/// The face the servos make: for each channel driven by a FAP, the FAP value
/// that puts the channel where it is (`native[i]` for rig channel `i`, NaN
/// where unknown). A channel whose map sums several parameters (a lid that
/// follows eye pitch) is attributed to its first, as if the others were at
/// neutral; where two channels show one FAP the later wins.
pub fn shown_frame(rig: &Rig, native: &[f64]) -> FapFrame {
    let mut f = FapFrame::new(0);
    for (c, &p) in rig.channels.iter().zip(native) {
        if !p.is_finite() {
            continue;
        }
        let Some((fap, alone)) = primary_fap(rig, &c.map) else {
            continue;
        };
        let value = if alone {
            c.inverse(p)
        } else {
            // Invert the first term alone.
            match &c.map {
                Map::Linear { base, terms } if terms[0].1 != 0.0 => Some((p - base) / terms[0].1),
                _ => None,
            }
        };
        if let Some(v) = value.filter(|v| v.is_finite()) {
            f.set(
                fap as usize,
                v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32,
            );
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    const RIG: &str = r#"
name = "t"
[face]
es0 = 64.0
irisd0 = 11.0
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0
[[bus]]
name = "b"
kind = "dynamixel"
port = "/dev/null"
baud = 1000000
[[channel]]
name = "jaw"
bus = "b"
id = 1
model = "XL330-M288"
unit = "native"
source = { fap = "open_jaw", gain = 2.0 }
min = 1500
max = 3000
neutral = 2048
max_velocity = 1000
max_acceleration = 10000
"#;

    #[test]
    fn a_servo_position_becomes_the_fap_that_asks_for_it() {
        let rig = Rig::parse(RIG, "t.toml").unwrap_or_else(|e| panic!("{e}"));
        // Linear maps count from neutral: native = 2048 + 2 · open_jaw, so a
        // servo at 2648 shows open_jaw 300.
        let f = shown_frame(&rig, &[2648.0]);
        assert_eq!(f.get(3), Some(300));
        assert_eq!(shown_frame(&rig, &[f64::NAN]).get(3), None);
    }
}
