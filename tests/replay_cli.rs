//! `play --record` then `animatron replay`: a recorded session reruns with no
//! divergence, and a change is caught at the request and byte where it is.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const RIG: &str = "config/rigs/reference-head.toml";
const FAP: &str = "tests/data/play-smile.fap";

fn animatron(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run animatron")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("animatron-replay-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn record(d: &Path, extra: &[&str]) -> PathBuf {
    let cap = d.join("s.cap");
    let mut args = vec![
        "play",
        FAP,
        "--rig",
        RIG,
        "--bus",
        "sim",
        "--record",
        cap.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = animatron(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    cap
}

#[test]
fn a_simulated_clock_session_replays_with_no_divergence() {
    let d = dir("sim");
    let cap = record(&d, &["--sim-clock"]);
    let o = animatron(&["replay", cap.to_str().unwrap(), "--rig", RIG]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("bus `face`: no divergence: all "), "{out}");
    assert!(out.contains("bus `neck`: no divergence: all "), "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// The reference head's neck alone: three servos on a 1 Mbaud bus take
/// about 1 ms of each 10 ms tick, so even a loaded machine never skips a
/// tick (a skipped tick samples the input at another time, and a replay of
/// it would rightly diverge).
const NECK: &str = r#"
name = "neck"
[face]
es0 = 63.0
irisd0 = 11.7
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0
[[bus]]
name = "neck"
kind = "dynamixel"
port = "/dev/ttyUSB1"
baud = 1000000
rate_hz = 100
model = "XM430-W350"
[[channel]]
name = "neck_pan"
bus = "neck"
id = 1
source = { fap = "head_yaw", per_deg = 1.0 }
min = -60.0
max = 60.0
neutral = 0.0
max_velocity = 120.0
max_acceleration = 600.0
[[channel]]
name = "neck_tilt"
bus = "neck"
id = 2
source = { fap = "head_pitch", per_deg = 1.0 }
min = -25.0
max = 25.0
neutral = 0.0
max_velocity = 90.0
max_acceleration = 500.0
"#;

#[test]
fn a_real_clock_session_over_ptys_replays_with_no_divergence() {
    // Recorded through the dynamixel2 backend against the emulator on a pty;
    // replayed through the same backend against the replayer on a pty.
    let d = dir("real");
    let rig = d.join("neck.toml");
    std::fs::write(&rig, NECK).unwrap();
    let fap = d.join("greeting.fap");
    let o = animatron(&[
        "synth",
        "examples/greeting.xml",
        "-o",
        fap.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let cap = d.join("n.cap");
    let o = animatron(&[
        "play",
        fap.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "--bus",
        "sim",
        "--record",
        cap.to_str().unwrap(),
        "--duration",
        "1.0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = animatron(&[
        "replay",
        cap.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("bus `neck`: no divergence: all "), "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_changed_request_is_reported_at_its_request_and_offset() {
    let d = dir("changed");
    let cap = record(&d, &["--sim-clock"]);
    let face = d.join("s.face.cap");
    let text = std::fs::read_to_string(&face).unwrap();
    // Change byte 9 of the 200th request line in the file (the client will
    // still send the original), and work out where that byte sits: in the
    // stream of request bytes, the lengths of the 199 lines before it plus 9;
    // as a request, consecutive request lines are one request (a Sync Write
    // and the Sync Read after it reach the device as one exchange), so its
    // index counts runs of request lines.
    let mut offset = 0;
    let mut seen = 0;
    let mut runs = 0;
    let mut last_was_request = false;
    let mut lines: Vec<String> = Vec::new();
    let mut target = None;
    let mut request = 0;
    for l in text.lines() {
        let mut line = l.to_string();
        let is_request = l.contains(" > ");
        let is_reply = l.contains(" < ");
        if is_request && !last_was_request {
            runs += 1;
        }
        if is_request || is_reply {
            last_was_request = is_request;
        }
        if let Some((t, hex)) = l.split_once(" > ") {
            let hex: String = hex.split_whitespace().collect();
            if seen == 199 {
                request = runs - 1;
                let mut bytes = hex.clone().into_bytes();
                // Flip one hex digit of byte 9.
                bytes[18] = if bytes[18] == b'0' { b'1' } else { b'0' };
                line = format!("{t} > {}", String::from_utf8(bytes).unwrap());
                target = Some(offset + 9);
            } else if target.is_none() {
                offset += hex.len() / 2;
            }
            seen += 1;
        }
        lines.push(line);
    }
    std::fs::write(&face, lines.join("\n") + "\n").unwrap();
    let o = animatron(&["replay", cap.to_str().unwrap(), "--rig", RIG]);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    let want = format!(
        "request #{request} (byte offset {} in the request stream)",
        target.unwrap()
    );
    assert!(out.contains(&want), "want `{want}` in:\n{out}");
    assert!(out.contains("bus `neck`: no divergence"), "{out}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("the session no longer matches its capture")
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_different_input_is_caught() {
    let d = dir("input");
    let cap = record(&d, &["--sim-clock"]);
    let other = d.join("angry.fap");
    let o = animatron(&["synth", "--emotion", "angry", "-o", other.to_str().unwrap()]);
    assert!(o.status.success());
    let o = animatron(&[
        "replay",
        cap.to_str().unwrap(),
        "--rig",
        RIG,
        "--input",
        other.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("bus `face`: diverged at t="), "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}
