//! MyActuator RMD-X (protocol V3) CAN frames, controller side: what the RMD
//! backend sends each tick and how it reads the replies as feedback.
//!
//! Facts from ../shared/reference/animatronics-prior-art.md §9.3 (the
//! myactuator_rmd SDK and the V2.35 protocol text): request id 0x140 + motor
//! id, reply id 0x240 + motor id, DLC 8, little-endian fields; angles in
//! 0.01° for commands, speeds in 1 dps. The sim decodes with its own code.

/// A CAN 2.0 data frame with a standard id, as both transports carry it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CanFrame {
    pub id: u16,
    pub len: u8,
    pub data: [u8; 8],
}

impl CanFrame {
    pub fn new(id: u16, data: [u8; 8]) -> Self {
        CanFrame { id, len: 8, data }
    }

    pub fn payload(&self) -> &[u8] {
        &self.data[..self.len.min(8) as usize]
    }
}

pub const REQUEST_BASE: u16 = 0x140;
pub const REPLY_BASE: u16 = 0x240;

pub mod cmd {
    pub const MOTOR_OFF: u8 = 0x80;
    pub const STOP: u8 = 0x81;
    pub const MULTI_TURN_ANGLE: u8 = 0x92;
    pub const STATUS_1: u8 = 0x9A;
    pub const POSITION_WITH_SPEED: u8 = 0xA4;
    pub const WATCHDOG: u8 = 0xB3;
}

fn request(motor: u8, data: [u8; 8]) -> CanFrame {
    CanFrame::new(REQUEST_BASE + motor as u16, data)
}

/// 0xA4: go to `angle_centideg` (0.01°, multi-turn) at no more than `max_dps`.
pub fn position(motor: u8, angle_centideg: i32, max_dps: u16) -> CanFrame {
    let s = max_dps.to_le_bytes();
    let a = angle_centideg.to_le_bytes();
    request(
        motor,
        [
            cmd::POSITION_WITH_SPEED,
            0,
            s[0],
            s[1],
            a[0],
            a[1],
            a[2],
            a[3],
        ],
    )
}

/// 0x80: torque off.
pub fn motor_off(motor: u8) -> CanFrame {
    request(motor, [cmd::MOTOR_OFF, 0, 0, 0, 0, 0, 0, 0])
}

/// 0x81: stop where it is, holding.
pub fn stop(motor: u8) -> CanFrame {
    request(motor, [cmd::STOP, 0, 0, 0, 0, 0, 0, 0])
}

/// 0x92: ask for the multi-turn angle.
pub fn read_angle(motor: u8) -> CanFrame {
    request(motor, [cmd::MULTI_TURN_ANGLE, 0, 0, 0, 0, 0, 0, 0])
}

/// 0x9A: ask for temperature, voltage and the error state.
pub fn read_status(motor: u8) -> CanFrame {
    request(motor, [cmd::STATUS_1, 0, 0, 0, 0, 0, 0, 0])
}

/// 0xB3: stop the motor by itself if no command arrives for `timeout_ms`
/// (0 disables), so a crashed controller cannot leave a neck driving.
pub fn watchdog(motor: u8, timeout_ms: u32) -> CanFrame {
    let t = timeout_ms.to_le_bytes();
    request(motor, [cmd::WATCHDOG, 0, 0, 0, t[0], t[1], t[2], t[3]])
}

/// What a reply says about the motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reply {
    /// Reply to 0xA4 (and the other motion commands): temperature °C,
    /// torque current in A, speed in dps, angle in whole degrees.
    Motion {
        motor: u8,
        temperature_c: i8,
        current_a: f32,
        speed_dps: i16,
        angle_deg: i16,
    },
    /// Reply to 0x92: multi-turn angle in 0.01°.
    Angle { motor: u8, angle_centideg: i32 },
    /// Reply to 0x9A: temperature °C, bus voltage V, error code bits.
    Status {
        motor: u8,
        temperature_c: i8,
        voltage_v: f32,
        errors: u16,
    },
    /// Any other echo (0x80, 0x81, 0xB3 acknowledge by echoing).
    Ack { motor: u8, command: u8 },
}

/// Decode a frame from the bus; `None` for frames that are not RMD replies.
pub fn decode(frame: &CanFrame) -> Option<Reply> {
    if !(REPLY_BASE + 1..=REPLY_BASE + 32).contains(&frame.id) || frame.len != 8 {
        return None;
    }
    let motor = (frame.id - REPLY_BASE) as u8;
    let d = frame.data;
    let i16at = |i: usize| i16::from_le_bytes([d[i], d[i + 1]]);
    Some(match d[0] {
        cmd::POSITION_WITH_SPEED | 0xA1 | 0xA2 | 0x9C => Reply::Motion {
            motor,
            temperature_c: d[1] as i8,
            current_a: i16at(2) as f32 * 0.01,
            speed_dps: i16at(4),
            angle_deg: i16at(6),
        },
        cmd::MULTI_TURN_ANGLE => Reply::Angle {
            motor,
            angle_centideg: i32::from_le_bytes([d[4], d[5], d[6], d[7]]),
        },
        cmd::STATUS_1 => Reply::Status {
            motor,
            temperature_c: d[1] as i8,
            voltage_v: u16::from_le_bytes([d[4], d[5]]) as f32 * 0.1,
            errors: u16::from_le_bytes([d[6], d[7]]),
        },
        command => Reply::Ack { motor, command },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_strings_from_the_protocol() {
        // +360.00° at 500 dps: A4 00 F4 01 A0 8C 00 00, to motor 1 on 0x141.
        let f = position(1, 36000, 500);
        assert_eq!(f.id, 0x141);
        assert_eq!(f.data, [0xA4, 0x00, 0xF4, 0x01, 0xA0, 0x8C, 0x00, 0x00]);
        // −360.00°: A4 00 F4 01 60 73 FF FF.
        assert_eq!(
            position(1, -36000, 500).data,
            [0xA4, 0x00, 0xF4, 0x01, 0x60, 0x73, 0xFF, 0xFF]
        );
        assert_eq!(watchdog(3, 500).data, [0xB3, 0, 0, 0, 0xF4, 0x01, 0, 0]);
        assert_eq!(motor_off(2).id, 0x142);
    }

    #[test]
    fn decodes_the_documented_reply() {
        // A4 32 64 00 F4 01 2D 00 = 50 °C, 1.00 A, 500 dps, 45°.
        let f = CanFrame::new(0x241, [0xA4, 0x32, 0x64, 0x00, 0xF4, 0x01, 0x2D, 0x00]);
        match decode(&f) {
            Some(Reply::Motion {
                motor: 1,
                temperature_c: 50,
                current_a,
                speed_dps: 500,
                angle_deg: 45,
            }) => {
                assert!((current_a - 1.0).abs() < 1e-6)
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(decode(&CanFrame::new(0x141, [0xA4; 8])), None);
    }
}

/// One RMD motor as the backend drives it.
#[derive(Clone, Debug, PartialEq)]
pub struct MotorSetup {
    pub id: u8,
    /// The speed cap sent with every 0xA4, dps.
    pub max_dps: u16,
    /// 0xB3 communication-loss timeout armed at start, ms.
    pub watchdog_ms: u32,
}

/// What the backend last heard from a motor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorFeedback {
    /// Multi-turn angle, 0.01° (from 0x92 at start, whole degrees from 0xA4 replies after).
    pub angle_centideg: i32,
    pub speed_dps: i16,
    pub current_a: f32,
    pub temperature_c: i8,
}

/// A chain of RMD motors on one CAN port (SocketCAN or SLCAN).
pub struct Rmd<P: super::can::CanPort> {
    port: P,
    motors: Vec<MotorSetup>,
    feedback: Vec<Option<MotorFeedback>>,
    misses: Vec<u32>,
    bitrate: u32,
}

/// Time a standard 8-byte data frame takes on the bus, worst case with
/// stuffing bits: 135 bits (44 + 64 data bits, plus up to 19 stuff bits, plus
/// the 3-bit interframe space, rounded up).
pub fn frame_time(bitrate: u32) -> std::time::Duration {
    std::time::Duration::from_nanos(135 * 1_000_000_000 / bitrate.max(1) as u64)
}

impl<P: super::can::CanPort> Rmd<P> {
    pub fn new(port: P, bitrate: u32) -> Self {
        Rmd {
            port,
            motors: Vec::new(),
            feedback: Vec::new(),
            misses: Vec::new(),
            bitrate,
        }
    }

    /// Send `frame` and wait for the reply of `motor` with the same command
    /// byte, within a few frame times.
    fn ask(&mut self, frame: CanFrame, motor: u8) -> std::io::Result<Option<Reply>> {
        self.port.send(&frame)?;
        // Off the tick path (start, status, scan): generous, so a slow
        // adapter line or a busy host does not make a motor look missing.
        let deadline = std::time::Instant::now()
            + frame_time(self.bitrate) * 4
            + self.port.line_time(1)
            + std::time::Duration::from_millis(20);
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            let Some(f) = self.port.recv(left)? else {
                return Ok(None);
            };
            if f.id == REPLY_BASE + motor as u16 && f.data[0] == frame.data[0] {
                return Ok(decode(&f));
            }
        }
    }

    /// Arm each motor's watchdog and read where it is, so the first command
    /// ramps from the present angle. Returns the ids that did not answer.
    pub fn start(&mut self, motors: &[MotorSetup]) -> std::io::Result<Vec<u8>> {
        self.motors = motors.to_vec();
        self.feedback = vec![None; motors.len()];
        self.misses = vec![0; motors.len()];
        let mut missing = Vec::new();
        for (i, m) in motors.iter().enumerate() {
            if self.ask(watchdog(m.id, m.watchdog_ms), m.id)?.is_none() {
                missing.push(m.id);
                continue;
            }
            if let Some(Reply::Angle { angle_centideg, .. }) = self.ask(read_angle(m.id), m.id)? {
                self.feedback[i] = Some(MotorFeedback {
                    angle_centideg,
                    ..MotorFeedback::default()
                });
            } else {
                missing.push(m.id);
            }
        }
        Ok(missing)
    }

    /// One 0xA4 per motor with its speed cap; each reply updates feedback.
    /// Returns how many replied.
    pub fn write_positions(&mut self, angles_centideg: &[i32]) -> std::io::Result<usize> {
        for (m, &a) in self.motors.iter().zip(angles_centideg) {
            self.port.send(&position(m.id, a, m.max_dps))?;
        }
        let n = self.motors.len().min(angles_centideg.len());
        let deadline = std::time::Instant::now()
            + frame_time(self.bitrate) * (2 * n as u32 + 2)
            + self.port.line_time(n)
            + std::time::Duration::from_millis(1);
        for m in self.misses.iter_mut().take(n) {
            *m += 1;
        }
        let mut got = 0;
        while got < n {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                break;
            }
            let Some(f) = self.port.recv(left)? else {
                break;
            };
            if let Some(Reply::Motion {
                motor,
                temperature_c,
                current_a,
                speed_dps,
                angle_deg,
            }) = decode(&f)
                && let Some(i) = self.motors.iter().position(|m| m.id == motor)
            {
                self.feedback[i] = Some(MotorFeedback {
                    angle_centideg: angle_deg as i32 * 100,
                    speed_dps,
                    current_a,
                    temperature_c,
                });
                if self.misses[i] > 0 {
                    self.misses[i] = 0;
                    got += 1;
                }
            }
        }
        Ok(got)
    }

    /// Torque off on every motor (0x80), at the end of a run.
    pub fn motors_off(&mut self) -> std::io::Result<()> {
        for i in 0..self.motors.len() {
            let id = self.motors[i].id;
            self.port.send(&motor_off(id))?;
        }
        Ok(())
    }

    /// Query status (0x9A) of one motor: temperature, voltage, error bits.
    pub fn status(&mut self, motor: u8) -> std::io::Result<Option<Reply>> {
        self.ask(read_status(motor), motor)
    }

    pub fn feedback(&self, i: usize) -> Option<MotorFeedback> {
        *self.feedback.get(i)?
    }

    /// The id of motor `i` (rig order).
    pub fn motor_id(&self, i: usize) -> u8 {
        self.motors.get(i).map_or(0, |m| m.id)
    }

    pub fn misses(&self, i: usize) -> u32 {
        self.misses.get(i).copied().unwrap_or(0)
    }
}

/// The loop's view of an RMD chain: targets in 0.01° as `f64`. Every tick
/// sends 0xA4 with the channel's speed cap; the replies are the feedback.
pub struct RmdBus<P: super::can::CanPort> {
    pub rmd: Rmd<P>,
    /// The motors stop by themselves when no command arrives for this long
    /// (0xB3), so a crashed controller cannot leave a neck driving.
    pub watchdog_ms: u32,
    /// The speed cap sent with each 0xA4 is the host's limit times this, so
    /// the motor never fights the host's ramp but still caps a runaway.
    pub margin: f64,
    angles: Vec<i32>,
    faults: Vec<String>,
    started: std::time::Instant,
    answering: Vec<bool>,
    streak: Vec<u32>,
    /// (motor, came back, when), preallocated so a tick notes one without allocating.
    events: Vec<(u8, bool, std::time::Duration)>,
}

impl<P: super::can::CanPort> RmdBus<P> {
    pub fn new(rmd: Rmd<P>, watchdog_ms: u32) -> Self {
        RmdBus {
            rmd,
            watchdog_ms,
            margin: 1.25,
            angles: Vec::new(),
            faults: Vec::new(),
            started: std::time::Instant::now(),
            answering: Vec::new(),
            streak: Vec::new(),
            events: Vec::with_capacity(64),
        }
    }
}

impl<P: super::can::CanPort> super::Bus for RmdBus<P> {
    fn start(
        &mut self,
        channels: &[super::BusChannel],
        present: &mut [f64],
    ) -> Result<(), super::BusError> {
        let motors: Vec<MotorSetup> = channels
            .iter()
            .map(|c| MotorSetup {
                id: c.id.clamp(1, 32) as u8,
                // Native units are 0.01°: cdeg/s to dps.
                max_dps: (c.max_velocity / 100.0 * self.margin)
                    .ceil()
                    .clamp(1.0, u16::MAX as f64) as u16,
                watchdog_ms: self.watchdog_ms,
            })
            .collect();
        let missing = self.rmd.start(&motors)?;
        for id in &missing {
            self.faults.push(format!(
                "RMD motor {id} did not answer at start; the others run without it"
            ));
        }
        self.angles = vec![0; channels.len()];
        self.started = std::time::Instant::now();
        self.answering = motors.iter().map(|m| !missing.contains(&m.id)).collect();
        self.streak = vec![0; channels.len()];
        for (i, p) in present.iter_mut().enumerate() {
            *p = self
                .rmd
                .feedback(i)
                .map_or(f64::NAN, |f| f.angle_centideg as f64);
        }
        Ok(())
    }

    fn write(&mut self, targets: &[f64]) -> Result<(), super::BusError> {
        for (a, &t) in self.angles.iter_mut().zip(targets) {
            *a = t.round() as i32;
        }
        self.rmd.write_positions(&self.angles)?;
        Ok(())
    }

    fn read(&mut self, present: &mut [f64]) -> Result<bool, super::BusError> {
        // The 0xA4 replies of this tick's write are the feedback.
        let at = self.started.elapsed();
        if self.answering.len() < present.len() {
            self.answering.resize(present.len(), true);
            self.streak.resize(present.len(), 0);
        }
        for (i, p) in present.iter_mut().enumerate() {
            let misses = self.rmd.misses(i);
            *p = match self.rmd.feedback(i) {
                Some(f) if misses == 0 => f.angle_centideg as f64,
                _ => f64::NAN,
            };
            // Gone after three silent ticks, back after ten good ones, so a
            // flapping motor is one fault.
            self.streak[i] = if misses == 0 {
                self.streak[i].saturating_add(1)
            } else {
                0
            };
            let answering = if self.answering[i] {
                misses < 3
            } else {
                self.streak[i] >= 10
            };
            if answering != self.answering[i] {
                self.answering[i] = answering;
                let id = self.rmd.motor_id(i);
                if self.events.len() < self.events.capacity() {
                    self.events.push((id, answering, at));
                }
            }
        }
        Ok(true)
    }

    fn torque(&mut self, on: bool) -> Result<(), super::BusError> {
        if !on {
            self.rmd.motors_off()?;
        }
        Ok(())
    }

    fn faults(&mut self) -> Vec<String> {
        let mut out = std::mem::take(&mut self.faults);
        for &(id, back, at) in &self.events {
            out.push(if back {
                format!(
                    "RMD motor {id} answers again since {:.2} s",
                    at.as_secs_f64()
                )
            } else {
                format!(
                    "RMD motor {id} stopped answering at {:.2} s",
                    at.as_secs_f64()
                )
            });
        }
        out
    }
}
