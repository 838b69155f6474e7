//! What `animatron inspect` tells about a .fap or .bap file: its rate and
//! length, and each parameter that moves with its range.
//!
//! Statistics are over what a player shows, frame by frame: a parameter
//! unmasked in a frame holds its last value ([`super::Held`]), counted from
//! the first frame that sets it. FAPs 1 and 2 are summarised by their first
//! token (viseme_select1, expression_select1, or Greta's single value).

use super::frame::Sequence;
use super::{bap, fap};

/// Range and mean of one parameter over a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamStats {
    pub number: usize,
    pub name: &'static str,
    /// The unit as printed: `MNS`, `AU`, `1e-5 rad`, ...
    pub unit: &'static str,
    pub min: i32,
    pub max: i32,
    pub mean: f64,
    /// Frames in which the parameter had a value (set or held).
    pub frames: usize,
}

impl ParamStats {
    pub fn moves(&self) -> bool {
        self.min != self.max
    }
}

/// Every parameter that has a value somewhere in the sequence.
pub fn stats<const N: usize>(seq: &Sequence<N>) -> Vec<ParamStats> {
    let is_fap = N == super::FAP_SLOTS;
    let mut acc: Vec<Option<(i32, i32, f64, usize)>> = vec![None; N];
    for held in seq.held() {
        for n in held.known.iter().filter(|&n| n > 0 && n < N) {
            let v = held.values[n];
            let e = acc[n].get_or_insert((v, v, 0.0, 0));
            e.0 = e.0.min(v);
            e.1 = e.1.max(v);
            e.2 += v as f64;
            e.3 += 1;
        }
    }
    acc.iter()
        .enumerate()
        .filter_map(|(n, a)| {
            let (min, max, sum, frames) = (*a)?;
            let (name, unit) = if is_fap {
                let info = fap::by_number(n as u8)?;
                (info.name, info.unit.map_or("-", |u| u.as_str()))
            } else {
                let info = bap::by_id(n as u16)?;
                (info.name, info.unit.as_str())
            };
            Some(ParamStats {
                number: n,
                name,
                unit,
                min,
                max,
                mean: sum / frames as f64,
                frames,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg4::frame::{FapFrame, FapSequence};

    #[test]
    fn held_values_count_towards_the_mean() {
        let mut seq = FapSequence::new("t", 25.0);
        for (k, v) in [Some(10), None, Some(40)].into_iter().enumerate() {
            let mut f = FapFrame::new(k as u32);
            f.set(3, 7);
            if let Some(v) = v {
                f.set(31, v);
            }
            seq.frames.push(f);
        }
        let s = stats(&seq);
        let f31 = s.iter().find(|p| p.number == 31).unwrap();
        // 10, held 10, 40: mean 20.
        assert_eq!((f31.min, f31.max, f31.frames), (10, 40, 3));
        assert!((f31.mean - 20.0).abs() < 1e-12);
        let f3 = s.iter().find(|p| p.number == 3).unwrap();
        assert!(!f3.moves());
        assert_eq!(f3.unit, "MNS");
    }
}
