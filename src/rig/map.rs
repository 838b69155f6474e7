//! Per-channel maps from animation parameters to a device position, and back.
//!
//! A rig file states a map in the channel's unit (degrees, µs or native) with
//! gains, offsets, tables and inversion; [`Map`] is that map compiled once into
//! the device's native unit, so the tick evaluates a few multiply-adds or one
//! table look-up and converts nothing. Like Hanson's pau2motors, a channel is
//! parameter(s) → map → clamp; the clamp belongs to the safety stage.

use std::fmt;

/// One animation parameter a channel reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum Param {
    /// A FAP number, 1..=68.
    Fap(u8),
    /// A BAP id, 1..=296.
    Bap(u16),
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Param::Fap(n) => {
                let name = crate::mpeg4::fap::by_number(n).map_or("?", |i| i.name);
                write!(f, "{name}")
            }
            Param::Bap(n) => {
                let name = crate::mpeg4::bap::by_id(n).map_or("?", |i| i.name);
                write!(f, "{name}")
            }
        }
    }
}

/// A compiled map. Parameters are referred to by their index in the rig's
/// list of used parameters ([`super::Rig::params`]), so the sampler hands the
/// tick one dense slice.
#[derive(Clone, Debug, PartialEq)]
pub enum Map {
    /// `native = base + Σ coeff · value`: one FAP with gain and offset, or a
    /// weighted sum of several.
    Linear { base: f64, terms: Vec<(usize, f64)> },
    /// A piecewise-linear table of (parameter, native position) points,
    /// parameters strictly increasing; held flat beyond the ends.
    Table {
        param: usize,
        points: Vec<(f64, f64)>,
    },
}

impl Map {
    /// The native position for the sampled parameter values.
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        match self {
            Map::Linear { base, terms } => {
                let mut acc = *base;
                for &(i, c) in terms {
                    acc += c * values[i];
                }
                acc
            }
            Map::Table { param, points } => interpolate(points, values[*param]),
        }
    }

    /// The parameter value that puts the channel at `native`, where the map
    /// has one input and is strictly monotone; `None` otherwise (a weighted
    /// sum has no single inverse). Positions outside the map's range give the
    /// nearest end.
    pub fn inverse(&self, native: f64) -> Option<f64> {
        match self {
            Map::Linear { base, terms } => match terms.as_slice() {
                [(_, c)] if *c != 0.0 => Some((native - base) / c),
                _ => None,
            },
            Map::Table { points, .. } => {
                let strictly = |up: bool| {
                    points
                        .windows(2)
                        .all(|w| if up { w[1].1 > w[0].1 } else { w[1].1 < w[0].1 })
                };
                let swapped: Vec<(f64, f64)> = if strictly(true) {
                    points.iter().map(|&(p, n)| (n, p)).collect()
                } else if strictly(false) {
                    points.iter().rev().map(|&(p, n)| (n, p)).collect()
                } else {
                    return None;
                };
                Some(interpolate(&swapped, native))
            }
        }
    }

    /// Indices of the parameters this map reads.
    pub fn inputs(&self) -> Vec<usize> {
        match self {
            Map::Linear { terms, .. } => terms.iter().map(|t| t.0).collect(),
            Map::Table { param, .. } => vec![*param],
        }
    }
}

/// Linear interpolation through points with increasing x, flat outside.
#[inline]
pub fn interpolate(points: &[(f64, f64)], x: f64) -> f64 {
    let (first, last) = match (points.first(), points.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => return 0.0,
    };
    if x <= first.0 || x.is_nan() {
        return first.1;
    }
    if x >= last.0 {
        return last.1;
    }
    // Tables are short (a handful of calibration points): a linear scan
    // beats a binary search's branches.
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= b.0 {
            let t = (x - a.0) / (b.0 - a.0);
            return a.1 + t * (b.1 - a.1);
        }
    }
    last.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_gain_and_offset() {
        // Jaw: 2048 ticks at rest, 0.5 tick per MNS unit.
        let m = Map::Linear {
            base: 2048.0,
            terms: vec![(0, 0.5)],
        };
        assert_eq!(m.eval(&[400.0]), 2248.0);
        assert_eq!(m.inverse(2248.0), Some(400.0));
    }

    #[test]
    fn weighted_sum_has_no_inverse() {
        // Smile raises the corner, frown lowers it: one servo.
        let m = Map::Linear {
            base: 100.0,
            terms: vec![(0, 1.0), (1, -2.0)],
        };
        assert_eq!(m.eval(&[10.0, 3.0]), 104.0);
        assert_eq!(m.inverse(104.0), None);
    }

    #[test]
    fn table_interpolates_and_holds_ends() {
        let m = Map::Table {
            param: 0,
            points: vec![(0.0, 2048.0), (500.0, 2148.0), (1000.0, 2448.0)],
        };
        assert_eq!(m.eval(&[250.0]), 2098.0);
        assert_eq!(m.eval(&[750.0]), 2298.0);
        assert_eq!(m.eval(&[-50.0]), 2048.0);
        assert_eq!(m.eval(&[5000.0]), 2448.0);
        assert_eq!(m.inverse(2298.0), Some(750.0));
        // A decreasing table (an inverted servo) inverts too.
        let m = Map::Table {
            param: 0,
            points: vec![(0.0, 3000.0), (100.0, 2000.0)],
        };
        assert_eq!(m.inverse(2500.0), Some(50.0));
        // A flat stretch has no single inverse.
        let m = Map::Table {
            param: 0,
            points: vec![(0.0, 1.0), (1.0, 1.0), (2.0, 3.0)],
        };
        assert_eq!(m.inverse(1.0), None);
    }
}
