//! The tick allocates nothing: a counting global allocator watches 1000
//! ticks of the reference rig (sample, map, safety, Protocol 2.0 encode and
//! decode) after start-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use animatron::bus::memory::CannedDxlLink as CannedLink;
use animatron::bus::memory::MemoryBus;
use animatron::bus::protocol2::DxlBackend;
use animatron::control::clock::SimClock;
use animatron::control::{BusLoop, Input, RunControl, RunOptions, Sampler, Step, Timeline};
use animatron::mpeg4::file::read_fap;
use animatron::rig::Rig;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn count_ticks<B: animatron::bus::Bus>(lp: &mut BusLoop<B, SimClock>, n: usize) -> u64 {
    for _ in 0..5 {
        lp.tick();
    }
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..n {
        assert_eq!(lp.tick(), Step::Continue);
    }
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn ticks_allocate_nothing() {
    let rig = Rig::load("config/rigs/reference-head.toml".as_ref()).unwrap();
    let mut seq = read_fap("tests/data/play-smile.fap".as_ref())
        .unwrap()
        .sequence;
    // Long enough for 1000 ticks at 100 Hz.
    let frames = seq.frames.clone();
    for rep in 1..3u32 {
        for f in &frames {
            let mut g = f.clone();
            g.number += rep * 125;
            seq.frames.push(g);
        }
    }
    let sampler = Arc::new(Sampler::new(&Timeline::from_fap(seq), &rig.params));
    let opts = RunOptions::default();

    // The whole tick with the Protocol 2.0 backend, series recording on.
    let ids: Vec<u8> = rig.bus_channels(0).map(|c| c.id as u8).collect();
    let backend = DxlBackend::new(CannedLink::new(&ids, 2048));
    let mut lp = BusLoop::new(
        &rig,
        0,
        backend,
        SimClock::new(),
        Input::Timeline(sampler.clone()),
        RunControl::new(),
        &opts,
    );
    lp.start().unwrap();
    assert_eq!(
        count_ticks(&mut lp, 1000),
        0,
        "allocations in 1000 ticks with the Dynamixel encoder"
    );
    let (bus, chans) = lp.finish(&rig);
    // The canned replies were decoded: no errors, every servo tracked.
    assert_eq!((bus.read_errors, bus.write_errors), (0, 0));
    assert!(chans.iter().all(|(_, c)| c.tracking_rms.is_finite()));

    // And with the in-memory bus on the other bus.
    let mut lp = BusLoop::new(
        &rig,
        1,
        MemoryBus::new(vec![2048.0; 3]),
        SimClock::new(),
        Input::Timeline(sampler),
        RunControl::new(),
        &opts,
    );
    lp.start().unwrap();
    assert_eq!(count_ticks(&mut lp, 1000), 0);
}
