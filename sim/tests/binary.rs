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
