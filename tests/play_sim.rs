//! `play --bus sim`: the reference rig against animatron-sim's Dynamixel
//! emulator, on the simulated clock (instant, repeatable) and briefly on the
//! real one. Timing is asserted only on the simulated clock.

use std::io::Write;
use std::process::Command;
use std::sync::{Arc, Mutex};

use animatron::bus::{Bus, sim};
use animatron::control::clock::{Clock, SimClock};
use animatron::control::{Input, RunControl, RunOptions, RunReport, Sampler, Timeline, run};
use animatron::mpeg4::file::read_fap;
use animatron::mpeg4::frame::{FapFrame, FapSequence};
use animatron::rig::Rig;

const RIG: &str = "config/rigs/reference-head.toml";
const FAP: &str = "tests/data/play-smile.fap";

/// A capture sink the test can read back.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn play(rig: &Rig, timeline: &Timeline) -> (RunReport, Vec<Vec<u8>>) {
    let sinks: Vec<Shared> = rig.buses.iter().map(|_| Shared::default()).collect();
    let clocks: Vec<SimClock> = rig.buses.iter().map(|_| SimClock::new()).collect();
    let backends: Vec<Box<dyn Bus>> = clocks
        .iter()
        .enumerate()
        .map(|(i, c)| sim::any(rig, i, c.clone(), Some(Box::new(sinks[i].clone()))).unwrap())
        .collect();
    let sampler = Arc::new(Sampler::new(timeline, &rig.params));
    let report = run(
        rig,
        Input::Timeline(sampler),
        backends,
        clocks,
        RunControl::new(),
        &RunOptions::default(),
        |_| {},
    )
    .unwrap();
    let captures = sinks.iter().map(|s| s.0.lock().unwrap().clone()).collect();
    (report, captures)
}

fn smile() -> Timeline {
    Timeline::from_fap(read_fap(FAP.as_ref()).unwrap().sequence)
}

#[test]
fn simulated_clock_gives_identical_captures() {
    let rig = Rig::load(RIG.as_ref()).unwrap();
    let (r1, c1) = play(&rig, &smile());
    let (r2, c2) = play(&rig, &smile());
    assert!(
        c1[0].len() > 10_000,
        "the face bus capture holds every tick"
    );
    assert_eq!(c1, c2, "captures differ between two runs");
    assert_eq!(r1.to_json(), r2.to_json());
    // The capture is animatron-sim's text format, one record per transfer.
    let text = String::from_utf8(c1[0].clone()).unwrap();
    assert!(text.starts_with("# animatron-sim serial capture v1\nbaud 1000000\n"));
}

#[test]
fn a_sixty_second_run_on_the_simulated_clock_is_quick() {
    let rig = Rig::load(RIG.as_ref()).unwrap();
    // 60 s at 25 fps: a slow nod of the head and a jaw opening and closing.
    let mut seq = FapSequence::new("long", 25.0);
    for k in 0..1500u32 {
        let t = f64::from(k) / 25.0;
        let mut f = FapFrame::new(k);
        f.set(48, (8727.0 * (t * 0.5).sin()) as i32);
        f.set(3, (400.0 * (1.0 - (t * 2.0).cos())) as i32);
        seq.frames.push(f);
    }
    let started = std::time::Instant::now();
    let (report, _) = play(&rig, &Timeline::from_fap(seq));
    let wall = started.elapsed();
    // 60 s at 100 Hz, plus the ticks of the stop.
    assert!(
        report.buses.iter().all(|b| b.ticks >= 6000),
        "{:?}",
        report.buses[0].ticks
    );
    assert!(report.played_s >= 59.9);
    // Generous: a debug build on a loaded 2-core machine. The release figure
    // is in the report of issue 4.
    assert!(wall.as_secs_f64() < 20.0, "{wall:?}");
}

#[test]
fn the_run_starts_where_the_servos_are_and_ends_at_neutral() {
    let rig = Rig::load(RIG.as_ref()).unwrap();
    let (report, _) = play(&rig, &smile());
    for (i, c) in report.channels.iter().enumerate() {
        let rest = rig.channels[i].to_unit(sim::rest_position(&rig, i).round());
        let first = f64::from(c.series.commanded[0]);
        // The first command is one tick's acceleration from rest: no snap.
        let step = c.max_acceleration * 0.01 * 0.01 + 1e-3;
        let tick = 360.0 / 4096.0;
        assert!(
            (first - rest).abs() <= step + tick,
            "{}: first command {first} vs rest {rest}",
            c.name
        );
        let last = f64::from(*c.series.commanded.last().unwrap());
        assert!((last - c.neutral).abs() < 0.1, "{}: ends at {last}", c.name);
        assert!(c.tracking_rms.is_finite(), "{}", c.name);
    }
    assert!(
        report
            .buses
            .iter()
            .all(|b| b.read_errors == 0 && b.write_errors == 0)
    );
    assert!(report.buses.iter().all(|b| b.ended == "end of input"));
    // The emulated servos follow: the jaw's tracking error stays within a
    // few degrees of its 30° range on the XL330's own profile and lag.
    let jaw = report.channels.iter().find(|c| c.name == "jaw").unwrap();
    assert!(jaw.tracking_max < 5.0, "{}", jaw.tracking_max);
}

#[test]
fn the_emulator_ends_with_torque_off_at_neutral() {
    let rig = Rig::load(RIG.as_ref()).unwrap();
    let clock = SimClock::new();
    let mut backend = sim::dynamixel(&rig, 1, clock.clone(), None).unwrap();
    let descs: Vec<_> = rig
        .bus_channels(1)
        .map(|c| animatron::bus::BusChannel {
            id: c.id,
            min: c.min,
            max: c.max,
            max_velocity: c.max_velocity,
            max_acceleration: c.max_acceleration,
            home: c.home,
        })
        .collect();
    let mut present = vec![0.0; descs.len()];
    backend.start(&descs, &mut present).unwrap();
    // The emulator reports the rest pose it was built with.
    for (i, &p) in present.iter().enumerate() {
        let ch = rig.buses[1].channels[i];
        assert_eq!(p, sim::rest_position(&rig, ch).round());
    }
    backend.torque(false).unwrap();
    clock.sleep_until(clock.now() + 1_000_000);
    backend.link_mut().sync();
    let emu = backend.link().device().inner();
    assert!(emu.servos().iter().all(|s| !s.state().torque));
}

#[test]
fn play_command_prints_the_report_and_writes_json() {
    let dir = std::env::temp_dir().join(format!("animatron-play-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args([
            "play",
            FAP,
            "--rig",
            RIG,
            "--bus",
            "sim",
            "--sim-clock",
            "--report",
        ])
        .arg(&dir)
        .arg("--record")
        .arg(dir.join("wire.txt"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("simulated clock"), "{stdout}");
    assert!(stdout.contains("lateness p50"), "{stdout}");
    assert!(stdout.contains("neck_pan"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["channels"].as_array().unwrap().len(), 24);
    assert!(json["buses"][0]["lateness"]["p99_us"].is_number());
    // Two buses: one capture each.
    assert!(dir.join("wire.face.txt").exists() && dir.join("wire.neck.txt").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn play_runs_on_the_real_clock() {
    // Only that it runs and reports; real-clock figures are never asserted.
    let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args([
            "play",
            FAP,
            "--rig",
            RIG,
            "--bus",
            "sim",
            "--duration",
            "0.3",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("real clock"), "{stdout}");
}

#[test]
fn maestro_and_rmd_rigs_play_on_their_emulators_through_the_real_backends() {
    // Maestro over a pty, RMD over a CAN socket pair: the backends of the
    // hardware, unchanged, against animatron-sim.
    for (rig, attached) in [
        (
            "config/rigs/maestro-face.toml",
            "Maestro (Mini12) on /dev/pts/",
        ),
        (
            "config/rigs/rmd-neck.toml",
            "RMD on a SocketCAN socket pair",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
            .args([
                "play",
                FAP,
                "--rig",
                rig,
                "--bus",
                "sim",
                "--duration",
                "0.3",
            ])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{rig}: {stderr}");
        assert!(stderr.contains(attached), "{rig}: {stderr}");
        assert!(stdout.contains("ended: end of input"), "{rig}: {stdout}");
    }
}

#[test]
fn the_rmd_neck_plays_a_bap_file_through_the_emulated_slcan_adapter() {
    let rig = Rig::load("config/rigs/rmd-neck.toml".as_ref()).unwrap();
    let bap = animatron::mpeg4::file::read_bap("tests/data/play-nod.bap".as_ref()).unwrap();
    let (report, captures) = play(&rig, &Timeline::from_bap(bap.sequence));
    let b = &report.buses[0];
    assert_eq!(
        (b.ended.as_str(), b.read_errors, b.write_errors),
        ("end of input", 0, 0)
    );
    let pan = &report.channels[0];
    // The file turns the head 20° (34907 × 1e-5 rad); per_deg = 1.
    let top = pan
        .series
        .commanded
        .iter()
        .cloned()
        .fold(f32::MIN, f32::max);
    assert!((top - 20.0).abs() < 0.05, "{top}");
    assert!(f64::from(*pan.series.commanded.last().unwrap()).abs() < 0.01);
    // The 0xA4 replies report whole degrees: tracking is within half a degree
    // plus what the motor lags.
    assert!(pan.tracking_max < 1.0, "{}", pan.tracking_max);
    // The SLCAN traffic: open at 1 Mbit/s (S8), then `t141...` frames.
    let text = String::from_utf8(captures[0].clone()).unwrap();
    assert!(text.contains(" > 53380D"), "S8\\r missing");
}

#[test]
fn the_maestro_face_plays_on_the_emulated_board_and_ends_at_neutral() {
    let rig = Rig::load("config/rigs/maestro-face.toml".as_ref()).unwrap();
    let (report, captures) = play(&rig, &smile());
    assert_eq!(report.buses[0].ended, "end of input");
    // Hobby servos report nothing: no tracking figure, no invented one.
    assert!(report.channels.iter().all(|c| c.tracking_rms.is_nan()));
    // The last bytes sent are one Set Multiple Targets (Pololu protocol,
    // device 12: AA 0C 1F, 12 targets from channel 0) holding every
    // channel at its neutral pulse (after_stop = "hold").
    let text = String::from_utf8(captures[0].clone()).unwrap();
    let last = text.lines().rev().find(|l| l.contains(" > ")).unwrap();
    let hex: String = last
        .split(" > ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .collect();
    let bytes: Vec<u8> = (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
        .collect();
    assert_eq!(&bytes[..5], &[0xAA, 0x0C, 0x1F, 12, 0]);
    for (i, c) in rig.channels.iter().enumerate() {
        let t = u16::from(bytes[5 + 2 * i]) | u16::from(bytes[6 + 2 * i]) << 7;
        assert!(
            (f64::from(t) - c.neutral).abs() <= 1.0,
            "{}: {t} vs {}",
            c.name,
            c.neutral
        );
    }
}

#[test]
fn ctrl_c_eases_to_neutral_and_a_second_cuts_torque() {
    use std::time::Duration;
    // A long input on the real clock: the test stops it with signals.
    let dir = std::env::temp_dir().join(format!("animatron-sig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut seq = FapSequence::new("long", 25.0);
    for k in 0..1500u32 {
        let mut f = FapFrame::new(k);
        f.set(49, 52360);
        seq.frames.push(f);
    }
    let fap = dir.join("long.fap");
    std::fs::write(&fap, animatron::mpeg4::file::fap_to_string(&seq)).unwrap();
    for signals in [1, 2] {
        let child = Command::new(env!("CARGO_BIN_EXE_animatron"))
            .arg("play")
            .arg(&fap)
            .args(["--rig", RIG, "--bus", "sim"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(700));
        for _ in 0..signals {
            // SAFETY: sending a signal to our own child process.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            std::thread::sleep(Duration::from_millis(50));
        }
        let out = child.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if signals == 1 {
            assert!(
                stdout.contains("ended: stopped by request (stop took"),
                "{stdout}"
            );
        } else {
            assert!(stdout.contains("ended: aborted: torque cut"), "{stdout}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
