//! The layers a live face composes, and their sum: the step between the
//! commands and the loops' live input.
//!
//! ```text
//! idle (blinks, saccades, breathing) ─┐
//! expression (an emotion's clip) ─────┤ sum ─► stream override ─► parameter vector
//! document (a performed APML) ────────┤        (raw FAP/BAP frames,     (one per rig Param)
//! gaze (eyes, then head) ─────────────┘         until the watchdog)
//! ```
//!
//! Everything here is a pure function of the commands and the times they
//! came at (the idle layer's randomness is seeded), so it is tested on
//! made-up times; `serve` drives it on the run's clock. A layer given a new
//! source eases from the value it had (a smootherstep over the transition
//! time): the sum never jumps, whatever arrives. Synthesis is not done
//! here (it can take a while for a long document): [`Prepared`] clips come
//! in ready.

use std::collections::HashMap;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::control::{Sampler, Timeline};
use crate::rig::Param;
use crate::synth::behaviour::behaviour;
use crate::synth::rng::Rng;

/// One degree in the standard's angle unit (AU, 1e-5 rad).
pub const AU_PER_DEG: f64 = std::f64::consts::PI / 180.0 * 1e5;

const FAP_YAW_L: u8 = 23;
const FAP_YAW_R: u8 = 24;
const FAP_PITCH_L: u8 = 25;
const FAP_PITCH_R: u8 = 26;
const FAP_HEAD_PITCH: u8 = 48;
const FAP_HEAD_YAW: u8 = 49;

/// config/lexicon/live.toml: the idle behaviour and the transitions.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveLexicon {
    pub blink: BlinkCfg,
    pub saccade: SaccadeCfg,
    pub breathing: BreathingCfg,
    pub gaze: GazeCfg,
    pub transition: TransitionCfg,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlinkCfg {
    pub interval_min_s: f64,
    pub interval_max_s: f64,
    pub close_s: f64,
    pub shut_s: f64,
    pub open_s: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SaccadeCfg {
    pub max_amplitude_deg: f64,
    pub interval_min_s: f64,
    pub interval_max_s: f64,
    pub ms_per_deg: f64,
    pub base_ms: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BreathingCfg {
    pub rate_per_min: f64,
    pub head_pitch_deg: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GazeCfg {
    pub eye_range_deg: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionCfg {
    pub command_s: f64,
    pub stream_in_s: f64,
    pub stream_out_s: f64,
}

const LIVE: &str = include_str!("../../config/lexicon/live.toml");

/// The embedded live lexicon (checked by a unit test, so it always parses).
pub fn lexicon() -> &'static LiveLexicon {
    static L: OnceLock<LiveLexicon> = OnceLock::new();
    L.get_or_init(|| toml::from_str(LIVE).expect("config/lexicon/live.toml parses (unit-tested)"))
}

/// Which layer a clip plays on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Slot {
    Expression,
    Document,
}

/// A command made ready for the composer: clips synthesised, names turned
/// into numbers.
#[derive(Clone, Debug)]
pub enum Prepared {
    Clip {
        slot: Slot,
        /// What the status calls it (`joy`, `document`).
        name: String,
        timeline: Timeline,
        /// Hold at this time of the clip once it gets there (an emotion
        /// without a duration); `None`: play to the end, then release.
        hold_at: Option<f64>,
    },
    Faps(Vec<(u8, f64)>),
    Baps(Vec<(u16, f64)>),
    Gaze {
        yaw_deg: f64,
        pitch_deg: f64,
    },
    Neutral,
    /// A calibration's jog or sweep ([`super::Command::Jog`],
    /// [`super::Command::Sweep`]): not a layer; `serve`'s composer thread
    /// hands it to its [`super::calibrate::Jogs`], and [`Composer::apply`]
    /// ignores it.
    Jog(super::Command),
    /// A show's cues: each applied when the composer steps to its time
    /// (seconds on the run's clock) and as if it had arrived then, so a
    /// clip starts at its cue however early it was synthesised. A
    /// `Neutral` drops the cues still waiting.
    Scheduled(Vec<(f64, Prepared)>),
    /// A show's stop cue: the composer says so ([`Composer::take_stop`])
    /// when it comes due, and `serve` eases the face to a stop. Scheduled
    /// like any cue, so a client's neutral cancels it with the rest.
    Stop,
}

/// A layer's state in the status stream.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerInfo {
    pub layer: &'static str,
    /// What it plays (an emotion word, `document`, the gaze angles, the
    /// number of streamed parameters).
    pub what: String,
}

enum Source {
    Clip {
        sampler: Box<Sampler>,
        hold_at: Option<f64>,
    },
    Constant(Vec<f64>),
}

/// One layer: what it eases from, since when, toward what.
struct Layer {
    from: Vec<f64>,
    t0: f64,
    source: Option<Source>,
    name: String,
    /// The value at the last step (what a new source eases from).
    value: Vec<f64>,
}

/// Smootherstep: zero velocity and acceleration at both ends.
fn ease(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
}

impl Layer {
    fn new(n: usize) -> Self {
        Layer {
            from: vec![0.0; n],
            t0: f64::NEG_INFINITY,
            source: None,
            name: String::new(),
            value: vec![0.0; n],
        }
    }

    fn set(&mut self, t: f64, source: Option<Source>, name: String) {
        self.from.copy_from_slice(&self.value);
        self.t0 = t;
        self.source = source;
        self.name = name;
    }

    fn active(&self, t: f64, transition: f64) -> bool {
        self.source.is_some() || t - self.t0 < transition
    }

    /// Evaluate at `t` into `self.value`, with `held`/`scratch` as room.
    fn step(&mut self, t: f64, transition: f64, scratch: &mut [f64], other: &mut [f64]) {
        // A clip that has played to its end releases the layer from the
        // instant it ended, not from the step that noticed: the release is
        // then the same whenever the composer steps (two figures of a show
        // release together, whatever their composers' timing).
        if let Some(Source::Clip {
            sampler,
            hold_at: None,
        }) = &self.source
        {
            let d = sampler.duration();
            if t - self.t0 > d {
                sampler.sample(d, other, scratch);
                self.from.copy_from_slice(scratch);
                self.t0 += d;
                self.source = None;
            }
        }
        let w = ease((t - self.t0) / transition);
        match &self.source {
            Some(Source::Clip { sampler, hold_at }) => {
                let mut at = t - self.t0;
                if let Some(h) = hold_at {
                    at = at.min(*h);
                }
                sampler.sample(at, other, scratch);
            }
            Some(Source::Constant(v)) => scratch.copy_from_slice(v),
            None => scratch.fill(0.0),
        }
        for ((v, f), s) in self.value.iter_mut().zip(&self.from).zip(scratch.iter()) {
            *v = f + (s - f) * w;
        }
    }
}

/// The idle layer: blinks, saccades and breathing, seeded.
struct Idle {
    rng: Rng,
    next_blink: f64,
    blink_at: f64,
    next_saccade: f64,
    saccade_from: (f64, f64),
    saccade_to: (f64, f64),
    saccade_at: f64,
    saccade_len: f64,
    blink_faps: Vec<(u8, f64)>,
}

impl Idle {
    fn new(seed: u64, lex: &LiveLexicon, t: f64) -> Self {
        let mut rng = Rng::stream(seed, 0x1D1E);
        let next_blink = t + rng.range(lex.blink.interval_min_s, lex.blink.interval_max_s);
        let next_saccade = t + rng.range(lex.saccade.interval_min_s, lex.saccade.interval_max_s);
        Idle {
            rng,
            next_blink,
            blink_at: f64::NEG_INFINITY,
            next_saccade,
            saccade_from: (0.0, 0.0),
            saccade_to: (0.0, 0.0),
            saccade_at: f64::NEG_INFINITY,
            saccade_len: 0.0,
            blink_faps: behaviour().signal("blink").to_vec(),
        }
    }

    /// How closed the lids are at `t`, 0 to 1.
    fn blink(&mut self, t: f64, c: &BlinkCfg) -> f64 {
        if t >= self.next_blink {
            self.blink_at = self.next_blink;
            self.next_blink = t + self.rng.range(c.interval_min_s, c.interval_max_s);
        }
        let x = t - self.blink_at;
        if x < 0.0 {
            0.0
        } else if x < c.close_s {
            ease(x / c.close_s)
        } else if x < c.close_s + c.shut_s {
            1.0
        } else if x < c.close_s + c.shut_s + c.open_s {
            1.0 - ease((x - c.close_s - c.shut_s) / c.open_s)
        } else {
            0.0
        }
    }

    /// The eyes' offset at `t`, degrees (yaw, pitch).
    fn saccade(&mut self, t: f64, c: &SaccadeCfg) -> (f64, f64) {
        if t >= self.next_saccade {
            let now = self.saccade_offset(t);
            let r = c.max_amplitude_deg * self.rng.next_f64().sqrt();
            let a = self.rng.range(0.0, std::f64::consts::TAU);
            let to = (r * a.cos(), r * a.sin());
            let amp = ((to.0 - now.0).powi(2) + (to.1 - now.1).powi(2)).sqrt();
            self.saccade_from = now;
            self.saccade_to = to;
            self.saccade_at = t;
            self.saccade_len = (c.base_ms + c.ms_per_deg * amp) / 1000.0;
            self.next_saccade = t + self.rng.range(c.interval_min_s, c.interval_max_s);
        }
        self.saccade_offset(t)
    }

    fn saccade_offset(&self, t: f64) -> (f64, f64) {
        let w = if self.saccade_len > 0.0 {
            ease((t - self.saccade_at) / self.saccade_len)
        } else {
            1.0
        };
        (
            self.saccade_from.0 + (self.saccade_to.0 - self.saccade_from.0) * w,
            self.saccade_from.1 + (self.saccade_to.1 - self.saccade_from.1) * w,
        )
    }
}

/// The composer: the layers, and the sum it hands to the loops.
pub struct Composer {
    lex: LiveLexicon,
    params: Vec<Param>,
    fap_slot: [Option<usize>; 69],
    bap_slot: HashMap<u16, usize>,
    watchdog_s: f64,
    idle: Idle,
    idle_on: bool,
    expression: Layer,
    document: Layer,
    gaze: Layer,
    gaze_deg: (f64, f64),
    /// Raw frames: the value, when it last came, and how far it overrides.
    stream: Vec<f64>,
    stream_at: Vec<f64>,
    stream_w: Vec<f64>,
    /// Each streamed parameter's weight as a function of time: `from` at
    /// `since`, rising (frames coming) or falling (stale, or released).
    /// Not integrated step by step, so a weight is the same whenever the
    /// composer steps: a frame's first tick already carries it, however
    /// soon after the composer's last step it came.
    stream_from: Vec<f64>,
    stream_since: Vec<f64>,
    stream_rising: Vec<bool>,
    /// How much of the take-over a frame's first tick carries, seconds
    /// (see [`Composer::with_frame_credit`]).
    frame_credit_s: f64,
    last_t: f64,
    out: Vec<f64>,
    scratch: Vec<f64>,
    other: Vec<f64>,
    /// Scheduled cues not yet due, in time order.
    pending: Vec<(f64, Prepared)>,
    /// A scheduled stop came due.
    stop_due: bool,
}

impl Composer {
    /// A composer for a rig's parameters, its watchdog, starting at `t`
    /// (seconds on the run's clock), the idle layer seeded with `seed`.
    pub fn new(params: &[Param], watchdog_s: f64, seed: u64, t: f64) -> Self {
        let lex = lexicon().clone();
        let n = params.len();
        let mut fap_slot = [None; 69];
        let mut bap_slot = HashMap::new();
        for (i, p) in params.iter().enumerate() {
            match *p {
                Param::Fap(f) => {
                    if let Some(s) = fap_slot.get_mut(f as usize) {
                        *s = Some(i);
                    }
                }
                Param::Bap(b) => {
                    bap_slot.insert(b, i);
                }
            }
        }
        Composer {
            idle: Idle::new(seed, &lex, t),
            lex,
            params: params.to_vec(),
            fap_slot,
            bap_slot,
            watchdog_s,
            idle_on: true,
            expression: Layer::new(n),
            document: Layer::new(n),
            gaze: Layer::new(n),
            gaze_deg: (0.0, 0.0),
            stream: vec![0.0; n],
            stream_at: vec![f64::NEG_INFINITY; n],
            stream_w: vec![0.0; n],
            stream_from: vec![0.0; n],
            stream_since: vec![f64::NEG_INFINITY; n],
            stream_rising: vec![false; n],
            frame_credit_s: 0.0,
            last_t: t,
            out: vec![0.0; n],
            scratch: vec![0.0; n],
            other: vec![0.0; n],
            pending: Vec::new(),
            stop_due: false,
        }
    }

    /// Without the idle layer (tests that look at one layer alone).
    pub fn without_idle(mut self) -> Self {
        self.idle_on = false;
        self
    }

    fn fap(&self, n: u8) -> Option<usize> {
        self.fap_slot.get(n as usize).copied().flatten()
    }

    /// Take a command that came at `t`.
    pub fn apply(&mut self, cmd: Prepared, t: f64) {
        // A client's neutral also cancels a show's cues still to come (a
        // show's own neutral cue, applied by `step`, does not).
        if matches!(cmd, Prepared::Neutral) {
            self.pending.clear();
        }
        self.apply_now(cmd, t);
    }

    fn apply_now(&mut self, cmd: Prepared, t: f64) {
        match cmd {
            Prepared::Clip {
                slot,
                name,
                timeline,
                hold_at,
            } => {
                let sampler = Box::new(Sampler::new(&timeline, &self.params));
                let layer = match slot {
                    Slot::Expression => &mut self.expression,
                    Slot::Document => &mut self.document,
                };
                layer.set(t, Some(Source::Clip { sampler, hold_at }), name);
            }
            Prepared::Faps(v) => {
                for (n, x) in v {
                    if let Some(i) = self.fap(n) {
                        self.stream_frame(i, x, t);
                    }
                }
            }
            Prepared::Baps(v) => {
                for (n, x) in v {
                    if let Some(&i) = self.bap_slot.get(&n) {
                        self.stream_frame(i, x, t);
                    }
                }
            }
            Prepared::Gaze { yaw_deg, pitch_deg } => {
                self.gaze_deg = (yaw_deg, pitch_deg);
                let v = self.gaze_vector(yaw_deg, pitch_deg);
                self.gaze.set(
                    t,
                    Some(Source::Constant(v)),
                    format!("yaw {yaw_deg}°, pitch {pitch_deg}°"),
                );
            }
            Prepared::Neutral => {
                for l in [&mut self.expression, &mut self.document, &mut self.gaze] {
                    l.set(t, None, String::new());
                }
                // Streamed parameters ease back as after their watchdog.
                for i in 0..self.stream.len() {
                    self.stream_fall(i, t);
                    self.stream_at[i] = f64::NEG_INFINITY;
                }
            }
            Prepared::Jog(_) => {}
            Prepared::Stop => self.stop_due = true,
            Prepared::Scheduled(cues) => {
                self.pending
                    .extend(cues.into_iter().filter(|(at, _)| at.is_finite()));
                // Stable: cues of one time keep the order they were given.
                self.pending.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
        }
    }

    /// Whether a scheduled stop has come due since the last call.
    pub fn take_stop(&mut self) -> bool {
        std::mem::take(&mut self.stop_due)
    }

    /// Scheduled cues still waiting.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// A frame stands for the interval it samples: a stream taking over
    /// starts its ease-in this long before the frame came (the bus's tick
    /// period, for `serve`), so the tick after it already moves, however
    /// soon after the frame that tick falls. 0 (the default): from the
    /// frame's arrival.
    pub fn with_frame_credit(mut self, seconds: f64) -> Self {
        self.frame_credit_s = seconds.max(0.0);
        self
    }

    /// Streamed parameter `i`'s weight at `t`.
    fn stream_weight(&self, i: usize, t: f64) -> f64 {
        let s = &self.lex.transition;
        let since = (t - self.stream_since[i]).max(0.0);
        if self.stream_rising[i] {
            (self.stream_from[i] + since / s.stream_in_s).min(1.0)
        } else {
            (self.stream_from[i] - since / s.stream_out_s).max(0.0)
        }
    }

    /// A frame sets parameter `i` to `x` at `t`.
    fn stream_frame(&mut self, i: usize, x: f64, t: f64) {
        if !self.stream_rising[i] {
            self.stream_from[i] = self.stream_weight(i, t);
            self.stream_since[i] = t - self.frame_credit_s;
            self.stream_rising[i] = true;
        }
        self.stream[i] = x;
        self.stream_at[i] = t;
    }

    /// Parameter `i` starts easing back at `t`.
    fn stream_fall(&mut self, i: usize, t: f64) {
        if self.stream_rising[i] {
            self.stream_from[i] = self.stream_weight(i, t);
            self.stream_since[i] = t;
            self.stream_rising[i] = false;
        }
    }

    /// The parameters a gaze direction sets: the eyes within their range,
    /// the head for the rest.
    fn gaze_vector(&self, yaw_deg: f64, pitch_deg: f64) -> Vec<f64> {
        let mut v = vec![0.0; self.params.len()];
        let r = self.lex.gaze.eye_range_deg;
        let split = |g: f64| {
            let eye = g.clamp(-r, r);
            (eye, g - eye)
        };
        let (ey, hy) = split(yaw_deg);
        let (ep, hp) = split(pitch_deg);
        // Pitch positive up in the command, down in the FAPs.
        for (fap, deg) in [
            (FAP_YAW_L, ey),
            (FAP_YAW_R, ey),
            (FAP_PITCH_L, -ep),
            (FAP_PITCH_R, -ep),
            (FAP_HEAD_YAW, hy),
            (FAP_HEAD_PITCH, -hp),
        ] {
            if let Some(i) = self.fap(fap) {
                v[i] = deg * AU_PER_DEG;
            }
        }
        v
    }

    /// The sum at `t` (seconds on the run's clock, not before the last
    /// step), one value per rig parameter.
    pub fn step(&mut self, t: f64) -> &[f64] {
        let t = t.max(self.last_t);
        let due = self.pending.partition_point(|(at, _)| *at <= t);
        if due > 0 {
            let cues: Vec<(f64, Prepared)> = self.pending.drain(..due).collect();
            for (at, p) in cues {
                self.apply_now(p, at);
            }
        }
        self.last_t = t;
        let tr = self.lex.transition.command_s;
        self.out.fill(0.0);
        for l in [&mut self.expression, &mut self.document, &mut self.gaze] {
            l.step(t, tr, &mut self.scratch, &mut self.other);
            for (o, v) in self.out.iter_mut().zip(&l.value) {
                *o += v;
            }
        }
        if self.idle_on {
            let closed = self.idle.blink(t, &self.lex.blink);
            for k in 0..self.idle.blink_faps.len() {
                let (n, x) = self.idle.blink_faps[k];
                if let Some(i) = self.fap(n) {
                    self.out[i] += x * closed;
                }
            }
            let (sy, sp) = self.idle.saccade(t, &self.lex.saccade);
            let b = &self.lex.breathing;
            let breath =
                0.5 * b.head_pitch_deg * (std::f64::consts::TAU * b.rate_per_min / 60.0 * t).sin();
            for (fap, deg) in [
                (FAP_YAW_L, sy),
                (FAP_YAW_R, sy),
                (FAP_PITCH_L, -sp),
                (FAP_PITCH_R, -sp),
                (FAP_HEAD_PITCH, -breath),
            ] {
                if let Some(i) = self.fap(fap) {
                    self.out[i] += deg * AU_PER_DEG;
                }
            }
        }
        // Streamed frames override the sum where they are fresh; where the
        // stream fell silent past the watchdog they hand back.
        for i in 0..self.out.len() {
            // Stale since its watchdog ran out: falling from then.
            if self.stream_rising[i] && t - self.stream_at[i] > self.watchdog_s {
                self.stream_fall(i, self.stream_at[i] + self.watchdog_s);
            }
            let w = self.stream_weight(i, t);
            self.stream_w[i] = w;
            if w > 0.0 {
                let k = ease(w);
                self.out[i] += (self.stream[i] - self.out[i]) * k;
            }
        }
        &self.out
    }

    /// The layers at work at `t`, for the status.
    pub fn layers(&self, t: f64) -> Vec<LayerInfo> {
        let tr = self.lex.transition.command_s;
        let mut v = Vec::new();
        if self.idle_on {
            v.push(LayerInfo {
                layer: "idle",
                what: "blinks, saccades, breathing".into(),
            });
        }
        for (name, l) in [
            ("expression", &self.expression),
            ("document", &self.document),
            ("gaze", &self.gaze),
        ] {
            if l.active(t, tr) {
                v.push(LayerInfo {
                    layer: name,
                    what: if l.source.is_some() {
                        l.name.clone()
                    } else {
                        "easing out".into()
                    },
                });
            }
        }
        let streamed = self.stream_w.iter().filter(|w| **w > 0.0).count();
        if streamed > 0 {
            v.push(LayerInfo {
                layer: "stream",
                what: format!("{streamed} parameters"),
            });
        }
        v
    }

    /// Where the gaze layer was last asked to look, degrees.
    pub fn gaze(&self) -> (f64, f64) {
        self.gaze_deg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg4::frame::{FapFrame, FapSequence};

    const JAW: u8 = 3;

    fn params() -> Vec<Param> {
        vec![
            Param::Fap(JAW),
            Param::Fap(23),
            Param::Fap(19),
            Param::Fap(48),
        ]
    }

    #[test]
    fn the_lexicon_parses_and_is_plausible() {
        let l = lexicon();
        // 2.5-5 s uniform: 60 / 3.75 = 16 blinks a minute.
        let mean = (l.blink.interval_min_s + l.blink.interval_max_s) / 2.0;
        assert!((60.0 / mean - 16.0).abs() < 1e-9);
        assert_eq!(l.breathing.rate_per_min, 15.0);
    }

    #[test]
    fn a_streamed_frame_takes_over_then_eases_back_after_the_watchdog() {
        let mut c = Composer::new(&params(), 0.5, 0, 0.0).without_idle();
        c.apply(Prepared::Faps(vec![(JAW, 300.0)]), 0.0);
        // stream_in_s 0.066: fully over after it.
        for k in 1..=10 {
            c.step(0.01 * f64::from(k));
        }
        assert_eq!(c.step(0.1)[0], 300.0);
        // Still held at 0.5 s (the watchdog), easing from 0.5 on.
        assert_eq!(c.step(0.5)[0], 300.0);
        let mid = c.step(0.75)[0];
        assert!(mid > 0.0 && mid < 300.0, "{mid}");
        // stream_out_s 0.5 after the watchdog: back at 0 by 1.0 s.
        assert_eq!(c.step(1.01)[0], 0.0);
    }

    #[test]
    fn a_scheduled_cue_acts_at_its_time_and_a_neutral_cancels_the_rest() {
        let mut c = Composer::new(&params(), 10.0, 0, 0.0).without_idle();
        let gaze = |yaw: f64| Prepared::Gaze {
            yaw_deg: yaw,
            pitch_deg: 0.0,
        };
        // Handed over at 0 s for 1 s, with a show's own neutral at 2 s and
        // a second gaze at 3 s.
        c.apply(
            Prepared::Scheduled(vec![
                (3.0, gaze(-10.0)),
                (1.0, gaze(10.0)),
                (2.0, Prepared::Neutral),
            ]),
            0.0,
        );
        assert_eq!(c.pending(), 3);
        // Nothing moves before the cue (F23 is the left eye's yaw).
        assert_eq!(c.step(0.99)[1], 0.0);
        // The layer starts at the cue, not at the step that found it: its
        // transition (command_s) is as far along at 1.5 s whichever step
        // came first.
        let mut late = Composer::new(&params(), 10.0, 0, 0.0).without_idle();
        late.apply(Prepared::Scheduled(vec![(1.0, gaze(10.0))]), 0.0);
        let a = c.step(1.5)[1];
        assert_eq!(late.step(1.5)[1], a);
        assert!(a > 0.0);
        // The show's neutral at 2 s leaves the 3 s cue waiting.
        c.step(2.5);
        assert_eq!(c.pending(), 1);
        // A client's neutral drops it, and a stop still to come.
        c.apply(Prepared::Scheduled(vec![(5.0, Prepared::Stop)]), 2.55);
        c.apply(Prepared::Neutral, 2.6);
        assert_eq!(c.pending(), 0);
        let mut s = Composer::new(&params(), 10.0, 0, 0.0).without_idle();
        s.apply(Prepared::Scheduled(vec![(1.0, Prepared::Stop)]), 0.0);
        s.step(0.9);
        assert!(!s.take_stop());
        s.step(1.0);
        assert!(s.take_stop() && !s.take_stop());
        for k in 0..100 {
            c.step(2.6 + 0.05 * f64::from(k));
        }
        assert_eq!(c.step(8.0)[1], 0.0);
    }

    #[test]
    fn the_face_at_a_time_does_not_depend_on_when_the_composer_stepped() {
        // A frame at 4 ms, a 0.3 s clip at 20 ms: one composer steps every
        // millisecond, the other only at 10 ms ticks (and twice at 10 ms,
        // as after a command). Their faces agree at every tick.
        let mut seq = FapSequence::new("a", 100.0);
        for k in 0..30 {
            let mut f = FapFrame::new(k);
            f.set(23, 400);
            seq.frames.push(f);
        }
        let clip = Prepared::Clip {
            slot: Slot::Expression,
            name: "a".into(),
            timeline: Timeline::from_fap(seq),
            hold_at: None,
        };
        let make = || {
            let mut c = Composer::new(&params(), 0.5, 0, 0.0)
                .without_idle()
                .with_frame_credit(0.01);
            c.apply(Prepared::Scheduled(vec![(0.02, clip.clone())]), 0.0);
            c
        };
        let (mut fine, mut coarse) = (make(), make());
        let mut k = 0;
        for tick in 1..=120 {
            let t = f64::from(tick) * 0.01;
            while f64::from(k) * 0.001 < t {
                fine.step(f64::from(k) * 0.001);
                k += 1;
                if k == 4 {
                    fine.apply(Prepared::Faps(vec![(JAW, 300.0)]), 0.004);
                }
            }
            if tick == 1 {
                coarse.step(0.0);
                coarse.apply(Prepared::Faps(vec![(JAW, 300.0)]), 0.004);
                coarse.step(t);
            }
            let a = fine.step(t).to_vec();
            let b = coarse.step(t).to_vec();
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-9, "at {t}: {a:?} against {b:?}");
            }
            if tick == 1 {
                // The frame's first tick moves the jaw (one tick's credit):
                // 10 + 6 ms of a 66 ms ease-in.
                assert!(a[0] > 0.0, "{a:?}");
            }
        }
    }

    #[test]
    fn a_new_command_eases_from_where_the_layer_was() {
        let mut seq = FapSequence::new("a", 25.0);
        for k in 0..50 {
            let mut f = FapFrame::new(k);
            f.set(JAW.into(), 400);
            seq.frames.push(f);
        }
        let tl = Timeline::from_fap(seq);
        let mut c = Composer::new(&params(), 0.5, 0, 0.0).without_idle();
        let clip = |tl: &Timeline| Prepared::Clip {
            slot: Slot::Expression,
            name: "a".into(),
            timeline: tl.clone(),
            hold_at: Some(1.0),
        };
        c.apply(clip(&tl), 0.0);
        // Half way through the 0.5 s transition, smootherstep(0.5) = 0.5.
        assert!((c.step(0.25)[0] - 200.0).abs() < 1e-9);
        assert_eq!(c.step(0.6)[0], 400.0);
        // A neutral at 1.0 s eases from 400 down: no jump at the step after.
        c.apply(Prepared::Neutral, 1.0);
        let v = c.step(1.01)[0];
        assert!(v > 399.0 && v < 400.0, "{v}");
        assert_eq!(c.step(1.5)[0], 0.0);
    }

    #[test]
    fn streamed_baps_set_the_rigs_bap_parameters_and_others_are_ignored() {
        let p = vec![Param::Fap(JAW), Param::Bap(50)];
        let mut c = Composer::new(&p, 0.5, 0, 0.0).without_idle();
        // BAP 50 is read by the rig; BAP 49 and FAP 31 are not: no effect.
        c.apply(Prepared::Baps(vec![(50, 5000.0), (49, 7.0)]), 0.0);
        c.apply(Prepared::Faps(vec![(31, 120.0)]), 0.0);
        let v = c.step(0.2);
        assert_eq!(v, [0.0, 5000.0]);
        assert_eq!(c.layers(0.2)[0].what, "1 parameters");
    }

    #[test]
    fn gaze_past_the_eyes_range_turns_the_head() {
        let p = vec![
            Param::Fap(23),
            Param::Fap(49),
            Param::Fap(25),
            Param::Fap(48),
        ];
        let mut c = Composer::new(&p, 0.5, 0, 0.0).without_idle();
        c.apply(
            Prepared::Gaze {
                yaw_deg: 30.0,
                pitch_deg: 5.0,
            },
            0.0,
        );
        let v = c.step(1.0);
        // 20° in the eyes, 10° in the head; 5° up is -5° of FAP pitch.
        assert!((v[0] - 20.0 * 1745.329).abs() < 0.1, "{v:?}");
        assert!((v[1] - 10.0 * 1745.329).abs() < 0.1);
        assert!((v[2] + 5.0 * 1745.329).abs() < 0.1);
        assert_eq!(v[3], 0.0);
    }

    #[test]
    fn idle_blinks_at_the_resting_rate_and_breathes() {
        let mut c = Composer::new(&params(), 0.5, 7, 0.0);
        let (mut blinks, mut shut, mut pitch_max) = (0, false, 0.0f64);
        // Ten minutes at 100 Hz.
        for k in 0..60_000 {
            let v = c.step(f64::from(k) * 0.01);
            let now_shut = v[2] > 400.0;
            if now_shut && !shut {
                blinks += 1;
            }
            shut = now_shut;
            pitch_max = pitch_max.max(v[3].abs());
        }
        // 600 s / 3.75 s mean interval (+ 0.28 s each) ≈ 150; allow the draw.
        assert!((130..=175).contains(&blinks), "{blinks}");
        // 0.2° amplitude = 349 AU.
        assert!((pitch_max - 0.2 * 1745.329).abs() < 1.0, "{pitch_max}");
    }
}
