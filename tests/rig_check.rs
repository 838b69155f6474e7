//! `animatron check`: the example rigs pass, and each kind of mistake a user
//! makes in a rig file is rejected with a message that says where and what.

use std::process::Command;

use animatron::rig::Rig;

const BASE: &str = r#"name = "t"
[face]
es0 = 63.0
irisd0 = 11.7
ens0 = 45.0
mns0 = 20.0
mw0 = 50.0

[[bus]]
name = "head"
kind = "dynamixel"
port = "/dev/ttyUSB0"
baud = 1000000
rate_hz = 100

[[channel]]
name = "jaw"
bus = "head"
id = 1
source = { fap = "open_jaw", table = [[0, 0.0], [500, 10.0], [1000, 25.0]] }
min = -5.0
max = 30.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0

[[channel]]
name = "brow"
bus = "head"
id = 2
source = { fap = "raise_l_i_eyebrow", per_mm = 2.0 }
min = -20.0
max = 20.0
neutral = 0.0
max_velocity = 200.0
max_acceleration = 2000.0
"#;

fn edit(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "test edit `{from}` does not apply");
    BASE.replacen(from, to, 1)
}

#[test]
fn base_rig_is_valid() {
    let rig = Rig::parse(BASE, "t.toml").unwrap();
    assert_eq!(rig.channels.len(), 2);
}

#[test]
fn each_bad_rig_is_rejected_with_its_message() {
    let many: String = (3..=60)
        .map(|i| {
            format!(
                "\n[[channel]]\nname = \"c{i}\"\nbus = \"head\"\nid = {i}\nsource = {{ fap = \"open_jaw\", gain = 0.01 }}\nmin = -5.0\nmax = 5.0\nneutral = 0.0\nmax_velocity = 100.0\nmax_acceleration = 1000.0\n"
            )
        })
        .collect();
    let too_many = format!("{BASE}{many}");
    // (what the user got wrong, the rig text, the expected file:line:col and message)
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown parameter, with the nearest names",
            edit("fap = \"raise_l_i_eyebrow\"", "fap = \"raise_l_i_eyebrw\""),
            "t.toml:31:18: channel `brow`: unknown FAP `raise_l_i_eyebrw`; nearest: `raise_l_i_eyebrow`",
        ),
        (
            "min above max",
            edit("min = -20.0", "min = 25.0"),
            "t.toml:32:7: channel `brow`: min 25 deg is greater than max 20 deg",
        ),
        (
            "neutral outside the limits",
            edit(
                "neutral = 0.0\nmax_velocity = 200.0\nmax_acceleration = 2000.0\n\n",
                "neutral = 40.0\nmax_velocity = 200.0\nmax_acceleration = 2000.0\n\n",
            ),
            "t.toml:23:11: channel `jaw`: neutral 40 deg is outside the limits -5..=30 deg",
        ),
        (
            "a calibration table that is not monotone",
            edit("[500, 10.0], [1000, 25.0]", "[500, 10.0], [400, 25.0]"),
            "t.toml:20:62: channel `jaw`: table is not monotone: parameter 400 follows 500",
        ),
        (
            "a table whose positions turn back",
            edit("[500, 10.0], [1000, 25.0]", "[500, 10.0], [1000, 5.0]"),
            "t.toml:20:62: channel `jaw`: table is not monotone: its positions go up and then down",
        ),
        (
            "two channels on the same device",
            edit("id = 2", "id = 1"),
            "t.toml:30:6: channel `brow`: device 1 on bus `head` is already driven by channel `jaw` (t.toml:19:6)",
        ),
        (
            "a velocity the servo cannot reach",
            edit(
                "max_velocity = 200.0\nmax_acceleration = 2000.0\n\n",
                "max_velocity = 900.0\nmax_acceleration = 2000.0\n\n",
            ),
            "t.toml:24:16: channel `jaw`: max_velocity 900 deg/s is 900°/s, faster than the XL330-M288 can turn (618°/s",
        ),
        (
            "a control rate the baud cannot carry",
            edit("baud = 1000000", "baud = 57600"),
            "t.toml:10:8: bus `head`: 2 channels at 100 Hz need 12.15 ms per tick (40 bytes out, 30 back) at 57600 baud, more than the 10.00 ms period",
        ),
        (
            "too many servos for the rate",
            too_many,
            "t.toml:10:8: bus `head`: 60 channels at 100 Hz need 12.88 ms per tick (388 bytes out, 900 back)",
        ),
        (
            "a misspelt key",
            edit(
                "max_acceleration = 2000.0\n\n",
                "max_acceleraton = 2000.0\n\n",
            ),
            "t.toml:25:1: unknown field `max_acceleraton`",
        ),
        (
            "a bus that does not exist",
            edit("bus = \"head\"\nid = 2", "bus = \"haed\"\nid = 2"),
            "t.toml:29:7: channel `brow`: unknown bus `haed`; did you mean `head`?",
        ),
        (
            "an unknown bus kind",
            edit("kind = \"dynamixel\"", "kind = \"dynamxel\""),
            "t.toml:11:8: unknown bus kind `dynamxel`; did you mean `dynamixel`?",
        ),
        (
            "per_mm on an angle",
            edit(
                "fap = \"raise_l_i_eyebrow\", per_mm = 2.0",
                "fap = \"head_yaw\", per_mm = 2.0",
            ),
            "t.toml:31:39: channel `brow`: `head_yaw` is an angle; use `per_deg`, not `per_mm`",
        ),
        (
            "a limit the device cannot take",
            edit("max = 20.0", "max = 200.0"),
            "t.toml:33:7: channel `brow`: max 200 deg is 4324 tick, outside what the device takes (0..=4095)",
        ),
    ];
    for (what, text, want) in cases {
        let err = Rig::parse(&text, "t.toml").expect_err(what).to_string();
        assert!(err.contains(want), "{what}:\n  want: {want}\n  got:  {err}");
    }
}

#[test]
fn check_accepts_the_example_rigs() {
    for rig in ["reference-head", "maestro-face", "rmd-neck"] {
        let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
            .args(["check", &format!("config/rigs/{rig}.toml")])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{rig}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(&format!("rig `{rig}`")), "{stdout}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args(["check", "config/rigs/reference-head.toml"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("24 channels on 2 buses"), "{stdout}");
}

#[test]
fn check_fails_with_the_location_on_a_bad_rig() {
    let dir = std::env::temp_dir().join(format!("animatron-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, edit("min = -20.0", "min = 25.0")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_animatron"))
        .args(["check", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad.toml:32:7: channel `brow`: min 25 deg"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
