//! Every fault animatron-sim can inject, against the controller as it runs
//! on a robot: the real loop, the real Dynamixel backend (dynamixel2) over
//! ptys, on the real clock. For each: the other servos keep running, the
//! fault is reported once with its device and kind, the backend retries and
//! picks the device up again, and no command ever leaves a channel's limits.
//!
//! Timing is not asserted (shared machine); windows are long (300 ms =
//! 30 ticks) so a late tick cannot hide a fault or invent one.

use std::path::PathBuf;
use std::sync::Arc;

use animatron::bus::{Bus, hw};
use animatron::control::clock;
use animatron::control::{Input, RunControl, RunOptions, RunReport, Sampler, Timeline};
use animatron::mpeg4::{FapFrame, FapSequence};
use animatron::rig::Rig;
use animatron_sim::capture::{Dir, Recorder};
use animatron_sim::{Clock, DxlBus, Fault, FaultKind, Model, PtyServer};

/// Two buses: four face servos (the ones faults hit) and two neck servos
/// (the bystanders on another port).
const RIG: &str = r#"
name = "faulty"
[face]
es0 = 63.0
irisd0 = 11.7
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0
[safety]
stop_timeout_s = 0.5
[[bus]]
name = "face"
kind = "dynamixel"
port = "/dev/null"
baud = 1000000
model = "XM430-W350"
[[bus]]
name = "neck"
kind = "dynamixel"
port = "/dev/null"
baud = 1000000
model = "XM430-W350"
[[channel]]
name = "jaw"
bus = "face"
id = 1
source = { fap = "open_jaw", gain = 0.02 }
min = -5.0
max = 25.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0
[[channel]]
name = "brow_l"
bus = "face"
id = 2
source = { fap = "raise_l_i_eyebrow", gain = 0.05 }
min = -15.0
max = 15.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0
[[channel]]
name = "brow_r"
bus = "face"
id = 3
source = { fap = "raise_r_i_eyebrow", gain = 0.05 }
min = -15.0
max = 15.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0
[[channel]]
name = "lip"
bus = "face"
id = 4
source = { fap = "raise_l_cornerlip", gain = 0.05 }
min = -15.0
max = 15.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0
[[channel]]
name = "pan"
bus = "neck"
id = 1
source = { fap = "head_yaw", per_deg = 1.0 }
min = -30.0
max = 30.0
neutral = 0.0
max_velocity = 120.0
max_acceleration = 600.0
[[channel]]
name = "tilt"
bus = "neck"
id = 2
source = { fap = "head_pitch", per_deg = 1.0 }
min = -20.0
max = 20.0
neutral = 0.0
max_velocity = 90.0
max_acceleration = 500.0
"#;

/// 1.2 s of motion on every channel, far past the limits at its peaks so
/// clamping is exercised too.
fn input() -> Timeline {
    let mut seq = FapSequence::new("faults", 25.0);
    for k in 0..30u32 {
        let s = (k as f64 * 0.5).sin();
        let mut f = FapFrame::new(k);
        f.set(3, (1500.0 * s.abs()) as i32);
        f.set(31, (600.0 * s) as i32);
        f.set(32, (-600.0 * s) as i32);
        f.set(12, (600.0 * s) as i32);
        f.set(49, (60_000.0 * s) as i32); // ±34°, beyond ±30°
        f.set(48, (-40_000.0 * s) as i32);
        seq.frames.push(f);
    }
    Timeline::from_fap(seq)
}

struct Bench {
    _serial: std::sync::MutexGuard<'static, ()>,
    rig: Rig,
    servers: Vec<PtyServer<Recorder<DxlBus>>>,
    _dir: PathBuf,
}

/// The tests run one at a time: each runs two real-time buses and two
/// emulator threads, and seven at once on two cores would test the machine.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn bench(name: &str) -> Bench {
    let guard = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let rig = Rig::parse(RIG, "faulty.toml").unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("animatron-faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut servers = Vec::new();
    for (i, b) in rig.buses.iter().enumerate() {
        let mut emu = DxlBus::new(b.baud);
        for &c in &b.channels {
            emu.add(Model::Xm430W350, rig.channels[c].id as u8, 2048);
        }
        // A link path, so an unplugged pty comes back at the same name.
        let link = dir.join(format!("bus{i}"));
        servers.push(PtyServer::start(Recorder::new(emu), Some(&link)).unwrap());
    }
    Bench {
        _serial: guard,
        rig,
        servers,
        _dir: dir,
    }
}

impl Bench {
    /// Fault `kind` on `id` of the face bus (or every face servo) from
    /// 0.3 s to 0.6 s after now on the emulator's clock.
    fn fault(&self, id: Option<u8>, kind: FaultKind) {
        let s = &self.servers[0];
        let now = s.clock().now();
        s.device()
            .lock()
            .unwrap()
            .inner_mut()
            .faults
            .push(Fault::new(id, now + 300_000_000, now + 600_000_000, kind));
    }

    fn run(&self) -> RunReport {
        let mut backends: Vec<Box<dyn Bus>> = Vec::new();
        for (i, s) in self.servers.iter().enumerate() {
            let (b, _) =
                hw::open_serial(&self.rig, &self.rig.buses[i], s.path().to_str().unwrap()).unwrap();
            backends.push(b);
        }
        let sampler = Arc::new(Sampler::new(&input(), &self.rig.params));
        let c = clock::monotonic();
        let clocks = self.rig.buses.iter().map(|_| c.clone()).collect();
        let options = RunOptions {
            realtime: true,
            ..RunOptions::default()
        };
        animatron::control::run(
            &self.rig,
            Input::Timeline(sampler),
            backends,
            clocks,
            RunControl::new(),
            &options,
            |_| {},
        )
        .unwrap()
    }

    /// Every Goal Position the controller sent, per bus, as (id, ticks).
    fn goals(&self, bus: usize) -> Vec<(u8, i32)> {
        let dev = self.servers[bus].device().lock().unwrap();
        let mut stream = Vec::new();
        for r in dev
            .capture()
            .records
            .iter()
            .filter(|r| r.dir == Dir::ToDevice)
        {
            stream.extend_from_slice(&r.bytes);
        }
        let mut out = Vec::new();
        let mut i = 0;
        while i + 8 <= stream.len() {
            if stream[i..i + 4] != [0xFF, 0xFF, 0xFD, 0x00] {
                i += 1;
                continue;
            }
            let len = u16::from_le_bytes([stream[i + 5], stream[i + 6]]) as usize;
            let body = &stream[(i + 7).min(stream.len())..(i + 7 + len).min(stream.len())];
            // Sync Write (0x83) or Write (0x03) of Goal Position (116), 4 bytes.
            if body.len() >= 5 && body[0] == 0x83 && u16::from_le_bytes([body[1], body[2]]) == 116 {
                for e in body[5..body.len().saturating_sub(2)].chunks_exact(5) {
                    out.push((e[0], i32::from_le_bytes([e[1], e[2], e[3], e[4]])));
                }
            }
            if body.len() >= 7 && body[0] == 0x03 && u16::from_le_bytes([body[1], body[2]]) == 116 {
                let id = stream[i + 4];
                out.push((id, i32::from_le_bytes([body[3], body[4], body[5], body[6]])));
            }
            i += 7 + len;
        }
        out
    }
}

/// Degrees to ticks as the X series counts them: 2048 at 0°, 4096 a turn.
fn ticks(deg: f64) -> f64 {
    2048.0 + deg * 4096.0 / 360.0
}

/// The checks every fault shares: the run ends normally, the bystander bus
/// reported every tick, and no goal left its channel's limits.
fn common(b: &Bench, report: &RunReport) {
    for bus in &report.buses {
        assert_eq!(
            bus.ended, "end of input",
            "bus {}: {:?}",
            bus.name, bus.faults
        );
    }
    // The neck bus saw nothing of the face bus's fault: no fault of its own
    // while the fault window was open (0.3–0.6 s, and the face bus's
    // recovery after it). A stall of this shared machine outside that time
    // is not the face bus's doing.
    let during = |f: &String| {
        f.rsplit(" at ")
            .next()
            .or_else(|| f.rsplit(" since ").next())
            .and_then(|t| {
                t.trim_end_matches(" s")
                    .split(' ')
                    .next()?
                    .parse::<f64>()
                    .ok()
            })
            .is_none_or(|t| t < 1.0)
    };
    let neck: Vec<&String> = report.buses[1]
        .faults
        .iter()
        .filter(|f| during(f))
        .collect();
    assert!(neck.is_empty(), "neck: {:?}", report.buses[1].faults);
    // A late reply on a loaded machine is noise (it reports no fault, as
    // asserted above); losing a tenth of the run would mean the faulty bus
    // held this one up.
    for ch in report.channels.iter().filter(|c| c.bus == "neck") {
        let missing = ch
            .series
            .achieved
            .iter()
            .skip(2)
            .filter(|v| v.is_nan())
            .count();
        assert!(
            missing <= ch.series.achieved.len() / 10,
            "{} lost feedback for {missing} ticks while the face bus was faulty",
            ch.name
        );
    }
    for (bi, bus) in b.rig.buses.iter().enumerate() {
        let goals = b.goals(bi);
        assert!(goals.len() > 50, "bus {}: {} goals", bus.name, goals.len());
        for (id, g) in goals {
            let c = bus
                .channels
                .iter()
                .map(|&i| &b.rig.channels[i])
                .find(|c| c.id == id as u32)
                .unwrap();
            let (lo, hi) = (
                ticks(c.to_unit(c.min).min(c.to_unit(c.max))),
                ticks(c.to_unit(c.min).max(c.to_unit(c.max))),
            );
            assert!(
                (g as f64) >= lo.floor() - 1.0 && (g as f64) <= hi.ceil() + 1.0,
                "{}: goal {g} outside {lo:.0}..{hi:.0}",
                c.name
            );
        }
    }
}

fn count(faults: &[String], needle: &str) -> usize {
    faults.iter().filter(|f| f.contains(needle)).count()
}

/// A servo that stops answering for 300 ms, for any reason: reported when it
/// leaves (three reads missed) and when it is back, once each.
fn silent_for_a_while(name: &str, kind: FaultKind) {
    let b = bench(name);
    b.fault(Some(2), kind);
    let report = b.run();
    common(&b, &report);
    let f = &report.buses[0].faults;
    assert_eq!(count(f, "servo 2 stopped answering"), 1, "{f:?}");
    assert_eq!(count(f, "servo 2 answers again"), 1, "{f:?}");
    assert_eq!(f.len(), 2, "{f:?}");
    // The other face servos kept reporting while servo 2 was away.
    for ch in report
        .channels
        .iter()
        .filter(|c| c.bus == "face" && c.name != "brow_l")
    {
        let missing = ch
            .series
            .achieved
            .iter()
            .skip(2)
            .filter(|v| v.is_nan())
            .count();
        // Only a loaded machine's late replies, never the silent servo's
        // 30 ticks, may be missing here.
        assert!(
            missing <= ch.series.achieved.len() / 10,
            "{}: {missing} ticks without feedback",
            ch.name
        );
    }
}

#[test]
fn dropped_replies() {
    silent_for_a_while("drop", FaultKind::Drop);
}

#[test]
fn corrupted_replies_fail_their_crc() {
    silent_for_a_while(
        "corrupt",
        FaultKind::Corrupt {
            offset: 9,
            xor: 0x5A,
        },
    );
}

#[test]
fn replies_delayed_past_the_deadline() {
    // Servos answer a Sync Read one after the other, each after the one
    // before it: servo 2 answering 20 ms late holds up every reply behind it
    // on that bus, as on a real half-duplex line. Each servo that went quiet
    // is reported once, and once when it is back; servo 2 is among them.
    let b = bench("delay");
    b.fault(Some(2), FaultKind::Delay(20_000_000));
    let report = b.run();
    common(&b, &report);
    let f = &report.buses[0].faults;
    assert_eq!(count(f, "servo 2 stopped answering"), 1, "{f:?}");
    for id in 1..=4 {
        let gone = count(f, &format!("servo {id} stopped answering"));
        let back = count(f, &format!("servo {id} answers again"));
        assert!(gone <= 1 && back == gone, "servo {id}: {f:?}");
    }
}

#[test]
fn a_servo_that_stops_answering() {
    silent_for_a_while("mute", FaultKind::Mute);
}

#[test]
fn a_hardware_error_is_reported_with_its_bits_once() {
    let b = bench("hwerr");
    b.fault(Some(3), FaultKind::HardwareError(0b10_0000));
    let report = b.run();
    common(&b, &report);
    let f = &report.buses[0].faults;
    assert_eq!(count(f, "servo 3 hardware error"), 1, "{f:?}");
    assert_eq!(count(f, "overload"), 1, "{f:?}");
    assert_eq!(f.len(), 1, "{f:?}");
}

#[test]
fn a_brown_out_is_noticed_and_the_servo_set_up_again() {
    let b = bench("brownout");
    b.fault(Some(4), FaultKind::BrownOut);
    let report = b.run();
    common(&b, &report);
    let f = &report.buses[0].faults;
    assert_eq!(count(f, "servo 4 was found reset"), 1, "{f:?}");
    // Set up again: its Return Delay Time is back to the controller's 0,
    // not the factory 250.
    let dev = b.servers[0].device().lock().unwrap();
    assert_eq!(dev.inner().servo(4).unwrap().get(9), 0);
}

#[test]
fn an_unplugged_port_is_reopened_when_it_comes_back() {
    let b = bench("unplug");
    b.fault(None, FaultKind::Unplug);
    let report = b.run();
    common(&b, &report);
    let f = &report.buses[0].faults;
    assert_eq!(count(f, "the port stopped working"), 1, "{f:?}");
    assert_eq!(count(f, "the port works again"), 1, "{f:?}");
    // After the replug the face servos report again until the end.
    let jaw = report.channels.iter().find(|c| c.name == "jaw").unwrap();
    let tail = &jaw.series.achieved[jaw.series.achieved.len() - 10..];
    assert!(tail.iter().all(|v| v.is_finite()), "{tail:?}");
}

#[test]
fn a_servo_of_another_model_than_the_rig_says_is_reported_at_start() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let rig = Rig::parse(RIG, "faulty.toml").unwrap_or_else(|e| panic!("{e}"));
    // The rig says XM430-W350 for the neck; servo 2 there is an XL430-W250.
    let mut emu = DxlBus::new(1_000_000);
    emu.add(Model::Xm430W350, 1, 2048);
    emu.add(Model::Xl430W250, 2, 2048);
    let server = PtyServer::start(emu, None).unwrap();
    let (mut bus, _) =
        hw::open_serial(&rig, &rig.buses[1], server.path().to_str().unwrap()).unwrap();
    let chans: Vec<animatron::bus::BusChannel> = rig.buses[1]
        .channels
        .iter()
        .map(|&i| {
            let c = &rig.channels[i];
            animatron::bus::BusChannel {
                id: c.id,
                min: c.min,
                max: c.max,
                max_velocity: c.max_velocity,
                max_acceleration: c.max_acceleration,
                home: c.home,
            }
        })
        .collect();
    let mut present = vec![f64::NAN; chans.len()];
    bus.start(&chans, &mut present).unwrap();
    let f = bus.faults();
    assert_eq!(
        f,
        [
            "servo 2 is a XL430-W250 (1060), the rig says XM430-W350 (1020): check the rig's model, its speed limits depend on it"
        ]
    );
    // Both still run: they were found, and hold where they are.
    assert_eq!(present, [2048.0, 2048.0]);
}

/// A Maestro face on its own port: four hobby servos in µs.
const MAESTRO_RIG: &str = r#"
name = "hobby"
[face]
es0 = 63.0
irisd0 = 11.7
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0
[safety]
stop_timeout_s = 0.5
after_stop = "hold"
[[bus]]
name = "board"
kind = "maestro"
port = "/dev/null"
baud = 115200
model = "hobby-standard"
[[channel]]
name = "jaw"
bus = "board"
id = 0
unit = "us"
source = { fap = "open_jaw", gain = 0.5 }
min = 1000.0
max = 2000.0
neutral = 1500.0
max_velocity = 2000.0
max_acceleration = 20000.0
[[channel]]
name = "brow"
bus = "board"
id = 1
unit = "us"
source = { fap = "raise_l_i_eyebrow", gain = 1.0 }
min = 1000.0
max = 2000.0
neutral = 1500.0
max_velocity = 2000.0
max_acceleration = 20000.0
"#;

fn maestro_run(kind: FaultKind) -> (RunReport, Vec<u16>) {
    use animatron_sim::maestro::{Maestro, MaestroModel};
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let rig = Rig::parse(MAESTRO_RIG, "hobby.toml").unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("animatron-faults-maestro-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("board");
    let server = PtyServer::start(
        Recorder::new(Maestro::new(
            MaestroModel::Micro6,
            115_200,
            12,
            &[6000, 6000],
        )),
        Some(&link),
    )
    .unwrap();
    let now = server.clock().now();
    server
        .device()
        .lock()
        .unwrap()
        .inner_mut()
        .faults
        .push(Fault::new(None, now + 300_000_000, now + 600_000_000, kind));
    let (b, _) = hw::open_serial(&rig, &rig.buses[0], link.to_str().unwrap()).unwrap();
    let sampler = Arc::new(Sampler::new(&input(), &rig.params));
    let c = clock::monotonic();
    let options = RunOptions {
        realtime: true,
        ..RunOptions::default()
    };
    let report = animatron::control::run(
        &rig,
        Input::Timeline(sampler),
        vec![b],
        vec![c],
        RunControl::new(),
        &options,
        |_| {},
    )
    .unwrap();
    // Every Set Target (84 ch lo hi) the board received, in quarter-µs.
    let dev = server.device().lock().unwrap();
    let mut stream = Vec::new();
    for r in dev
        .capture()
        .records
        .iter()
        .filter(|r| r.dir == Dir::ToDevice)
    {
        stream.extend_from_slice(&r.bytes);
    }
    let mut targets = Vec::new();
    let mut i = 0;
    while i + 4 <= stream.len() {
        if stream[i] == 0x84 {
            targets.push(u16::from(stream[i + 2]) | u16::from(stream[i + 3]) << 7);
            i += 4;
        } else {
            i += 1;
        }
    }
    drop(dev);
    let _ = std::fs::remove_dir_all(&dir);
    (report, targets)
}

#[test]
fn a_maestro_whose_cable_is_pulled_gets_its_limits_again_when_it_comes_back() {
    let (report, targets) = maestro_run(FaultKind::Unplug);
    let b = &report.buses[0];
    assert_eq!(b.ended, "end of input", "{:?}", b.faults);
    assert_eq!(
        count(&b.faults, "the port stopped working"),
        1,
        "{:?}",
        b.faults
    );
    assert_eq!(
        count(&b.faults, "the port works again"),
        1,
        "{:?}",
        b.faults
    );
    // 1000–2000 µs are 4000–8000 quarter-µs; nothing outside reached the board.
    assert!(targets.len() > 50, "{}", targets.len());
    assert!(
        targets.iter().all(|&t| (4000..=8000).contains(&t)),
        "{targets:?}"
    );
}

#[test]
fn a_maestro_that_stops_answering_get_errors_is_reported_once() {
    let (report, targets) = maestro_run(FaultKind::Mute);
    let b = &report.buses[0];
    assert_eq!(b.ended, "end of input", "{:?}", b.faults);
    assert_eq!(
        count(&b.faults, "Maestro stopped answering Get Errors"),
        1,
        "{:?}",
        b.faults
    );
    assert_eq!(
        count(&b.faults, "Maestro answers again"),
        1,
        "{:?}",
        b.faults
    );
    assert!(
        targets.iter().all(|&t| (4000..=8000).contains(&t)),
        "{targets:?}"
    );
}

#[test]
fn an_rmd_motor_that_stops_answering_is_reported_once_and_the_others_run() {
    use animatron_sim::can::bus::CanBus;
    use animatron_sim::can::rmd::RmdMotor;
    use animatron_sim::can::socket::CanSocketServer;
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let rig = Rig::load("config/rigs/rmd-neck.toml".as_ref()).unwrap();
    let mut can = CanBus::new(1_000_000);
    for id in 1..=3 {
        can.add(Box::new(RmdMotor::new(id, 0)));
    }
    let (server, fd) = CanSocketServer::start(can).unwrap();
    {
        let now = server.clock().now();
        let mut bus = server.bus().lock().unwrap();
        bus.faults.push(Fault::new(
            Some(2),
            now + 300_000_000,
            now + 600_000_000,
            FaultKind::Mute,
        ));
    }
    let port = animatron::bus::can::SocketCan::from_fd(fd);
    let backend =
        animatron::bus::rmd::RmdBus::new(animatron::bus::rmd::Rmd::new(port, 1_000_000), 500);
    let mut seq = FapSequence::new("turn", 25.0);
    for k in 0..30u32 {
        let mut f = FapFrame::new(k);
        f.set(49, (30_000.0 * (k as f64 * 0.3).sin()) as i32);
        seq.frames.push(f);
    }
    let sampler = Arc::new(Sampler::new(&Timeline::from_fap(seq), &rig.params));
    let options = RunOptions {
        realtime: true,
        ..RunOptions::default()
    };
    let report = animatron::control::run(
        &rig,
        Input::Timeline(sampler),
        vec![backend],
        vec![clock::monotonic()],
        RunControl::new(),
        &options,
        |_| {},
    )
    .unwrap();
    let b = &report.buses[0];
    assert_eq!(b.ended, "end of input", "{:?}", b.faults);
    assert_eq!(
        count(&b.faults, "RMD motor 2 stopped answering"),
        1,
        "{:?}",
        b.faults
    );
    assert_eq!(
        count(&b.faults, "RMD motor 2 answers again"),
        1,
        "{:?}",
        b.faults
    );
    assert_eq!(b.faults.len(), 2, "{:?}", b.faults);
    // The pan motor (1) kept reporting its angle while motor 2 was silent.
    let pan = &report.channels[0];
    let missing = pan
        .series
        .achieved
        .iter()
        .skip(2)
        .filter(|v| v.is_nan())
        .count();
    assert!(
        missing <= pan.series.achieved.len() / 10,
        "pan: {missing} ticks without feedback"
    );
}
