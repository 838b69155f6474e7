//! What the loop measures while it runs, aggregated in place: nothing here
//! allocates or formats after construction, so the tick can record freely.

use serde::Serialize;

/// Durations in 1 µs buckets up to [`Histogram::SPAN_US`], with the rest
/// counted as overflow (their maximum is still exact).
#[derive(Clone, Debug)]
pub struct Histogram {
    buckets: Box<[u32]>,
    overflow: u64,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
}

/// Summary figures of a histogram, in µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// Range of the buckets: lateness or a transfer beyond 20 ms is a fault
    /// worth seeing as such, not a distribution worth resolving.
    pub const SPAN_US: usize = 20_000;

    pub fn new() -> Self {
        Histogram {
            buckets: vec![0; Self::SPAN_US].into_boxed_slice(),
            overflow: 0,
            count: 0,
            sum_ns: 0,
            max_ns: 0,
        }
    }

    #[inline]
    pub fn record(&mut self, ns: u64) {
        let us = (ns / 1000) as usize;
        match self.buckets.get_mut(us) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// The value below which a fraction `q` of the samples lie (the bucket's
    /// upper edge, so it errs high by under 1 µs, but never above the max).
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &b) in self.buckets.iter().enumerate() {
            seen += u64::from(b);
            if seen >= rank {
                return ((i + 1) as f64).min(self.max_ns as f64 / 1000.0);
            }
        }
        self.max_ns as f64 / 1000.0
    }

    pub fn stats(&self) -> Stats {
        Stats {
            count: self.count,
            mean_us: if self.count == 0 {
                0.0
            } else {
                self.sum_ns as f64 / self.count as f64 / 1000.0
            },
            p50_us: self.quantile_us(0.50),
            p99_us: self.quantile_us(0.99),
            max_us: self.max_ns as f64 / 1000.0,
        }
    }

    /// Non-empty buckets as (µs, count), plus overflow as (SPAN_US, n).
    pub fn nonzero(&self) -> Vec<(u32, u32)> {
        let mut v: Vec<(u32, u32)> = self
            .buckets
            .iter()
            .enumerate()
            .filter(|(_, b)| **b > 0)
            .map(|(i, b)| (i as u32, *b))
            .collect();
        if self.overflow > 0 {
            v.push((
                Self::SPAN_US as u32,
                self.overflow.min(u64::from(u32::MAX)) as u32,
            ));
        }
        v
    }
}

/// Per-channel counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ChannelCounters {
    /// Ticks whose target was outside the limits.
    pub limit_hits: u64,
    /// Ticks whose step the velocity limit shortened.
    pub velocity_limited: u64,
    /// Ticks whose change of velocity the acceleration limit cut.
    pub acceleration_limited: u64,
    /// Sum and maximum of |position − previous command| (native units).
    pub tracking_sum_sq: f64,
    pub tracking_max: f64,
    pub tracking_samples: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_hand() {
        let mut h = Histogram::new();
        // 100 samples: 1..=100 µs.
        for us in 1..=100u64 {
            h.record(us * 1000 + 500);
        }
        let s = h.stats();
        assert_eq!(s.count, 100);
        assert_eq!(s.p50_us, 51.0);
        assert_eq!(s.p99_us, 100.0);
        assert!((s.max_us - 100.5).abs() < 1e-9);
        h.record(50_000_000);
        assert_eq!(h.stats().max_us, 50_000.0);
        assert_eq!(h.nonzero().last(), Some(&(20_000, 1)));
    }
}
