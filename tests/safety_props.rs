//! Safety properties that must hold for any input: every command stays within
//! its channel's limits, and consecutive commands respect the velocity and
//! acceleration limits, whatever the input does (extreme values, jumps, NaN,
//! gaps, masks coming and going).

use std::sync::Arc;

use animatron::bus::memory::MemoryBus;
use animatron::control::clock::SimClock;
use animatron::control::{
    BusLoop, Input, Limiter, Limits, RunControl, RunOptions, Sampler, Step, Timeline,
};
use animatron::mpeg4::frame::{FapFrame, FapSequence};
use animatron::rig::Rig;
use proptest::prelude::*;

const EPS: f64 = 1e-6;

fn check_stream(limits: Limits, start: f64, dt: f64, targets: &[f64]) -> Result<(), TestCaseError> {
    let mut lim = Limiter::new(limits, start);
    let mut pos = lim.position;
    let mut vel = 0.0;
    prop_assert!(pos >= limits.min && pos <= limits.max);
    for &t in targets {
        let (cmd, _) = lim.step(t, dt);
        prop_assert!(
            cmd >= limits.min - EPS && cmd <= limits.max + EPS,
            "{cmd} outside {limits:?}"
        );
        let v = (cmd - pos) / dt;
        let scale = limits.max_velocity.max(1.0);
        prop_assert!(
            v.abs() <= limits.max_velocity * (1.0 + 1e-9) + EPS * scale,
            "v {v} > {}",
            limits.max_velocity
        );
        let a = (v - vel) / dt;
        prop_assert!(
            a.abs() <= limits.max_acceleration * (1.0 + 1e-6) + 1e-3,
            "a {a} > {}",
            limits.max_acceleration
        );
        pos = cmd;
        vel = v;
    }
    Ok(())
}

fn target() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10_000.0..10_000.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
    ]
}

/// Runs of one value (holds) separated by jumps.
fn stream() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec((target(), 1usize..60), 1..30).prop_map(|runs| {
        runs.into_iter()
            .flat_map(|(v, n)| std::iter::repeat_n(v, n))
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn limiter_holds_limits_for_any_stream(
        min in -3000.0..3000.0f64,
        span in 0.0..6000.0f64,
        vmax in 0.1..50_000.0f64,
        amax in 0.1..500_000.0f64,
        deadband in prop_oneof![Just(0.0), 0.0..20.0f64],
        start in prop_oneof![-20_000.0..20_000.0f64, Just(f64::NAN)],
        dt in prop_oneof![Just(0.01), Just(0.005), 0.001..0.05f64],
        targets in stream(),
    ) {
        let limits = Limits { min, max: min + span, max_velocity: vmax, max_acceleration: amax, deadband };
        check_stream(limits, start, dt, &targets)?;
    }
}

/// A FAP stream with jumps, extreme values and frames that leave parameters
/// out, through the whole loop on the reference rig.
fn fap_stream() -> impl Strategy<Value = Vec<Vec<(usize, i32)>>> {
    let value = prop_oneof![
        3 => -2000i32..2000,
        1 => Just(i32::MAX),
        1 => Just(i32::MIN),
        1 => -300_000i32..300_000,
    ];
    let fap = prop_oneof![
        Just(3usize),
        Just(19),
        Just(25),
        Just(31),
        Just(49),
        Just(59),
        Just(12),
        Just(41)
    ];
    prop::collection::vec(prop::collection::vec((fap, value), 0..6), 1..80)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn loop_commands_respect_every_channel(frames in fap_stream(), gap in 1u32..4) {
        let rig = Rig::load("config/rigs/reference-head.toml".as_ref()).unwrap();
        let mut seq = FapSequence::new("p", 25.0);
        for (k, sets) in frames.iter().enumerate() {
            // Frame numbers with gaps between them.
            let mut f = FapFrame::new(k as u32 * gap);
            for &(n, v) in sets {
                f.set(n, v);
            }
            seq.frames.push(f);
        }
        let sampler = Arc::new(Sampler::new(&Timeline::from_fap(seq), &rig.params));
        for bus in 0..rig.buses.len() {
            let chans: Vec<_> = rig.bus_channels(bus).cloned().collect();
            // Devices found anywhere, even outside their limits.
            let initial: Vec<f64> = chans.iter().enumerate().map(|(i, c)| if i % 3 == 0 { c.max + 300.0 } else { c.min + 1.0 }).collect();
            let mut lp = BusLoop::new(&rig, bus, MemoryBus::new(initial), SimClock::new(), Input::Timeline(sampler.clone()), RunControl::new(), &RunOptions { series: false, ..RunOptions::default() });
            lp.start().unwrap();
            let dt = 1.0 / rig.buses[bus].rate_hz;
            let mut prev: Vec<f64> = lp.limiters().map(|l| l.position).collect();
            let mut vel = vec![0.0; chans.len()];
            let mut ticks = 0;
            while lp.tick() == Step::Continue || ticks == 0 {
                ticks += 1;
                for (i, c) in chans.iter().enumerate() {
                    let cmd = lp.targets()[i];
                    prop_assert!(cmd >= c.min - EPS && cmd <= c.max + EPS, "{}: {cmd}", c.name);
                    let v = (cmd - prev[i]) / dt;
                    prop_assert!(v.abs() <= c.max_velocity * (1.0 + 1e-9) + EPS, "{}: v {v}", c.name);
                    let a = (v - vel[i]) / dt;
                    prop_assert!(a.abs() <= c.max_acceleration * (1.0 + 1e-6) + 1e-3, "{}: a {a}", c.name);
                    prev[i] = cmd;
                    vel[i] = v;
                }
                prop_assert!(ticks < 100_000);
            }
        }
    }
}
