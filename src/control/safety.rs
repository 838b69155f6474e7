//! Safety, always on: clamp to limits, then limit velocity, then
//! acceleration, so a step in the input becomes a smooth ramp and no command
//! ever leaves the channel's range.
//!
//! In the data flow this sits between the rig map and the backend. It works
//! in native device units per tick. The braking bound is the discrete one:
//! from velocity `v`, decelerating by `a·dt` each tick covers at most
//! `a·dt²·(n(n+1)/2 + 1/8)` with `n = v/(a·dt)`, so capping `v` at
//! `(√(8·a·d) − a·dt)/2` guarantees stopping within the distance `d` to the
//! target. Since every target is inside the limits, the position never
//! overshoots them either, and the final clamp is only a guard against
//! rounding.

/// One channel's limits, native units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub min: f64,
    pub max: f64,
    /// Per second.
    pub max_velocity: f64,
    /// Per second squared.
    pub max_acceleration: f64,
    /// Target changes up to this size are ignored.
    pub deadband: f64,
}

/// Which limits shaped this tick's command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Hits {
    /// The target was outside min..=max.
    pub position: bool,
    /// The step was cut to the maximum velocity (or the braking bound).
    pub velocity: bool,
    /// The change of velocity was cut to the maximum acceleration.
    pub acceleration: bool,
}

/// The limiter of one channel: its last command and velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limiter {
    pub limits: Limits,
    pub position: f64,
    pub velocity: f64,
    /// The target the deadband compares against.
    held: f64,
}

impl Limiter {
    /// A limiter at rest at `start` (clamped into the limits: a device found
    /// outside them is brought in, never commanded further out).
    pub fn new(limits: Limits, start: f64) -> Self {
        let start = if start.is_finite() {
            start.clamp(limits.min, limits.max)
        } else {
            limits.min + 0.5 * (limits.max - limits.min)
        };
        Limiter {
            limits,
            position: start,
            velocity: 0.0,
            held: start,
        }
    }

    /// The next command towards `target`, `dt` seconds after the last.
    #[inline]
    pub fn step(&mut self, target: f64, dt: f64) -> (f64, Hits) {
        let l = self.limits;
        let mut hits = Hits::default();
        // A NaN target (a broken map or input) holds the last target.
        let raw = if target.is_finite() {
            target
        } else {
            self.held
        };
        let clamped = raw.clamp(l.min, l.max);
        hits.position = clamped != raw;
        if (clamped - self.held).abs() > l.deadband {
            self.held = clamped;
        }
        let target = self.held;

        let a = l.max_acceleration;
        let d = target - self.position;
        let dist = d.abs();
        // Reach the target this tick if nothing else limits.
        let mut v = d / dt;
        if v.abs() > l.max_velocity {
            v = l.max_velocity.copysign(d);
            hits.velocity = true;
        }
        // Never faster than we can brake from before the target; a final
        // step small enough to stop from in one tick is always allowed.
        let brake = ((8.0 * a * dist).sqrt() - a * dt) * 0.5;
        let brake = brake.max((dist / dt).min(a * dt));
        if v.abs() > brake {
            v = brake.copysign(d);
            hits.velocity = true;
        }
        let dv = a * dt;
        let lo = self.velocity - dv;
        let hi = self.velocity + dv;
        if v < lo || v > hi {
            v = v.clamp(lo, hi);
            hits.acceleration = true;
        }
        let mut next = self.position + v * dt;
        if next < l.min || next > l.max {
            next = next.clamp(l.min, l.max);
            v = (next - self.position) / dt;
        }
        self.position = next;
        self.velocity = v;
        (next, hits)
    }

    /// Whether the channel is at `target` and at rest (within `tol`).
    pub fn settled(&self, target: f64, tol: f64, dt: f64) -> bool {
        (self.position - target).abs() <= tol
            && self.velocity.abs() <= self.limits.max_acceleration * dt + 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: Limits = Limits {
        min: 0.0,
        max: 4000.0,
        max_velocity: 1000.0,
        max_acceleration: 10_000.0,
        deadband: 0.0,
    };

    #[test]
    fn a_step_becomes_a_ramp() {
        let dt = 0.01;
        let mut lim = Limiter::new(L, 1000.0);
        let mut out = vec![1000.0];
        for _ in 0..400 {
            out.push(lim.step(3000.0, dt).0);
        }
        // First tick: accelerate by a·dt = 100/s, so move 1 tick.
        assert!((out[1] - 1001.0).abs() < 1e-9, "{}", out[1]);
        // Cruise at 1000/s = 10 per tick, and arrive without overshoot.
        let steps: Vec<f64> = out.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(steps.iter().all(|s| *s <= 10.0 + 1e-9 && *s >= -1e-9));
        assert!(out.iter().all(|&p| p <= 3000.0 + 1e-9));
        assert!((out.last().unwrap() - 3000.0).abs() < 1e-9);
        // 2000 ticks at up to 10/tick with 0.1 s ramps take a little over 2 s.
        let arrived = out.iter().position(|&p| (p - 3000.0).abs() < 1e-9).unwrap();
        assert!((200..=215).contains(&arrived), "{arrived}");
    }

    #[test]
    fn targets_outside_the_limits_are_clamped_and_counted() {
        let mut lim = Limiter::new(L, 3999.0);
        let (p, h) = lim.step(9000.0, 0.01);
        assert!(h.position && p <= 4000.0);
        let (_, h) = lim.step(f64::NAN, 0.01);
        assert!(!h.position);
    }

    #[test]
    fn deadband_ignores_small_changes() {
        let mut lim = Limiter::new(Limits { deadband: 5.0, ..L }, 2000.0);
        for _ in 0..100 {
            lim.step(2004.0, 0.01);
        }
        assert_eq!(lim.position, 2000.0);
        for _ in 0..100 {
            lim.step(2006.0, 0.01);
        }
        assert!((lim.position - 2006.0).abs() < 1e-9);
    }
}
