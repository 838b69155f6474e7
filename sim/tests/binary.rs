//! The `animatron-sim` binary: serves a device list on a pty symlink, stops on SIGTERM, cleans up.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn link_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("animatron-sim-test-{}-{name}", std::process::id()))
}

#[test]
fn dynamixel_binary_serves_and_cleans_up() {
    let link = link_path("dxl");
    let rig = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/head.toml");
    let child = Command::new(env!("CARGO_BIN_EXE_animatron-sim"))
        .args(["dynamixel", "--rig", rig, "--link"])
        .arg(&link)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = KillOnDrop(Some(child));
    let t0 = Instant::now();
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "no symlink appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let port = dynamixel2::serial2::SerialPort::open(&link, 1_000_000).unwrap();
    let mut c = dynamixel2::Bus::new(port).unwrap();
    c.set_baud_rate(1_000_000).unwrap();
    assert_eq!(c.ping(1).unwrap().data.model, 1200);
    drop(c);
    // SAFETY: signalling our own child by its pid.
    unsafe { libc::kill(child.0.as_ref().unwrap().id() as i32, libc::SIGTERM) };
    let status = child.0.take().unwrap().wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "symlink left behind"
    );
}

#[test]
fn maestro_binary_answers_get_errors() {
    use std::io::Write;
    let link = link_path("maestro");
    let rig = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/head.toml");
    let child = Command::new(env!("CARGO_BIN_EXE_animatron-sim"))
        .args(["maestro", "--rig", rig, "--link"])
        .arg(&link)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = KillOnDrop(Some(child));
    let t0 = Instant::now();
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "no symlink appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut f = {
        use std::os::unix::fs::OpenOptionsExt;
        std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&link)
            .unwrap()
    };
    // Channel 0 starts at its home (6000 in head.toml): Get Position, then Get Errors.
    f.write_all(&[0x90, 0x00, 0xA1]).unwrap();
    let got = animatron_sim::pty::read_exact_timeout(&mut f, 4, Duration::from_secs(2)).unwrap();
    assert_eq!(got, [0x70, 0x17, 0, 0]);
    drop(f);
    // SAFETY: signalling our own child by its pid.
    unsafe { libc::kill(child.0.as_ref().unwrap().id() as i32, libc::SIGTERM) };
    assert!(child.0.take().unwrap().wait().unwrap().success());
    assert!(std::fs::symlink_metadata(&link).is_err());
}

#[test]
fn bad_arguments_explain_themselves() {
    let out = Command::new(env!("CARGO_BIN_EXE_animatron-sim"))
        .args(["dynamixel", "--rig"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rig needs a value"));
    let out = Command::new(env!("CARGO_BIN_EXE_animatron-sim"))
        .args([
            "dynamixel",
            "--rig",
            "/nonexistent.toml",
            "--link",
            "/tmp/x",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.toml"));
}

/// Kills the server if the test fails before stopping it (else it would hold the harness's pipes).
struct KillOnDrop(Option<std::process::Child>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn the_rig_files_of_the_project_name_the_devices_to_emulate() {
    use animatron_sim::DeviceList;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/rigs/");
    // The reference head: its first Dynamixel bus is the face, 21 servos,
    // resting at neutral (0° = 2048 ticks).
    let head =
        DeviceList::load(std::path::Path::new(&format!("{dir}reference-head.toml"))).unwrap();
    let dxl = head.dynamixel.as_ref().unwrap();
    assert_eq!((dxl.baud, dxl.servo.len()), (1_000_000, 21));
    assert!(dxl.servo.iter().all(|s| s.position == 2048));
    // The hobby face: twelve channels 0..=11 need a Mini 12.
    let face = DeviceList::load(std::path::Path::new(&format!("{dir}maestro-face.toml"))).unwrap();
    assert_eq!(face.maestro.as_ref().unwrap().model, "mini12");
    // The neck: three RMD motors at 1 Mbit/s.
    let neck = DeviceList::load(std::path::Path::new(&format!("{dir}rmd-neck.toml"))).unwrap();
    let rmd = neck.rmd.as_ref().unwrap();
    assert_eq!((rmd.bitrate, rmd.motor.len()), (1_000_000, 3));
}
