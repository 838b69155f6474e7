//! `animatron bench bus`: what the Dynamixel backend achieves against the
//! emulator's wire model at 1 Mbaud with 24 servos, beside the limit the
//! wire sets for the same packets. Real clock, over a real pty: figures are
//! reported, never asserted (shared machines are noisy).

use std::time::{Duration, Instant};

use animatron_sim::capture::{Dir, Recorder};
use animatron_sim::{DxlBus, Model, PtyServer};

use super::CliResult;
use crate::bus::dynamixel::{self, Dynamixel, ServoSetup, Timing};

const SERVOS: usize = 24;
const BAUD: u32 = 1_000_000;

fn serve() -> PtyServer<Recorder<DxlBus>> {
    let mut bus = DxlBus::new(BAUD);
    for id in 1..=SERVOS as u8 {
        bus.add(Model::Xm430W350, id, 2048);
    }
    PtyServer::start(Recorder::new(bus), None).expect("a pty for the emulator")
}

fn setups() -> Vec<ServoSetup> {
    (1..=SERVOS as u8)
        .map(|id| ServoSetup {
            id,
            model: Some(1020),
            min: 0,
            max: 4095,
            profile_velocity: 0,
            profile_acceleration: 0,
        })
        .collect()
}

/// CPU time this thread has used.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn run() -> CliResult {
    println!(
        "bench bus: {SERVOS} Dynamixel servos at {BAUD} baud, emulated over a pty with wire pacing"
    );
    let sw = dynamixel::sync_write_len(SERVOS, 4);
    let sw_limit = 1.0 / dynamixel::wire_time(sw, BAUD).as_secs_f64();

    // 1. Sync Write alone, back to back, five runs: the rate at which the
    //    emulator receives them (its clock paces the wire) against the limit.
    let mut rates = Vec::new();
    for _ in 0..5 {
        let server = serve();
        let mut dxl = Dynamixel::open(&server.path(), BAUD, SERVOS, Timing::default())?;
        dxl.start(&setups())?;
        let skip = server
            .device()
            .lock()
            .map(|d| d.capture().records.len())
            .unwrap_or(0);
        let n = 1000;
        let mut goals = [2048i32; SERVOS];
        for k in 0..n {
            for (i, g) in goals.iter_mut().enumerate() {
                *g = 2048 + ((k + i) % 200) as i32;
            }
            dxl.write_goals(&goals)?;
        }
        std::thread::sleep(dynamixel::wire_time(sw * n, BAUD) + Duration::from_millis(50));
        let dev = server.device().lock().expect("emulator");
        let recs: Vec<_> = dev.capture().records[skip..]
            .iter()
            .filter(|r| r.dir == Dir::ToDevice)
            .collect();
        let bytes: usize = recs.iter().map(|r| r.bytes.len()).sum();
        let packets = bytes / sw;
        if let (Some(a), Some(b)) = (recs.first(), recs.last())
            && b.t > a.t
            && packets > 1
        {
            // From the first byte of the first chunk to the last byte of the last.
            let first_byte =
                a.t.saturating_sub(dynamixel::wire_time(a.bytes.len(), BAUD).as_nanos() as u64);
            rates.push(packets as f64 / ((b.t - first_byte) as f64 * 1e-9));
        }
    }
    let sw_rate = median(&mut rates);
    println!(
        "  sync write only ({sw} B/packet): achieved {sw_rate:.0} Hz, wire limit {sw_limit:.0} Hz ({:.1} %), median of {} runs",
        100.0 * sw_rate / sw_limit,
        rates.len()
    );

    // 2. Sync Write + Sync Read of current, velocity and position every cycle.
    let cycle = sw + dynamixel::sync_read_len(SERVOS) + SERVOS * dynamixel::status_len(10);
    let cycle_limit = 1.0 / dynamixel::wire_time(cycle, BAUD).as_secs_f64();
    let mut rates = Vec::new();
    let mut partial = 0;
    for _ in 0..5 {
        let server = serve();
        let mut dxl = Dynamixel::open(&server.path(), BAUD, SERVOS, Timing::default())?;
        dxl.start(&setups())?;
        let n = 300;
        let t = Instant::now();
        let mut complete = 0;
        for _ in 0..n {
            dxl.write_goals(&[2048; SERVOS])?;
            if dxl.read_feedback()? == SERVOS {
                complete += 1;
            }
        }
        rates.push(complete as f64 / t.elapsed().as_secs_f64());
        partial += n - complete;
    }
    let fb_rate = median(&mut rates);
    println!(
        "  sync write + sync read ({cycle} B/cycle): achieved {fb_rate:.0} complete cycles/s, wire limit {cycle_limit:.0} Hz ({:.1} %); {partial} of 1500 reads missed a reply (the emulator thread is not real-time: a loaded machine delays its replies past the deadline)",
        100.0 * fb_rate / cycle_limit
    );

    // 3. The bus thread's CPU at 100 Hz with feedback every tick, for 3 s.
    let server = serve();
    let mut dxl = Dynamixel::open(&server.path(), BAUD, SERVOS, Timing::default())?;
    dxl.start(&setups())?;
    let period = Duration::from_millis(10);
    let ticks = 300u32;
    let start = Instant::now();
    let cpu0 = thread_cpu();
    for k in 1..=ticks {
        dxl.write_goals(&[2048; SERVOS])?;
        dxl.read_feedback()?;
        let deadline = start + period * k;
        if let Some(d) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    let cpu = (thread_cpu() - cpu0).as_secs_f64();
    let wall = start.elapsed().as_secs_f64();
    println!(
        "  bus thread at 100 Hz with feedback every tick: {:.1} % of a core ({ticks} ticks)",
        100.0 * cpu / wall
    );
    Ok(())
}
