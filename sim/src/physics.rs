//! Servo motion: a profile generator chasing a goal under velocity and acceleration limits, a lagged
//! shaft following the profile, and a thermal/overload model.
//!
//! Each emulator owns one [`Axis`] per actuator and advances it in [`Axis::step`] whenever time
//! moves (lazily, before answering a request), in units of its own protocol (Dynamixel ticks, Maestro
//! quarter-µs, RMD 0.01°). The profile re-plans from the present velocity on every new goal, which is
//! what the X-series e-Manual describes for a Goal Position written during a move.

/// Largest integration step; longer intervals are split so the result does not depend on how often
/// the device is polled (which is what keeps simulated-clock runs repeatable).
pub const MAX_STEP_S: f64 = 0.001;

/// Motion limits for one move. `f64::INFINITY` means unlimited.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// units/s
    pub vmax: f64,
    /// units/s²
    pub amax: f64,
}

/// One actuator's motion state.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Profile (desired trajectory) position.
    pub traj_pos: f64,
    /// Profile velocity, units/s.
    pub traj_vel: f64,
    /// Shaft position (what the encoder reads).
    pub pos: f64,
    /// Shaft velocity, units/s.
    pub vel: f64,
    /// Goal.
    pub goal: f64,
    /// Time constant of the shaft following the profile, s (0 = rigid).
    pub lag_s: f64,
    /// No correction inside this distance of the goal.
    pub deadband: f64,
}

impl Axis {
    /// An axis at rest at `pos`.
    pub fn at(pos: f64) -> Self {
        Self {
            traj_pos: pos,
            traj_vel: 0.0,
            pos,
            vel: 0.0,
            goal: pos,
            lag_s: 0.0,
            deadband: 0.0,
        }
    }

    /// Whether the profile is still moving toward the goal.
    pub fn profile_moving(&self) -> bool {
        self.traj_vel != 0.0 || (self.traj_pos - self.goal).abs() > self.deadband.max(1e-9)
    }

    /// Stop where the shaft is (torque off, watchdog stop): the profile restarts from the shaft.
    pub fn hold(&mut self) {
        self.traj_pos = self.pos;
        self.traj_vel = 0.0;
        self.goal = self.pos;
    }

    /// Let the shaft sit where it is with torque off: nothing drives it.
    pub fn free(&mut self) {
        self.vel = 0.0;
        self.hold();
    }

    /// Advance by `dt` seconds toward the goal under `lim`.
    pub fn step(&mut self, mut dt: f64, lim: Limits) {
        while dt > 0.0 {
            let h = dt.min(MAX_STEP_S);
            self.substep(h, lim);
            dt -= h;
        }
    }

    fn substep(&mut self, h: f64, lim: Limits) {
        let d = self.goal - self.traj_pos;
        if d.abs() <= self.deadband && self.traj_vel == 0.0 {
            // within the deadband: the profile stays put
        } else if !lim.vmax.is_finite() && !lim.amax.is_finite() {
            self.traj_vel = d / h;
            self.traj_pos = self.goal;
        } else {
            let a = lim.amax;
            // Fastest speed from which we can still stop at the goal in whole steps of h (the
            // discrete form of sqrt(2 a |d|); the continuous one makes the end of a move creep).
            let v_stop = if a.is_finite() {
                let ah = a * h;
                ah * ((0.25 + 2.0 * d.abs() / (ah * h)).sqrt() - 0.5)
            } else {
                f64::INFINITY
            };
            let v_des = d.signum() * lim.vmax.min(v_stop).min(d.abs() / h);
            let dv = v_des - self.traj_vel;
            let max_dv = if a.is_finite() { a * h } else { f64::INFINITY };
            let v_new = self.traj_vel + dv.clamp(-max_dv, max_dv);
            let mut p_new = self.traj_pos + v_new * h;
            let mut v_new = v_new;
            // Arrived, or crossed the goal: settle on it.
            let crossed =
                (self.goal - p_new).signum() != d.signum() || (self.goal - p_new).abs() < 1e-6;
            if crossed && (v_new.abs() <= max_dv.max(1e-9) || !a.is_finite()) {
                p_new = self.goal;
                v_new = 0.0;
            }
            self.traj_pos = p_new;
            self.traj_vel = v_new;
        }
        // The shaft follows the profile through a first-order lag.
        let before = self.pos;
        if self.lag_s > 0.0 {
            let k = (h / self.lag_s).min(1.0);
            self.pos += (self.traj_pos - self.pos) * k;
            if (self.pos - self.traj_pos).abs() < 1e-3 && self.traj_vel == 0.0 {
                self.pos = self.traj_pos;
            }
        } else {
            self.pos = self.traj_pos;
        }
        self.vel = (self.pos - before) / h;
    }
}

/// Winding temperature and overload detection.
#[derive(Clone, Debug, PartialEq)]
pub struct Thermal {
    /// Present temperature, °C.
    pub temp_c: f64,
    /// Ambient temperature, °C.
    pub ambient_c: f64,
    /// Temperature rise at 100 % load held forever, °C.
    pub rise_full_c: f64,
    /// Thermal time constant, s.
    pub tau_s: f64,
    /// How long the load has been at or above the overload threshold, s.
    pub overload_s: f64,
}

/// Load fraction at or above which the overload timer runs.
pub const OVERLOAD_LOAD: f64 = 0.95;
/// How long a load above [`OVERLOAD_LOAD`] must last to trip the overload error. The e-Manual only
/// says "persistent"; one second is this emulator's choice.
pub const OVERLOAD_TIME_S: f64 = 1.0;

impl Thermal {
    /// A cold motor at `ambient_c`.
    pub fn new(ambient_c: f64) -> Self {
        // The rise and time constant are estimates for small geared servos (tens of °C over a minute
        // at stall), not published figures.
        Self {
            temp_c: ambient_c,
            ambient_c,
            rise_full_c: 70.0,
            tau_s: 60.0,
            overload_s: 0.0,
        }
    }

    /// Advance by `dt` at load fraction `load` (0..1+). Returns true if the overload timer tripped.
    pub fn step(&mut self, dt: f64, load: f64) -> bool {
        let target = self.ambient_c + self.rise_full_c * load * load;
        let k = 1.0 - (-dt / self.tau_s).exp();
        self.temp_c += (target - self.temp_c) * k;
        if load.abs() >= OVERLOAD_LOAD {
            self.overload_s += dt;
        } else {
            self.overload_s = 0.0;
        }
        self.overload_s >= OVERLOAD_TIME_S
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(axis: &mut Axis, lim: Limits, secs: f64) -> Vec<(f64, f64)> {
        let mut v = Vec::new();
        let n = (secs / 0.001) as usize;
        for _ in 0..n {
            axis.step(0.001, lim);
            v.push((axis.traj_pos, axis.traj_vel));
        }
        v
    }

    #[test]
    fn trapezoid_reaches_goal_within_limits() {
        let mut a = Axis::at(0.0);
        a.goal = 1000.0;
        let lim = Limits {
            vmax: 500.0,
            amax: 1000.0,
        };
        // accel 0.5 s (125 units), cruise 1.5 s (750), decel 0.5 s (125): total 2.5 s
        let trace = run(&mut a, lim, 3.0);
        let vmax = trace.iter().map(|t| t.1).fold(0.0, f64::max);
        assert!(vmax <= 500.0 + 1e-9);
        for w in trace.windows(2) {
            // the last step may settle with up to two steps of acceleration
            assert!((w[1].1 - w[0].1).abs() <= 2.0 * 1000.0 * 0.001 + 1e-6);
        }
        assert_eq!(a.traj_pos, 1000.0);
        let t_arrive = trace.iter().position(|t| t.0 == 1000.0).unwrap() as f64 * 0.001;
        assert!((t_arrive - 2.5).abs() < 0.02, "{t_arrive}");
    }

    #[test]
    fn triangular_for_short_moves_and_reverse_replans() {
        let mut a = Axis::at(0.0);
        a.goal = 100.0;
        let lim = Limits {
            vmax: 1e6,
            amax: 1000.0,
        };
        run(&mut a, lim, 0.2);
        a.goal = -50.0; // reverse mid-move: velocity changes continuously
        let trace = run(&mut a, lim, 2.0);
        assert_eq!(a.traj_pos, -50.0);
        assert!(
            trace
                .windows(2)
                .all(|w| (w[1].1 - w[0].1).abs() <= 2.0 + 1e-6)
        );
    }

    #[test]
    fn unlimited_jumps_and_lag_follows() {
        let mut a = Axis::at(0.0);
        a.lag_s = 0.005;
        a.goal = 10.0;
        a.step(
            0.001,
            Limits {
                vmax: f64::INFINITY,
                amax: f64::INFINITY,
            },
        );
        assert_eq!(a.traj_pos, 10.0);
        assert!(a.pos > 0.0 && a.pos < 10.0);
        a.step(
            0.1,
            Limits {
                vmax: f64::INFINITY,
                amax: f64::INFINITY,
            },
        );
        assert_eq!(a.pos, 10.0);
    }

    #[test]
    fn heat_rises_under_load_and_overload_trips() {
        let mut t = Thermal::new(25.0);
        let mut tripped = false;
        for _ in 0..2000 {
            tripped |= t.step(0.001, 1.0);
        }
        assert!(tripped);
        assert!(t.temp_c > 25.0);
    }
}
