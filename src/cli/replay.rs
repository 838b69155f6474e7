//! `animatron replay CAPTURE --rig RIG`: rerun a recorded session against a
//! replay device and report the first divergence.
//!
//! `play --record` writes one capture per bus, each opening with a note of
//! the bus, the clock and the input it played. Replay plays the same input
//! on the same rig, but each bus talks to animatron-sim's replayer, which
//! answers with the recorded replies as long as the requests match the
//! recorded ones byte for byte. A session recorded on a robot thus becomes a
//! regression test: a change in synthesis, mapping, safety or a backend that
//! alters one byte on the wire shows up with its time and offset.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use animatron_sim::capture::{Capture, Replayer};
use animatron_sim::{ByteLink, PtyServer};

use super::play::{parse_capture_note, read_input, record_path, run_backends};
use super::{CliResult, Failure};
use crate::bus::protocol2::DxlBackend;
use crate::bus::sim::Shared;
use crate::bus::{Bus, hw};
use crate::control::clock::{self, SimClock};
use crate::control::{RunOptions, Sampler};
use crate::rig::{BusKind, Rig};

/// The capture of each bus: the file itself for a one-bus rig, else the
/// per-bus files `play --record` wrote next to it.
fn capture_files(capture: &Path, rig: &Rig) -> Vec<PathBuf> {
    if rig.buses.len() == 1 && capture.exists() {
        return vec![capture.to_path_buf()];
    }
    (0..rig.buses.len())
        .map(|i| record_path(capture, rig, i))
        .collect()
}

pub fn run(capture: &Path, rig_path: &Path, input: Option<&Path>) -> CliResult {
    let rig = Rig::load(rig_path).map_err(|e| Failure(e.to_string()))?;
    let mut replayers = Vec::new();
    let mut simulated = None;
    let mut recorded_input = None;
    let mut duration = None;
    for (i, path) in capture_files(capture, &rig).into_iter().enumerate() {
        let bus = &rig.buses[i];
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Failure(format!(
                "{}: {e} (expected the capture of bus `{}`; `play --record {}` writes one file per bus)",
                path.display(),
                bus.name,
                capture.display()
            ))
        })?;
        let note = parse_capture_note(&text).ok_or_else(|| {
            Failure(format!(
                "{}:1:1: expected the note `# animatron play: bus=… clock=… input=…` that `play --record` writes",
                path.display()
            ))
        })?;
        let (name, sim) = (note.bus.clone(), note.simulated);
        if name != bus.name {
            return Err(Failure(format!(
                "{}: this capture is of bus `{name}`, but bus {} of the rig is `{}`",
                path.display(),
                i + 1,
                bus.name
            )));
        }
        if bus.kind == BusKind::RmdSocketcan && !sim {
            return Err(Failure(format!(
                "{}: bus `{}` recorded SocketCAN frames as a candump log; replay them with can-utils' canplayer",
                path.display(),
                bus.name
            )));
        }
        if sim && bus.kind != BusKind::Dynamixel {
            return Err(Failure(format!(
                "{}: replay on the simulated clock covers Dynamixel buses; record bus `{}` on the real clock (`play --bus sim` without --sim-clock) to replay it",
                path.display(),
                bus.name
            )));
        }
        if *simulated.get_or_insert(sim) != sim {
            return Err(Failure(
                "the captures of one session disagree on the clock".into(),
            ));
        }
        recorded_input.get_or_insert(note.input.clone());
        duration = duration.or(note.duration);
        let c = Capture::parse(&text).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
        replayers.push(Arc::new(Mutex::new(Replayer::new(&c))));
    }
    let simulated = simulated.unwrap_or(false);
    let input: PathBuf = match input {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from(recorded_input.unwrap_or_default()),
    };
    let timeline = read_input(&input)?;
    let sampler = Arc::new(Sampler::new(&timeline, &rig.params));
    let options = RunOptions {
        duration,
        realtime: !simulated,
        series: false,
        input_name: input.display().to_string(),
    };

    let report = if simulated {
        let clocks: Vec<SimClock> = rig.buses.iter().map(|_| SimClock::new()).collect();
        let mut backends: Vec<Box<dyn Bus>> = Vec::new();
        for (i, r) in replayers.iter().enumerate() {
            let mut b = DxlBackend::new(ByteLink::new(Shared(r.clone()), clocks[i].clone()));
            b.return_delay_us = rig.buses[i].return_delay_us;
            backends.push(Box::new(b));
        }
        run_backends(&rig, sampler, backends, clocks, &options, None)?
    } else {
        // Each replayer stands where the hardware was, behind a pty.
        let mut servers = Vec::new();
        let mut backends: Vec<Box<dyn Bus>> = Vec::new();
        for (i, r) in replayers.iter().enumerate() {
            let shared = Shared(r.clone());
            let server = PtyServer::start(shared, None)
                .map_err(|e| Failure(format!("a pty for the replayer: {e}")))?;
            let path = server.path().display().to_string();
            let (b, _) = hw::open_serial(&rig, &rig.buses[i], &path)?;
            backends.push(b);
            servers.push(server);
        }
        let c = clock::monotonic();
        let clocks = rig.buses.iter().map(|_| c.clone()).collect();
        let report = run_backends(&rig, sampler, backends, clocks, &options, None)?;
        drop(servers);
        report
    };

    let mut diverged = false;
    for (i, r) in replayers.iter().enumerate() {
        let r = r
            .lock()
            .map_err(|_| Failure("the replayer's lock was poisoned".into()))?;
        let name = &rig.buses[i].name;
        match r.divergence() {
            Some(d) => {
                diverged = true;
                println!("bus `{name}`: {d}");
            }
            None if !r.finished() => {
                diverged = true;
                println!(
                    "bus `{name}`: the run ended after {} recorded requests; the capture has more",
                    r.matched()
                );
            }
            None => println!(
                "bus `{name}`: no divergence: all {} recorded requests matched",
                r.matched()
            ),
        }
    }
    println!(
        "replayed {} on rig `{}` ({} clock, {:.2} s)",
        input.display(),
        rig.name,
        if simulated { "simulated" } else { "real" },
        report.played_s
    );
    if diverged {
        return Err(Failure(format!(
            "{}: the session no longer matches its capture",
            capture.display()
        )));
    }
    Ok(())
}
