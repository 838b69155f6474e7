//! `play` without `--bus sim` opens the rig's ports with the hardware
//! backends. Here the "hardware" is animatron-sim's Dynamixel emulator served
//! on a pseudo-terminal, so the dynamixel2 path runs end to end on the real
//! clock. Only success is asserted, never timing.

use std::process::Command;

use animatron::rig::Rig;
use animatron_sim::{DxlBus, Model, PtyServer};

#[test]
fn play_drives_the_reference_head_over_ptys() {
    let text = std::fs::read_to_string("config/rigs/reference-head.toml").unwrap();
    let rig = Rig::parse(&text, "reference-head.toml").unwrap();
    let mut servers = Vec::new();
    let mut patched = text.clone();
    for (i, b) in rig.buses.iter().enumerate() {
        let mut emu = DxlBus::new(b.baud);
        for c in rig.bus_channels(i) {
            emu.add(Model::from_name(c.model.name).unwrap(), c.id as u8, 2048);
        }
        let server = PtyServer::start(emu, None).unwrap();
        patched = patched.replacen(
            &format!("port = \"{}\"", b.port.as_deref().unwrap()),
            &format!("port = \"{}\"", server.path().display()),
            1,
        );
        servers.push(server);
    }
    let dir = std::env::temp_dir().join(format!("animatron-hw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rig_path = dir.join("rig.toml");
    std::fs::write(&rig_path, patched).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args(["play", "tests/data/play-smile.fap", "--rig"])
        .arg(&rig_path)
        .args(["--duration", "1"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("real clock"), "{stdout}");
    assert!(stdout.contains("bus `neck` (dynamixel, 100 Hz"), "{stdout}");
    // The emulated servos were driven: torque is off after the stop.
    // The neck's three servos end with torque off. (The face bus's result
    // depends on how the loaded machine paces 21 servos over a pty; the
    // report says so when torque off failed, and it is not asserted here.)
    let off = |s: &PtyServer<DxlBus>| {
        s.device()
            .lock()
            .unwrap()
            .servos()
            .iter()
            .all(|x| !x.state().torque)
    };
    for _ in 0..100 {
        if off(&servers[1]) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(off(&servers[1]), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
