//! `animatron bench loop`: what one tick costs, and how late the real-time
//! loop wakes at 100 Hz on this machine. Figures are reported, never
//! asserted (the machines are shared and noisy).

use std::time::{Duration, Instant};

use super::{CliResult, Failure};
use crate::bus::{Bus, sim};
use crate::control::bench::{busy_timeline, canned_loop, one_bus_reference};
use crate::control::clock;
use crate::control::{Input, RunControl, RunOptions, Sampler, rt};

const REFERENCE: &str = include_str!("../../config/rigs/reference-head.toml");

pub fn run(what: &str) -> CliResult {
    match what {
        "loop" => bench_loop(),
        "bus" => super::bench_bus::run(),
        "synth" => super::bench_synth::run(),
        other => Err(Failure(format!(
            "unknown benchmark `{other}`; choose loop, bus or synth"
        ))),
    }
}

fn bench_loop() -> CliResult {
    let rig = one_bus_reference(REFERENCE).map_err(|e| Failure(e.to_string()))?;
    let timeline = busy_timeline(&rig, 120.0);
    println!(
        "tick cost, {} channels on one bus, 10000 ticks on the simulated clock:",
        rig.channels.len()
    );
    for (what, read) in [
        ("sample, map, safety, Sync Write encode", false),
        ("the same + Sync Read decode of 24 canned replies", true),
    ] {
        let mut lp = canned_loop(&rig, &timeline, read);
        let n = 10_000;
        let mut costs = Vec::with_capacity(n);
        for _ in 0..200 {
            lp.tick();
        }
        for _ in 0..n {
            let t0 = Instant::now();
            lp.tick();
            costs.push(t0.elapsed());
        }
        costs.sort();
        let q = |f: f64| costs[((f * n as f64) as usize).min(n - 1)];
        println!(
            "  {what}: median {:.2} µs, p99 {:.2} µs, max {:.2} µs",
            us(q(0.5)),
            us(q(0.99)),
            us(costs[n - 1])
        );
    }

    // The real clock: the two-bus reference rig against the emulator for 10 s.
    let real = crate::rig::Rig::parse(REFERENCE, "reference-head.toml")
        .map_err(|e| Failure(e.to_string()))?;
    let timeline = busy_timeline(&real, 10.0);
    if let Err(w) = rt::lock_memory() {
        eprintln!("animatron: warning: {w}");
    }
    let c = clock::monotonic();
    let mut backends: Vec<Box<dyn Bus>> = Vec::new();
    for i in 0..real.buses.len() {
        backends.push(Box::new(sim::dynamixel(&real, i, c.clone(), None)?));
    }
    let clocks = real.buses.iter().map(|_| c.clone()).collect();
    println!("real clock: reference rig on the emulator at 100 Hz for 10 s ...");
    let report = crate::control::run(
        &real,
        Input::Timeline(std::sync::Arc::new(Sampler::new(&timeline, &real.params))),
        backends,
        clocks,
        RunControl::new(),
        &RunOptions {
            realtime: true,
            series: false,
            input_name: "bench".into(),
            ..RunOptions::default()
        },
        |_| {},
    )?;
    for b in &report.buses {
        println!(
            "  bus `{}` ({}): {} ticks, lateness p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs, {} overruns; wire write p50 {:.0} µs, read p50 {:.0} µs",
            b.name,
            b.scheduling,
            b.ticks,
            b.lateness.p50_us,
            b.lateness.p99_us,
            b.lateness.max_us,
            b.overruns,
            b.write.p50_us,
            b.read.p50_us
        );
    }
    Ok(())
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}
