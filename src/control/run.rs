//! The loop itself: one [`BusLoop`] per bus, each on its own thread, owning
//! its backend. Each tick wakes at an absolute deadline, samples the input at
//! the tick's time, maps through the rig, applies safety, writes the targets
//! and reads positions back. The tick allocates nothing (tests/safety_alloc.rs
//! proves it with a counting allocator); everything it needs is sized before
//! the first tick.

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::clock::{Clock, Nanos, SEC};
use super::metrics::{ChannelCounters, Histogram};
use super::report::{BusReport, ChannelReport, RunReport, Series};
use super::safety::{Limiter, Limits};
use super::timeline::Sampler;
use crate::bus::{Bus, BusChannel, BusError};
use crate::rig::{AfterStop, Map, Rig, Unmasked};

/// Shared between the thread that watches signals and the bus threads.
#[derive(Debug, Default)]
pub struct RunControl {
    state: AtomicU8,
}

const RUNNING: u8 = 0;
const STOPPING: u8 = 1;
const ABORT: u8 = 2;

impl RunControl {
    pub fn new() -> Arc<Self> {
        Arc::new(RunControl::default())
    }
    /// Ease to neutral, then end (the first Ctrl-C, SIGTERM).
    pub fn stop(&self) {
        let _ = self
            .state
            .compare_exchange(RUNNING, STOPPING, Ordering::SeqCst, Ordering::SeqCst);
    }
    /// Cut torque now (the second Ctrl-C).
    pub fn abort(&self) {
        self.state.store(ABORT, Ordering::SeqCst);
    }
    fn get(&self) -> u8 {
        self.state.load(Ordering::SeqCst)
    }
}

/// The latest values of a live source (one per rig parameter) and when they
/// came. The tick only ever `try_lock`s it, so a writer can never stall it.
#[derive(Debug)]
pub struct LiveInput {
    slot: Mutex<(Vec<f64>, Option<Nanos>)>,
}

impl LiveInput {
    pub fn new(params: usize) -> Arc<Self> {
        Arc::new(LiveInput {
            slot: Mutex::new((vec![0.0; params], None)),
        })
    }

    /// New values at time `now` on the run's clock.
    pub fn update(&self, values: &[f64], now: Nanos) {
        if let Ok(mut s) = self.slot.lock() {
            let n = s.0.len().min(values.len());
            s.0[..n].copy_from_slice(&values[..n]);
            s.1 = Some(now);
        }
    }
}

/// Where targets come from.
#[derive(Clone, Debug)]
pub enum Input {
    /// A file or synthesised animation, sampled at tick time.
    Timeline(Arc<Sampler>),
    /// A live source; the rig's watchdog eases to neutral when it stalls.
    Live(Arc<LiveInput>),
}

/// What the loop is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Running,
    /// Easing to neutral since this tick time (seconds).
    Stopping(f64),
    Done,
}

/// Options of one run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Stop after this many seconds of input (default: the input's length;
    /// a live input runs until stopped).
    pub duration: Option<f64>,
    /// Ask for SCHED_FIFO on each bus thread.
    pub realtime: bool,
    /// Keep per-tick series for the report.
    pub series: bool,
    /// Name of the input for the report.
    pub input_name: String,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            duration: None,
            realtime: false,
            series: true,
            input_name: String::from("input"),
        }
    }
}

/// Outcome of one tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Continue,
    Done,
}

struct ChannelRt {
    map: Map,
    neutral: f64,
    unmasked: Unmasked,
    limiter: Limiter,
    counters: ChannelCounters,
    series: Series,
}

/// How much of a run the report's per-tick series keep, seconds.
pub const SERIES_SECONDS: f64 = 300.0;

/// Consecutive failed ticks after which the bus is given up (a second of
/// silence at 100 Hz): transient errors are retried by the next tick.
pub const MAX_CONSECUTIVE_ERRORS: u32 = 100;

/// One bus's loop: its backend, its channels' maps and limiters, and its
/// metrics. Drive it with [`BusLoop::start`] and then [`BusLoop::tick`]
/// until it returns [`Step::Done`], or let [`run`] do so on a thread.
pub struct BusLoop<B: Bus, C: Clock> {
    name: String,
    kind: String,
    rate_hz: f64,
    period: Nanos,
    dt: f64,
    backend: B,
    clock: C,
    input: Input,
    control: Arc<RunControl>,
    watchdog: Nanos,
    stop_timeout: f64,
    after_stop: AfterStop,
    channels: Vec<ChannelRt>,
    rig_channels: Vec<usize>,
    descs: Vec<BusChannel>,
    held: Vec<f64>,
    masked: Vec<f64>,
    targets: Vec<f64>,
    present: Vec<f64>,
    last_cmd: Vec<f64>,
    end_time: f64,
    start: Nanos,
    tick: u64,
    ticks: u64,
    phase: Phase,
    lateness: Histogram,
    write_time: Histogram,
    read_time: Histogram,
    overruns: u64,
    missed: u64,
    write_errors: u64,
    read_errors: u64,
    consecutive_errors: u32,
    first_error: Option<BusError>,
    series_cap: usize,
    ended: &'static str,
    stop_s: Option<f64>,
    scheduling: String,
    units: Vec<(f64, f64)>,
}

impl<B: Bus, C: Clock> BusLoop<B, C> {
    /// A loop for bus `bus` of `rig`.
    pub fn new(
        rig: &Rig,
        bus: usize,
        backend: B,
        clock: C,
        input: Input,
        control: Arc<RunControl>,
        options: &RunOptions,
    ) -> Self {
        let b = &rig.buses[bus];
        let n = b.channels.len();
        let params = rig.params.len();
        let input_len = match &input {
            Input::Timeline(s) => s.duration(),
            Input::Live(_) => f64::INFINITY,
        };
        let end_time = options.duration.map_or(input_len, |d| d.min(input_len));
        let stop_timeout = rig.safety.stop_timeout.as_secs_f64();
        // The series cover the first SERIES_SECONDS of a run: enough for
        // any plot a person reads, and it keeps a long show's memory flat.
        let series_cap = if options.series && end_time.is_finite() {
            (((end_time + stop_timeout).min(SERIES_SECONDS)) * b.rate_hz).ceil() as usize + 8
        } else {
            0
        };
        let period = (SEC as f64 / b.rate_hz).round() as Nanos;
        let dt = period as f64 / SEC as f64;
        let mut channels = Vec::with_capacity(n);
        let mut descs = Vec::with_capacity(n);
        let mut units = Vec::with_capacity(n);
        for &i in &b.channels {
            let c = &rig.channels[i];
            let limits = Limits {
                min: c.min,
                max: c.max,
                max_velocity: c.max_velocity,
                max_acceleration: c.max_acceleration,
                deadband: c.deadband,
            };
            channels.push(ChannelRt {
                map: c.map.clone(),
                neutral: c.neutral,
                unmasked: c.unmasked,
                limiter: Limiter::new(limits, c.home),
                counters: ChannelCounters::default(),
                series: Series {
                    t0: 0.0,
                    dt,
                    commanded: Vec::with_capacity(series_cap),
                    achieved: Vec::with_capacity(series_cap),
                    velocity: Vec::with_capacity(series_cap),
                },
            });
            descs.push(BusChannel {
                id: c.id,
                min: c.min,
                max: c.max,
                max_velocity: c.max_velocity,
                max_acceleration: c.max_acceleration,
                home: c.home,
            });
            units.push((c.to_native.scale, c.to_native.offset));
        }
        BusLoop {
            name: b.name.clone(),
            kind: b.kind.to_string(),
            rate_hz: b.rate_hz,
            period,
            dt,
            backend,
            clock,
            input,
            control,
            watchdog: rig.safety.watchdog.as_nanos() as Nanos,
            stop_timeout,
            after_stop: rig.safety.after_stop,
            channels,
            rig_channels: b.channels.clone(),
            descs,
            held: vec![0.0; params],
            masked: vec![0.0; params],
            targets: vec![0.0; n],
            present: vec![f64::NAN; n],
            last_cmd: vec![f64::NAN; n],
            end_time,
            start: 0,
            tick: 0,
            ticks: 0,
            phase: Phase::Running,
            lateness: Histogram::new(),
            write_time: Histogram::new(),
            read_time: Histogram::new(),
            overruns: 0,
            missed: 0,
            write_errors: 0,
            read_errors: 0,
            consecutive_errors: 0,
            first_error: None,
            series_cap,
            ended: "running",
            stop_s: None,
            scheduling: String::from("normal priority"),
            units,
        }
    }

    /// Record what the thread's scheduling turned out to be.
    pub fn set_scheduling(&mut self, s: String) {
        self.scheduling = s;
    }

    /// Prepare the devices and pin each limiter to where its device is (or
    /// to its home, for a device without feedback): the first commands ramp
    /// from there, so nothing snaps.
    pub fn start(&mut self) -> Result<(), BusError> {
        self.backend.start(&self.descs, &mut self.present)?;
        for (ch, &p) in self.channels.iter_mut().zip(&self.present) {
            let at = if p.is_finite() {
                p
            } else {
                ch.limiter.position
            };
            ch.limiter = Limiter::new(ch.limiter.limits, at);
        }
        for (c, ch) in self.last_cmd.iter_mut().zip(&self.channels) {
            *c = ch.limiter.position;
        }
        self.start = self.clock.now();
        self.tick = 0;
        Ok(())
    }

    /// The backend (tests look at the emulator through it).
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The last commands, native units.
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// The commands' velocity limits and positions, for property tests.
    pub fn limiters(&self) -> impl Iterator<Item = &Limiter> + '_ {
        self.channels.iter().map(|c| &c.limiter)
    }

    fn note_error(&mut self, e: BusError) {
        self.consecutive_errors += 1;
        if self.first_error.is_none() {
            self.first_error = Some(e);
        }
    }

    /// One tick: wait for its deadline, then sample, map, limit, write, read.
    pub fn tick(&mut self) -> Step {
        if self.phase == Phase::Done {
            return Step::Done;
        }
        let deadline = self.start + self.tick * self.period;
        self.clock.sleep_until(deadline);
        let woke = self.clock.now();
        self.lateness.record(woke.saturating_sub(deadline));
        let t = (self.tick * self.period) as f64 / SEC as f64;

        match self.control.get() {
            ABORT => {
                let _ = self.backend.torque(false);
                self.phase = Phase::Done;
                self.ended = "aborted: torque cut";
                return Step::Done;
            }
            STOPPING if self.phase == Phase::Running => {
                self.phase = Phase::Stopping(t);
                self.ended = "stopped by request";
            }
            _ => {}
        }
        if self.phase == Phase::Running && t >= self.end_time {
            self.phase = Phase::Stopping(t);
            self.ended = "end of input";
        }

        let stalled = match &self.input {
            Input::Timeline(s) => {
                s.sample(t, &mut self.held, &mut self.masked);
                false
            }
            Input::Live(l) => match l.slot.try_lock() {
                Ok(slot) => {
                    let n = self.held.len().min(slot.0.len());
                    self.held[..n].copy_from_slice(&slot.0[..n]);
                    self.masked[..n].copy_from_slice(&slot.0[..n]);
                    slot.1
                        .is_none_or(|at| woke.saturating_sub(at) > self.watchdog)
                }
                // The writer holds it this instant: keep last tick's values.
                Err(_) => false,
            },
        };
        let easing = stalled || matches!(self.phase, Phase::Stopping(_));
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let target = if easing {
                ch.neutral
            } else {
                match ch.unmasked {
                    Unmasked::Hold => ch.map.eval(&self.held),
                    Unmasked::Neutral => ch.map.eval(&self.masked),
                }
            };
            let (cmd, hits) = ch.limiter.step(target, self.dt);
            ch.counters.limit_hits += u64::from(hits.position);
            ch.counters.velocity_limited += u64::from(hits.velocity);
            ch.counters.acceleration_limited += u64::from(hits.acceleration);
            self.targets[i] = cmd;
        }

        let w0 = self.clock.now();
        let wrote = self.backend.write(&self.targets);
        let w1 = self.clock.now();
        self.write_time.record(w1 - w0);
        let read = self.backend.read(&mut self.present);
        let r1 = self.clock.now();
        let mut ok = true;
        if let Err(e) = wrote {
            self.write_errors += 1;
            self.note_error(e);
            ok = false;
        }
        match read {
            Ok(true) => self.read_time.record(r1 - w1),
            Ok(false) => self.present.fill(f64::NAN),
            Err(e) => {
                self.read_time.record(r1 - w1);
                self.read_errors += 1;
                self.note_error(e);
                ok = false;
            }
        }
        if ok {
            self.consecutive_errors = 0;
        }

        for (i, ch) in self.channels.iter_mut().enumerate() {
            let p = self.present[i];
            if p.is_finite() {
                let e = (p - self.last_cmd[i]).abs();
                ch.counters.tracking_sum_sq += e * e;
                ch.counters.tracking_max = ch.counters.tracking_max.max(e);
                ch.counters.tracking_samples += 1;
            }
            if ch.series.commanded.len() < self.series_cap {
                let (scale, offset) = self.units[i];
                let unit = |n: f64| ((n - offset) / scale) as f32;
                ch.series.commanded.push(unit(self.targets[i]));
                ch.series.achieved.push(unit(p));
                ch.series
                    .velocity
                    .push((ch.limiter.velocity / scale.abs()) as f32);
            }
            self.last_cmd[i] = self.targets[i];
        }
        self.ticks += 1;

        if let Phase::Stopping(since) = self.phase {
            let settled = self.channels.iter().all(|c| {
                let tol = c.limiter.limits.deadband.max(0.5);
                c.limiter.settled(c.neutral, tol, self.dt)
            });
            let timed_out = t - since >= self.stop_timeout;
            if settled || timed_out {
                if timed_out && !settled {
                    self.ended = "stop timed out before neutral";
                }
                self.stop_s = Some(t - since);
                if self.after_stop == AfterStop::TorqueOff {
                    // Once more if the first try fails: this is the last
                    // thing the run says to the servos.
                    if let Err(e) = self
                        .backend
                        .torque(false)
                        .or_else(|_| self.backend.torque(false))
                    {
                        self.ended = "stopped, but torque off failed";
                        self.note_error(e);
                    }
                }
                self.phase = Phase::Done;
                return Step::Done;
            }
        }
        if self.consecutive_errors >= MAX_CONSECUTIVE_ERRORS {
            let _ = self.backend.torque(false);
            self.ended = "gave up: the bus stopped answering";
            self.phase = Phase::Done;
            return Step::Done;
        }

        // The next deadline; after an overrun, skip the ones already past
        // rather than firing a burst of late ticks.
        let done = self.clock.now();
        let next = deadline + self.period;
        if done > next {
            self.overruns += 1;
            let behind = (done - self.start) / self.period + 1;
            self.missed += behind - (self.tick + 1);
            self.tick = behind;
        } else {
            self.tick += 1;
        }
        Step::Continue
    }

    /// The bus's part of the report, and the channels' (with their rig
    /// indices).
    pub fn finish(mut self, rig: &Rig) -> (BusReport, Vec<(usize, ChannelReport)>) {
        let faults = self.backend.faults();
        let bus = BusReport {
            name: self.name.clone(),
            kind: self.kind,
            rate_hz: self.rate_hz,
            ticks: self.ticks,
            overruns: self.overruns,
            missed_ticks: self.missed,
            lateness: self.lateness.stats(),
            lateness_histogram: self.lateness.nonzero(),
            write: self.write_time.stats(),
            read: self.read_time.stats(),
            write_errors: self.write_errors,
            read_errors: self.read_errors,
            first_error: self.first_error.map(|e| e.to_string()),
            faults,
            scheduling: self.scheduling,
            ended: self.ended.to_string(),
            stop_s: self.stop_s,
        };
        let channels = self
            .channels
            .into_iter()
            .zip(self.rig_channels)
            .map(|(ch, i)| {
                let c = &rig.channels[i];
                let s = c.to_native.scale.abs();
                let k = &ch.counters;
                let rms = if k.tracking_samples > 0 {
                    (k.tracking_sum_sq / k.tracking_samples as f64).sqrt() / s
                } else {
                    f64::NAN
                };
                (
                    i,
                    ChannelReport {
                        name: c.name.clone(),
                        bus: self.name.clone(),
                        unit: c.unit.as_str().to_string(),
                        min: c.to_unit(c.min).min(c.to_unit(c.max)),
                        max: c.to_unit(c.min).max(c.to_unit(c.max)),
                        neutral: c.to_unit(c.neutral),
                        max_velocity: c.max_velocity / s,
                        max_acceleration: c.max_acceleration / s,
                        limit_hits: k.limit_hits,
                        velocity_limited: k.velocity_limited,
                        acceleration_limited: k.acceleration_limited,
                        tracking_rms: rms,
                        tracking_max: if k.tracking_samples > 0 {
                            k.tracking_max / s
                        } else {
                            f64::NAN
                        },
                        series: ch.series,
                    },
                )
            })
            .collect();
        (bus, channels)
    }
}

/// A failed run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("bus `{bus}`: could not start: {source}")]
    Start { bus: String, source: BusError },
    #[error("bus `{0}`: its thread panicked")]
    Panicked(String),
}

/// Run every bus of `rig` on its own thread until the input ends (or
/// `control` stops it), and gather the report. `backends[i]` and
/// `clocks[i]` belong to bus `i`; `watch` runs on the calling thread every
/// 10 ms of wall time while the buses run (the CLI forwards signals there).
pub fn run<B, C>(
    rig: &Rig,
    input: Input,
    backends: Vec<B>,
    clocks: Vec<C>,
    control: Arc<RunControl>,
    options: &RunOptions,
    mut watch: impl FnMut(&RunControl),
) -> Result<RunReport, RunError>
where
    B: Bus + 'static,
    C: Clock,
{
    let clock_kind = if std::any::type_name::<C>().contains("SimClock") {
        "simulated"
    } else {
        "real"
    };
    let mut handles = Vec::new();
    // A bus that cannot start stops the others (they ease to neutral).
    let failed = Arc::new(std::sync::atomic::AtomicBool::new(false));
    for (i, (backend, clock)) in backends.into_iter().zip(clocks).enumerate() {
        let failed = failed.clone();
        let mut lp = BusLoop::new(
            rig,
            i,
            backend,
            clock,
            input.clone(),
            control.clone(),
            options,
        );
        let name = rig.buses[i].name.clone();
        let rig = rig.clone();
        let realtime = options.realtime;
        let h = std::thread::Builder::new()
            .name(format!("bus-{name}"))
            .spawn(move || -> Result<_, RunError> {
                if realtime {
                    let s = match super::rt::make_realtime() {
                        Ok(s) => s.to_string(),
                        Err(w) => w,
                    };
                    lp.set_scheduling(s);
                }
                lp.start().map_err(|source| {
                    failed.store(true, Ordering::SeqCst);
                    RunError::Start {
                        bus: rig.buses[i].name.clone(),
                        source,
                    }
                })?;
                while lp.tick() == Step::Continue {}
                Ok(lp.finish(&rig))
            })
            .map_err(|_| RunError::Panicked(name.clone()))?;
        handles.push((name, h));
    }
    while handles.iter().any(|(_, h)| !h.is_finished()) {
        watch(&control);
        if failed.load(Ordering::SeqCst) {
            control.stop();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut buses = Vec::new();
    let mut channels: Vec<(usize, ChannelReport)> = Vec::new();
    let mut failure = None;
    for (name, h) in handles {
        match h.join() {
            Ok(Ok((b, c))) => {
                buses.push(b);
                channels.extend(c);
            }
            Ok(Err(e)) => {
                // One bus failing to start stops the others gently.
                control.stop();
                failure.get_or_insert(e);
            }
            Err(_) => {
                control.abort();
                failure.get_or_insert(RunError::Panicked(name));
            }
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    channels.sort_by_key(|c| c.0);
    let played = buses
        .iter()
        .zip(&rig.buses)
        .map(|(b, cfg)| {
            let stop = b.stop_s.unwrap_or(0.0);
            (b.ticks as f64 / cfg.rate_hz - stop).max(0.0)
        })
        .fold(0.0, f64::max);
    Ok(RunReport {
        rig: rig.name.clone(),
        input: options.input_name.clone(),
        clock: clock_kind.to_string(),
        played_s: played,
        buses,
        channels: channels.into_iter().map(|c| c.1).collect(),
    })
}
