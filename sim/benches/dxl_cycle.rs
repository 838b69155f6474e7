//! Dynamixel emulator cost and pty pacing.
//!
//! `cargo bench -p animatron-sim --bench dxl_cycle` prints two real-clock measurements first (nothing
//! is asserted; the machine is shared), then runs criterion on the emulator alone:
//! - pacing: 32 servos at 4 Mbaud served on a pty, a client doing sync write + sync read cycles;
//!   the server's lateness per reply write against the wire model, its CPU use and the cycle rate
//!   (which the wire, not the emulator, limits: one cycle is about 1.75 ms of bytes at 4 Mbaud);
//! - capacity: the same cycle handled in process on the simulated clock, i.e. the emulator's CPU
//!   cost per cycle without any waiting.

use animatron_sim::dxl::packet::{decode_status, encode_instruction, inst};
use animatron_sim::dxl::table::addr;
use animatron_sim::pty::{PtyOptions, read_exact_timeout};
use animatron_sim::wire::Device;
use animatron_sim::{DxlBus, Model, PtyServer};
use criterion::{Criterion, criterion_group};
use std::io::Write;
use std::time::{Duration, Instant};

const N: u8 = 32;
const BAUD: u32 = 4_000_000;

fn bus() -> DxlBus {
    let mut b = DxlBus::new(BAUD);
    for id in 1..=N {
        let s = b.add(Model::Xm430W350, id, 2048);
        s.set(addr::RETURN_DELAY, 0);
        s.set(addr::TORQUE_ENABLE, 1);
    }
    b
}

fn sync_write(k: u32) -> Vec<u8> {
    let mut p = vec![116, 0, 4, 0];
    for id in 1..=N {
        p.push(id);
        p.extend_from_slice(&(2000 + (k % 100) + u32::from(id)).to_le_bytes());
    }
    encode_instruction(0xFE, inst::SYNC_WRITE, &p)
}

fn sync_read() -> Vec<u8> {
    let mut p = vec![132, 0, 4, 0];
    p.extend(1..=N);
    encode_instruction(0xFE, inst::SYNC_READ, &p)
}

fn percentile(v: &mut [u64], p: f64) -> u64 {
    if v.is_empty() {
        return 0;
    }
    v.sort_unstable();
    v[((v.len() - 1) as f64 * p) as usize]
}

fn pacing(opts: PtyOptions) {
    let server = PtyServer::start_with(bus(), None, opts).expect("pty");
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(server.path())
        .expect("open");
    let read = sync_read();
    let reply_len = usize::from(N) * 15;
    let cycles = 2000u32;
    let t0 = Instant::now();
    for k in 0..cycles {
        f.write_all(&sync_write(k)).unwrap();
        f.write_all(&read).unwrap();
        let got = read_exact_timeout(&mut f, reply_len, Duration::from_secs(2)).expect("replies");
        debug_assert!(decode_status(&got).is_some());
    }
    let wall = t0.elapsed();
    let st = server.stats();
    server.stop().unwrap();
    let mut e = st.pacing_error.clone();
    let (p50, p99, max) = (
        percentile(&mut e, 0.5),
        percentile(&mut e, 0.99),
        percentile(&mut e, 1.0),
    );
    println!(
        "pty pacing (spin {:?}, coalesce {:?}), {N} servos at {BAUD} baud, {cycles} sync write + sync read cycles: {:.0} cycles/s \
         (wire-limited), reply pacing error p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs over {} writes, \
         server thread CPU {:.1}% of one core",
        opts.spin,
        opts.coalesce,
        f64::from(cycles) / wall.as_secs_f64(),
        p50 as f64 / 1e3,
        p99 as f64 / 1e3,
        max as f64 / 1e3,
        e.len(),
        100.0 * st.cpu_ns as f64 / wall.as_nanos() as f64
    );
}

fn capacity() {
    let mut b = bus();
    let read = sync_read();
    let mut out = Vec::new();
    let cycles = 20_000u32;
    let mut now = 0u64;
    let t0 = Instant::now();
    for k in 0..cycles {
        out.clear();
        b.receive(now, &sync_write(k), &mut out);
        b.receive(now + 500_000, &read, &mut out);
        now += 2_000_000;
    }
    let per = t0.elapsed().as_secs_f64() / f64::from(cycles);
    println!(
        "emulator alone, {N} servos: {:.1} µs CPU per sync write + sync read cycle = {:.0} cycles/s on one core; \
         1000 cycles/s would use {:.1}% of a core",
        per * 1e6,
        1.0 / per,
        per * 1000.0 * 100.0
    );
}

fn bench(c: &mut Criterion) {
    let mut b = bus();
    let read = sync_read();
    let w = sync_write(1);
    let mut out = Vec::new();
    let mut now = 0u64;
    c.bench_function("dxl 32 servos: sync write + sync read", |bench| {
        bench.iter(|| {
            out.clear();
            b.receive(now, &w, &mut out);
            b.receive(now + 500_000, &read, &mut out);
            now += 2_000_000;
            out.len()
        })
    });
}

criterion_group!(benches, bench);

fn main() {
    pacing(PtyOptions::default());
    pacing(PtyOptions {
        spin: Duration::from_micros(20),
        coalesce: Duration::from_micros(200),
    });
    capacity();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
