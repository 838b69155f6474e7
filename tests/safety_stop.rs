//! Safety at the edges of a run, on the simulated clock: no snap at start,
//! ease to neutral at the end of input, on a stop request and when a live
//! source stalls; torque off (or hold) after; a second request cuts torque.

use std::sync::Arc;

use animatron::bus::memory::MemoryBus;
use animatron::control::clock::{Clock, MS, SimClock};
use animatron::control::{
    BusLoop, Input, LiveInput, RunControl, RunOptions, Sampler, Step, Timeline,
};
use animatron::mpeg4::frame::{FapFrame, FapSequence};
use animatron::rig::Rig;

const RIG: &str = r#"name = "t"
[face]
es0 = 63.0
irisd0 = 11.7
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0

[safety]
watchdog_ms = 200
stop_timeout_s = 2.0
after_stop = "AFTER"

[[bus]]
name = "head"
kind = "dynamixel"
port = "/dev/null"

[[channel]]
name = "jaw"
bus = "head"
id = 1
unit = "native"
source = { fap = "open_jaw", gain = 1.0 }
min = 1000.0
max = 3000.0
neutral = 2000.0
max_velocity = 1000.0
max_acceleration = 10000.0
"#;

fn rig(after: &str) -> Rig {
    Rig::parse(&RIG.replace("AFTER", after), "t.toml").unwrap()
}

/// A timeline holding open_jaw at `value` for `secs`.
fn hold(value: i32, secs: f64) -> Arc<Sampler> {
    let mut seq = FapSequence::new("h", 25.0);
    for k in 0..(secs * 25.0) as u32 {
        let mut f = FapFrame::new(k);
        f.set(3, value);
        seq.frames.push(f);
    }
    let r = rig("torque-off");
    Arc::new(Sampler::new(&Timeline::from_fap(seq), &r.params))
}

fn looper(
    rig: &Rig,
    input: Input,
    start: f64,
    control: Arc<RunControl>,
) -> BusLoop<MemoryBus, SimClock> {
    let mut lp = BusLoop::new(
        rig,
        0,
        MemoryBus::new(vec![start]),
        SimClock::new(),
        input,
        control,
        &RunOptions::default(),
    );
    lp.start().unwrap();
    lp
}

fn run_to_end(lp: &mut BusLoop<MemoryBus, SimClock>) -> Vec<f64> {
    let mut out = Vec::new();
    loop {
        let s = lp.tick();
        out.push(lp.targets()[0]);
        if s == Step::Done {
            return out;
        }
        assert!(out.len() < 100_000);
    }
}

#[test]
fn the_first_command_starts_from_the_present_position() {
    let r = rig("torque-off");
    // The input asks for 2900 at once; the servo is at 1200.
    let mut lp = looper(
        &r,
        Input::Timeline(hold(900, 3.0)),
        1200.0,
        RunControl::new(),
    );
    lp.tick();
    // One tick of acceleration from rest: a·dt² = 10000 × 0.01² = 1.
    assert!(
        (lp.targets()[0] - 1201.0).abs() < 1e-9,
        "{}",
        lp.targets()[0]
    );
}

#[test]
fn end_of_input_eases_to_neutral_then_torque_off() {
    let r = rig("torque-off");
    let mut lp = looper(
        &r,
        Input::Timeline(hold(900, 3.0)),
        2000.0,
        RunControl::new(),
    );
    let out = run_to_end(&mut lp);
    // It reached the input's 2900 during the run ...
    assert!(out.iter().any(|&p| (p - 2900.0).abs() < 1e-6));
    // ... and ended at neutral, smoothly, within the 2 s stop timeout:
    // 900 at 1000/s with 0.1 s ramps takes 1.0 s.
    assert!((out.last().unwrap() - 2000.0).abs() <= 0.5);
    let stop_ticks = out.len() - 300;
    assert!((95..=120).contains(&stop_ticks), "{stop_ticks}");
    assert_eq!(lp.backend().torque, Some(false));
    let (bus, _) = lp.finish(&r);
    assert_eq!(bus.ended, "end of input");
    assert!(bus.stop_s.unwrap() <= 2.0);
}

#[test]
fn hold_after_stop_keeps_torque() {
    let r = rig("hold");
    let mut lp = looper(
        &r,
        Input::Timeline(hold(900, 1.0)),
        2000.0,
        RunControl::new(),
    );
    run_to_end(&mut lp);
    assert_eq!(lp.backend().torque, Some(true));
}

#[test]
fn a_stop_request_eases_to_neutral_within_the_timeout() {
    let r = rig("torque-off");
    let control = RunControl::new();
    let mut lp = looper(
        &r,
        Input::Timeline(hold(900, 60.0)),
        2000.0,
        control.clone(),
    );
    for _ in 0..150 {
        lp.tick();
    }
    control.stop();
    let out = run_to_end(&mut lp);
    assert!(out.len() <= 201, "stop took {} ticks", out.len());
    assert!((out.last().unwrap() - 2000.0).abs() <= 0.5);
    let (bus, _) = lp.finish(&r);
    assert_eq!(bus.ended, "stopped by request");
}

#[test]
fn a_second_request_cuts_torque_at_once() {
    let r = rig("hold");
    let control = RunControl::new();
    let mut lp = looper(
        &r,
        Input::Timeline(hold(900, 60.0)),
        2000.0,
        control.clone(),
    );
    for _ in 0..100 {
        lp.tick();
    }
    control.stop();
    lp.tick();
    control.abort();
    assert_eq!(lp.tick(), Step::Done);
    assert_eq!(lp.backend().torque, Some(false));
}

#[test]
fn a_stalled_live_source_eases_to_neutral() {
    let r = rig("torque-off");
    let live = LiveInput::new(r.params.len());
    let clock = SimClock::new();
    let mut lp = BusLoop::new(
        &r,
        0,
        MemoryBus::new(vec![2000.0]),
        clock.clone(),
        Input::Live(live.clone()),
        RunControl::new(),
        &RunOptions::default(),
    );
    lp.start().unwrap();
    // The source sends open_jaw 600 every tick for 1 s ...
    for _ in 0..100 {
        live.update(&[600.0], clock.now());
        lp.tick();
    }
    assert!(
        (lp.targets()[0] - 2600.0).abs() < 1e-6,
        "{}",
        lp.targets()[0]
    );
    // ... then falls silent. Within the 200 ms watchdog nothing changes.
    for _ in 0..19 {
        lp.tick();
    }
    assert!((lp.targets()[0] - 2600.0).abs() < 1e-6);
    // After it, the channel eases back to neutral.
    for _ in 0..150 {
        lp.tick();
    }
    assert!(
        (lp.targets()[0] - 2000.0).abs() < 0.5,
        "{}",
        lp.targets()[0]
    );
    // And follows again when the source comes back.
    for _ in 0..150 {
        live.update(&[-500.0], clock.now());
        lp.tick();
    }
    assert!((lp.targets()[0] - 1500.0).abs() < 1e-6);
    let _ = MS;
}

#[test]
fn a_device_without_feedback_ramps_from_its_home() {
    let text = RIG
        .replace("AFTER", "hold")
        .replace("neutral = 2000.0", "neutral = 2000.0\nhome = 1500.0");
    let r = Rig::parse(&text, "t.toml").unwrap();
    let mut bus = MemoryBus::new(vec![]);
    bus.feedback = false;
    let mut lp = BusLoop::new(
        &r,
        0,
        bus,
        SimClock::new(),
        Input::Timeline(hold(0, 2.0)),
        RunControl::new(),
        &RunOptions::default(),
    );
    lp.start().unwrap();
    lp.tick();
    // The input says neutral (2000); the limiter starts at home (1500).
    assert!(
        (lp.targets()[0] - 1501.0).abs() < 1e-9,
        "{}",
        lp.targets()[0]
    );
}

struct Dead;

impl animatron::bus::Bus for Dead {
    fn start(
        &mut self,
        _: &[animatron::bus::BusChannel],
        _: &mut [f64],
    ) -> Result<(), animatron::bus::BusError> {
        Err(animatron::bus::BusError::Timeout { id: 13 })
    }
    fn write(&mut self, _: &[f64]) -> Result<(), animatron::bus::BusError> {
        Ok(())
    }
    fn read(&mut self, _: &mut [f64]) -> Result<bool, animatron::bus::BusError> {
        Ok(false)
    }
    fn torque(&mut self, _: bool) -> Result<(), animatron::bus::BusError> {
        Ok(())
    }
}

#[test]
fn a_bus_that_cannot_start_fails_the_run_and_names_itself() {
    let rig = Rig::load("config/rigs/reference-head.toml".as_ref()).unwrap();
    let sampler = Arc::new(Sampler::new(&Timeline::default(), &rig.params));
    let backends: Vec<Box<dyn animatron::bus::Bus>> =
        vec![Box::new(Dead), Box::new(MemoryBus::new(vec![2048.0; 3]))];
    let err = animatron::control::run(
        &rig,
        Input::Timeline(sampler),
        backends,
        vec![SimClock::new(), SimClock::new()],
        RunControl::new(),
        &RunOptions::default(),
        |_| {},
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "bus `face`: could not start: device 13 did not answer in time"
    );
}
