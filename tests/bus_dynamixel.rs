//! The Dynamixel backend (dynamixel2 underneath) against animatron-sim's
//! emulator over a real pseudo-terminal: the same bytes a U2D2 would carry.
//! Nothing here asserts real-clock timing (shared machine); the figures are
//! printed for the note and measured properly in `animatron bench bus`.

use std::time::{Duration, Instant};

use animatron::bus::dynamixel::{Dynamixel, ServoSetup, Timing};
use animatron_sim::{Clock, DxlBus, Fault, FaultKind, Model, PtyServer};

fn serve(ids: impl Iterator<Item = u8>) -> PtyServer<DxlBus> {
    let mut bus = DxlBus::new(1_000_000);
    for id in ids {
        // Each servo starts somewhere else, as a real head at power-on.
        bus.add(Model::Xm430W350, id, 1000 + 40 * id as i32);
    }
    PtyServer::start(bus, None).expect("pty")
}

fn setup(id: u8) -> ServoSetup {
    ServoSetup {
        id,
        model: Some(1020),
        min: 500,
        max: 3500,
        profile_velocity: 200,
        profile_acceleration: 50,
    }
}

#[test]
fn start_holds_every_servo_where_it_is_then_sync_write_moves_them() {
    let server = serve(1..=24);
    let mut dxl = Dynamixel::open(&server.path(), 1_000_000, 24, Timing::default()).unwrap();
    let servos: Vec<ServoSetup> = (1..=24).map(setup).collect();
    let (found, missing) = dxl.start(&servos).unwrap();
    assert_eq!(found.len(), 24);
    assert!(found.iter().all(|f| f.model == 1020));
    assert!(missing.is_empty());
    {
        let bus = server.device().lock().unwrap();
        for id in 1..=24u8 {
            let s = bus.state(id).unwrap();
            // Torque on with goal = present: no snap at start.
            assert!(s.torque, "servo {id} torque");
            assert_eq!(s.goal, 1000 + 40 * id as i32, "servo {id} goal");
            let servo = bus.servo(id).unwrap();
            assert_eq!(servo.get(9), 0, "return delay time");
            assert_eq!(
                (servo.get(52), servo.get(48)),
                (500, 3500),
                "position limits"
            );
            assert_eq!((servo.get(112), servo.get(108)), (200, 50), "profile");
        }
    }
    // 24 servos in one Sync Write: beyond the crate's default 22-servo buffer.
    let goals: Vec<i32> = (1..=24).map(|id| 2000 + id).collect();
    dxl.write_goals(&goals).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let bus = server.device().lock().unwrap();
    for id in 1..=24u8 {
        assert_eq!(bus.state(id).unwrap().goal, 2000 + id as i32);
    }
}

#[test]
fn a_missing_servo_does_not_lose_the_others_and_does_not_stall() {
    // The rig has 12 servos; id 5 is not on the bus.
    let server = serve((1..=12).filter(|&id| id != 5));
    let mut dxl = Dynamixel::open(&server.path(), 1_000_000, 12, Timing::default()).unwrap();
    let servos: Vec<ServoSetup> = (1..=12).map(setup).collect();
    let (found, missing) = dxl.start(&servos).unwrap();
    assert_eq!(found.len(), 11);
    assert_eq!(missing, [5]);
    let t = Instant::now();
    let answered = dxl.read_feedback().unwrap();
    let took = t.elapsed();
    assert_eq!(answered, 11);
    for (i, id) in (1..=12u8).enumerate() {
        let fb = dxl.feedback(i);
        if id == 5 {
            assert_eq!(fb, None);
        } else {
            // Servos after the missing one still report their own positions.
            assert_eq!(fb.unwrap().position, 1000 + 40 * id as i32, "servo {id}");
        }
    }
    eprintln!(
        "sync read of 11 present + 1 missing took {took:?} (dynamixel2's own wait would be 34 ms)"
    );
}

#[test]
fn a_servo_that_goes_silent_leaves_the_read_list_and_comes_back() {
    let server = serve(1..=4);
    let mut dxl = Dynamixel::open(&server.path(), 1_000_000, 4, Timing::default()).unwrap();
    let servos: Vec<ServoSetup> = (1..=4).map(setup).collect();
    dxl.start(&servos).unwrap();
    let now = server.clock().now();
    let mute_for = 400_000_000; // 0.4 s of the server's clock
    server.device().lock().unwrap().faults.push(Fault::new(
        Some(3),
        now,
        now + mute_for,
        FaultKind::Mute,
    ));
    for _ in 0..3 {
        assert_eq!(dxl.read_feedback().unwrap(), 3);
    }
    assert_eq!(dxl.misses(2), 3);
    // Out of the list: the next read asks only the three that answer.
    assert_eq!(dxl.read_feedback().unwrap(), 3);
    assert_eq!(dxl.probe_missing(), 0);
    std::thread::sleep(Duration::from_millis(450));
    assert_eq!(dxl.probe_missing(), 1);
    assert_eq!(dxl.read_feedback().unwrap(), 4);
}

#[test]
fn hardware_error_is_read_with_its_bits() {
    let server = serve(1..=2);
    let mut dxl = Dynamixel::open(&server.path(), 1_000_000, 2, Timing::default()).unwrap();
    dxl.start(&[setup(1), setup(2)]).unwrap();
    let now = server.clock().now();
    server.device().lock().unwrap().faults.push(Fault::new(
        Some(2),
        now,
        u64::MAX,
        FaultKind::HardwareError(0b10_0000),
    ));
    std::thread::sleep(Duration::from_millis(20));
    dxl.read_feedback().unwrap();
    dxl.read_hardware_errors();
    assert_eq!(dxl.hardware_error(0), 0);
    assert_eq!(dxl.hardware_error(1), 0b10_0000);
    assert_eq!(
        animatron::bus::dynamixel::hardware_error_names(dxl.hardware_error(1)).collect::<Vec<_>>(),
        ["overload"]
    );
}
