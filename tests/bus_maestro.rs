//! The Maestro backend (serialport underneath) against animatron-sim's Maestro
//! emulator over a real pseudo-terminal.

use std::time::Duration;

use animatron::bus::maestro::{
    Board, ChannelSetup, Framing, Maestro, acceleration_units, speed_units,
};
use animatron_sim::PtyServer;
use animatron_sim::maestro::{Maestro as SimMaestro, MaestroModel};

fn serve(model: MaestroModel, device: u8) -> PtyServer<SimMaestro> {
    PtyServer::start(SimMaestro::new(model, 115_200, device, &[6000; 24]), None).expect("pty")
}

#[test]
fn limits_are_set_before_the_first_target_and_targets_arrive() {
    let server = serve(MaestroModel::Mini12, 12);
    let path = server.path();
    let mut m = Maestro::open(
        path.to_str().unwrap(),
        115_200,
        Board::Mini12,
        Framing::Compact,
    )
    .unwrap();
    // 4000 µs/s and 20000 µs/s² as the board's units: 160 and 64.
    let setup: Vec<ChannelSetup> = (0..12u8)
        .map(|c| ChannelSetup {
            channel: c,
            speed: speed_units(4000.0),
            acceleration: acceleration_units(20_000.0),
        })
        .collect();
    assert_eq!((setup[0].speed, setup[0].acceleration), (160, 64));
    assert_eq!(m.start(&setup).unwrap(), 0);
    // Channels 0..12 are consecutive: one Set Multiple Targets.
    let targets: Vec<u16> = (0..12).map(|c| 6000 + 40 * c).collect();
    m.write_targets(&targets).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    {
        let board = server.device().lock().unwrap();
        for c in 0..12usize {
            assert_eq!(
                board.state(c).unwrap().target,
                6000 + 40 * c as u16,
                "channel {c}"
            );
        }
    }
    // The board reports the commanded pulse as it ramps at 160 units = 4 µs/ms;
    // 440 quarter-µs (channel 11) takes about 27.5 ms at that speed, less the
    // acceleration ramp: after 30 ms it is on its way but the ramp shows.
    let p = m.position(11).unwrap();
    assert!((6000..=6440).contains(&p), "{p}");
    assert_eq!(m.errors().unwrap(), 0);
}

#[test]
fn pololu_protocol_with_a_device_number_on_a_micro() {
    let server = serve(MaestroModel::Micro6, 7);
    let path = server.path();
    let mut m = Maestro::open(
        path.to_str().unwrap(),
        115_200,
        Board::Micro6,
        Framing::Pololu { device: 7 },
    )
    .unwrap();
    let setup: Vec<ChannelSetup> = [0u8, 2, 5]
        .iter()
        .map(|&c| ChannelSetup {
            channel: c,
            speed: 0,
            acceleration: 0,
        })
        .collect();
    m.start(&setup).unwrap();
    // No Set Multiple Targets on a Micro: three Set Target commands.
    m.write_targets(&[5000, 7000, 8000]).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    let board = server.device().lock().unwrap();
    assert_eq!(board.state(0).unwrap().target, 5000);
    assert_eq!(board.state(2).unwrap().target, 7000);
    assert_eq!(board.state(5).unwrap().target, 8000);
    assert_eq!(board.state(1).unwrap().target, 6000);
}
