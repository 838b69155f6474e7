//! The device list file: which emulated devices sit on a link. The binary's `--rig FILE` takes either
//! an animatron rig file (its buses and channels say which devices to emulate, see
//! [`DeviceList::from_rig`]) or this smaller list, which also scripts faults.
//!
//! Read by the `animatron-sim` binary (`--rig FILE`) and by tests; it builds the emulators that the
//! transports then serve. TOML, one section per protocol, every field but ids and models optional:
//!
//! ```toml
//! [dynamixel]
//! baud = 1000000            # line rate; default 1000000
//! return_delay = 0          # Return Delay Time for every servo, in 2 µs units; default 250 (factory)
//!
//! [[dynamixel.servo]]
//! id = 1
//! model = "XM430-W350"      # or "XL330-M288", "XL430-W250", or the model number
//! position = 2048           # initial shaft position in ticks; default 2048
//!
//! [maestro]
//! model = "mini12"          # "micro6", "mini12", "mini18", "mini24"
//! baud = 115200
//! device_number = 12        # for the Pololu protocol; default 12
//! home = [6000, 0]          # per-channel power-up/home target in quarter-µs; 0 or missing = off
//!
//! [rmd]
//! bitrate = 1000000         # CAN bit rate (the SLCAN adapter's S setting may change it)
//! serial_baud = 115200      # the SLCAN adapter's serial side
//!
//! [[rmd.motor]]
//! id = 1                    # 1..32: request 0x140+id, reply 0x240+id
//! angle = 0                 # initial multi-turn angle in 0.01°
//!
//! [[fault]]                 # scripted faults, times from the start of serving
//! id = 3                    # device id; missing = all
//! kind = "drop"             # drop, corrupt, delay, mute, unplug, hardware_error, brown_out
//! from_ms = 1000
//! until_ms = 2000           # missing = forever
//! count = 1                 # only the first N replies in the window
//! # delay_ms = 50 (delay), offset = 5 / xor = 1 (corrupt), bits = 0x20 (hardware_error)
//! ```

use crate::dxl::{DxlBus, Model};
use serde::Deserialize;
use std::path::Path;

/// Errors reading a device list.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("cannot read device list {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("device list {path}: {source}")]
    Toml {
        path: String,
        source: toml::de::Error,
    },
    #[error("device list {path}: {msg}")]
    Invalid { path: String, msg: String },
}

/// The whole file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceList {
    pub dynamixel: Option<DxlSection>,
    pub maestro: Option<MaestroSection>,
    pub rmd: Option<RmdSection>,
    /// Scripted faults, applied to whichever device the binary serves.
    #[serde(default)]
    pub fault: Vec<FaultEntry>,
}

/// One `[[fault]]`: times in ms from the start of serving.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEntry {
    /// Device id (servo id, Maestro device number, RMD motor id); missing = every device.
    pub id: Option<u8>,
    /// "drop", "corrupt", "delay", "mute", "unplug", "hardware_error", "brown_out".
    pub kind: String,
    #[serde(default)]
    pub from_ms: u64,
    /// Missing = until the end.
    pub until_ms: Option<u64>,
    /// Only the first N replies in the window.
    pub count: Option<u32>,
    /// For "delay": how long, ms.
    pub delay_ms: Option<u64>,
    /// For "corrupt": which byte (default 5) and the XOR mask (default 0x01).
    pub offset: Option<usize>,
    pub xor: Option<u8>,
    /// For "hardware_error": the Hardware Error Status bits (e.g. 0x20 overload).
    pub bits: Option<u8>,
}

impl FaultEntry {
    /// The fault this entry describes.
    pub fn to_fault(&self) -> Result<crate::fault::Fault, String> {
        use crate::fault::{Fault, FaultKind};
        const MS: u64 = 1_000_000;
        let kind = match self.kind.as_str() {
            "drop" => FaultKind::Drop,
            "corrupt" => FaultKind::Corrupt {
                offset: self.offset.unwrap_or(5),
                xor: self.xor.unwrap_or(1),
            },
            "delay" => {
                FaultKind::Delay(self.delay_ms.ok_or("a \"delay\" fault needs delay_ms")? * MS)
            }
            "mute" => FaultKind::Mute,
            "unplug" => FaultKind::Unplug,
            "hardware_error" => {
                FaultKind::HardwareError(self.bits.ok_or("a \"hardware_error\" fault needs bits")?)
            }
            "brown_out" => FaultKind::BrownOut,
            k => {
                return Err(format!(
                    "unknown fault kind {k:?}; expected drop, corrupt, delay, mute, unplug, hardware_error or brown_out"
                ));
            }
        };
        let id = if kind == FaultKind::Unplug {
            None
        } else {
            self.id
        };
        let until = self.until_ms.map_or(u64::MAX, |u| u.saturating_mul(MS));
        let mut f = Fault::new(id, self.from_ms.saturating_mul(MS), until, kind);
        f.count = self.count;
        Ok(f)
    }
}

/// `[dynamixel]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DxlSection {
    #[serde(default = "default_dxl_baud")]
    pub baud: u32,
    pub return_delay: Option<u8>,
    #[serde(default)]
    pub servo: Vec<DxlServo>,
}

/// One `[[dynamixel.servo]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DxlServo {
    pub id: u8,
    pub model: String,
    #[serde(default = "default_position")]
    pub position: i32,
    pub return_delay: Option<u8>,
}

/// `[maestro]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaestroSection {
    pub model: String,
    #[serde(default = "default_serial_baud")]
    pub baud: u32,
    #[serde(default = "default_device_number")]
    pub device_number: u8,
    #[serde(default)]
    pub home: Vec<u16>,
}

/// `[rmd]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RmdSection {
    #[serde(default = "default_can_bitrate")]
    pub bitrate: u32,
    #[serde(default = "default_serial_baud")]
    pub serial_baud: u32,
    #[serde(default)]
    pub motor: Vec<RmdMotor>,
}

/// One `[[rmd.motor]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RmdMotor {
    pub id: u8,
    #[serde(default)]
    pub angle: i64,
}

fn default_dxl_baud() -> u32 {
    1_000_000
}
fn default_position() -> i32 {
    2048
}
fn default_serial_baud() -> u32 {
    115_200
}
fn default_device_number() -> u8 {
    12
}
fn default_can_bitrate() -> u32 {
    1_000_000
}

impl DeviceList {
    /// Parse from TOML text; `path` only labels errors. The text may be a
    /// device list or an animatron rig file (it has `[[bus]]` tables): a
    /// rig's buses become the devices they drive, see [`DeviceList::from_rig`].
    pub fn parse(text: &str, path: &str) -> Result<Self, RigError> {
        if let Ok(v) = text.parse::<toml::Table>()
            && v.contains_key("bus")
        {
            return Self::from_rig(&v, path, None);
        }
        let list: DeviceList = toml::from_str(text).map_err(|source| RigError::Toml {
            path: path.to_string(),
            source,
        })?;
        list.validate(path)?;
        Ok(list)
    }

    /// The devices an animatron rig file drives, read from its `[[bus]]`
    /// and `[[channel]]` tables (this crate knows nothing else of the rig
    /// format): for each protocol the first bus of that kind, or the bus
    /// named `only`. Dynamixel servos rest at their channel's neutral
    /// (degrees from the 2048-tick centre, or native ticks); Maestro channels
    /// at their home or neutral pulse when the channel is in µs, else at
    /// 1500 µs; RMD motors at neutral (degrees).
    pub fn from_rig(rig: &toml::Table, path: &str, only: Option<&str>) -> Result<Self, RigError> {
        let bad = |msg: String| RigError::Invalid {
            path: path.to_string(),
            msg,
        };
        let buses = rig
            .get("bus")
            .and_then(|b| b.as_array())
            .ok_or_else(|| bad("expected [[bus]] tables".into()))?;
        let empty = Vec::new();
        let channels = rig
            .get("channel")
            .and_then(|c| c.as_array())
            .unwrap_or(&empty);
        let s = |t: &toml::Value, k: &str| t.get(k).and_then(|v| v.as_str()).map(str::to_string);
        let n = |t: &toml::Value, k: &str| {
            t.get(k)
                .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        };
        let mut list = DeviceList::default();
        for b in buses {
            let name = s(b, "name").unwrap_or_default();
            if only.is_some_and(|o| o != name) {
                continue;
            }
            let kind = s(b, "kind").unwrap_or_default();
            let bus_model = s(b, "model");
            let on_bus: Vec<&toml::Value> = channels
                .iter()
                .filter(|c| s(c, "bus").as_deref() == Some(name.as_str()))
                .collect();
            let rest = |c: &toml::Value| n(c, "neutral").unwrap_or(0.0);
            match kind.as_str() {
                "dynamixel" if list.dynamixel.is_none() => {
                    let servo = on_bus
                        .iter()
                        .map(|c| {
                            let native = s(c, "unit").as_deref() == Some("native");
                            DxlServo {
                                id: n(c, "id").unwrap_or(1.0) as u8,
                                model: s(c, "model")
                                    .or(bus_model.clone())
                                    .unwrap_or_else(|| "XL330-M288".into()),
                                position: if native {
                                    rest(c) as i32
                                } else {
                                    (2048.0 + rest(c) * 4096.0 / 360.0).round() as i32
                                },
                                return_delay: None,
                            }
                        })
                        .collect();
                    list.dynamixel = Some(DxlSection {
                        baud: n(b, "baud").map_or(1_000_000, |v| v as u32),
                        return_delay: None,
                        servo,
                    });
                }
                "maestro" if list.maestro.is_none() => {
                    let top = on_bus
                        .iter()
                        .filter_map(|c| n(c, "id"))
                        .fold(0.0f64, f64::max) as usize;
                    let model = match top {
                        0..=5 => "micro6",
                        6..=11 => "mini12",
                        12..=17 => "mini18",
                        _ => "mini24",
                    };
                    let mut home = vec![0u16; top + 1];
                    for c in &on_bus {
                        let id = n(c, "id").unwrap_or(0.0) as usize;
                        let us = if s(c, "unit").as_deref() == Some("us") {
                            n(c, "home").unwrap_or(rest(c))
                        } else {
                            1500.0
                        };
                        if let Some(h) = home.get_mut(id) {
                            *h = (us * 4.0).round().clamp(0.0, 16383.0) as u16;
                        }
                    }
                    list.maestro = Some(MaestroSection {
                        model: model.into(),
                        baud: n(b, "baud").map_or(115_200, |v| v as u32),
                        device_number: n(b, "device").map_or(12, |v| v as u8),
                        home,
                    });
                }
                "rmd-slcan" | "rmd-socketcan" if list.rmd.is_none() => {
                    list.rmd = Some(RmdSection {
                        bitrate: n(b, "bitrate").map_or(1_000_000, |v| v as u32),
                        serial_baud: if kind == "rmd-slcan" {
                            n(b, "baud").map_or(115_200, |v| v as u32)
                        } else {
                            115_200
                        },
                        motor: on_bus
                            .iter()
                            .map(|c| RmdMotor {
                                id: n(c, "id").unwrap_or(1.0) as u8,
                                angle: (rest(c) * 100.0).round() as i64,
                            })
                            .collect(),
                    });
                }
                _ => {}
            }
        }
        list.validate(path)?;
        Ok(list)
    }

    /// Read and parse a file.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: p.clone(),
            source,
        })?;
        Self::parse(&text, &p)
    }

    fn validate(&self, path: &str) -> Result<(), RigError> {
        let bad = |msg: String| {
            Err(RigError::Invalid {
                path: path.to_string(),
                msg,
            })
        };
        if let Some(d) = &self.dynamixel {
            let mut seen = std::collections::HashSet::new();
            for s in &d.servo {
                if s.id > 252 {
                    return bad(format!("dynamixel servo id {} is above 252", s.id));
                }
                if !seen.insert(s.id) {
                    return bad(format!("dynamixel servo id {} appears twice", s.id));
                }
                if Model::from_name(&s.model).is_none() {
                    return bad(format!(
                        "dynamixel servo {}: unknown model {:?}; expected XL330-M288, XL430-W250 or XM430-W350",
                        s.id, s.model
                    ));
                }
                if s.return_delay.or(d.return_delay).is_some_and(|r| r > 254) {
                    return bad(format!("dynamixel servo {}: return_delay above 254", s.id));
                }
            }
        }
        for f in &self.fault {
            if let Err(msg) = f.to_fault() {
                return bad(msg);
            }
        }
        if let Some(Err(msg)) = self.maestro() {
            return bad(msg);
        }
        if let Some(r) = &self.rmd {
            for m in &r.motor {
                if !(1..=32).contains(&m.id) {
                    return bad(format!("rmd motor id {} is outside 1..=32", m.id));
                }
            }
        }
        Ok(())
    }

    /// The scripted faults, as a plan with times measured from the start of serving.
    pub fn fault_plan(&self) -> crate::fault::FaultPlan {
        let mut p = crate::fault::FaultPlan::default();
        for f in &self.fault {
            if let Ok(f) = f.to_fault() {
                p.push(f);
            }
        }
        p
    }

    /// The Maestro this list describes, if any.
    pub fn maestro(&self) -> Option<Result<crate::maestro::Maestro, String>> {
        let m = self.maestro.as_ref()?;
        Some(match crate::maestro::MaestroModel::from_name(&m.model) {
            Some(model) => Ok(crate::maestro::Maestro::new(
                model,
                m.baud,
                m.device_number,
                &m.home,
            )),
            None => Err(format!(
                "unknown maestro model {:?}; expected micro6, mini12, mini18 or mini24",
                m.model
            )),
        })
    }

    /// The CAN bus of RMD motors this list describes, and the SLCAN adapter's serial baud.
    pub fn rmd_bus(&self) -> Option<(crate::can::CanBus, u32)> {
        let r = self.rmd.as_ref()?;
        let mut bus = crate::can::CanBus::new(r.bitrate);
        for m in &r.motor {
            bus.add(Box::new(crate::can::RmdMotor::new(m.id, m.angle)));
        }
        Some((bus, r.serial_baud))
    }

    /// The Dynamixel bus this list describes (empty at 1 Mbaud if there is no section).
    pub fn dynamixel_bus(&self) -> DxlBus {
        let Some(d) = &self.dynamixel else {
            return DxlBus::new(default_dxl_baud());
        };
        let mut bus = DxlBus::new(d.baud);
        for s in &d.servo {
            let model = Model::from_name(&s.model).expect("validated");
            let servo = bus.add(model, s.id, s.position);
            if let Some(rdt) = s.return_delay.or(d.return_delay) {
                servo.set(crate::dxl::table::addr::RETURN_DELAY, i64::from(rdt));
            }
        }
        bus
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_head_parses() {
        let text = include_str!("../examples/head.toml");
        let l = DeviceList::parse(text, "head.toml").unwrap();
        let bus = l.dynamixel_bus();
        assert!(!bus.servos().is_empty());
    }

    #[test]
    fn faults_parse() {
        let l = DeviceList::parse(
            "[[fault]]\nid = 2\nkind = \"delay\"\ndelay_ms = 50\nfrom_ms = 10\ncount = 1\n[[fault]]\nkind = \"unplug\"\nfrom_ms = 5\nuntil_ms = 6\n",
            "x",
        )
        .unwrap();
        let f = l.fault[0].to_fault().unwrap();
        assert_eq!(
            (f.id, f.from, f.count, f.kind),
            (
                Some(2),
                10_000_000,
                Some(1),
                crate::fault::FaultKind::Delay(50_000_000)
            )
        );
        assert!(l.fault_plan().unplugged(5_500_000));
        let e = DeviceList::parse("[[fault]]\nkind = \"fire\"\n", "x").unwrap_err();
        assert!(e.to_string().contains("unknown fault kind"), "{e}");
    }

    #[test]
    fn errors_name_the_problem() {
        let e = DeviceList::parse(
            "[dynamixel]\n[[dynamixel.servo]]\nid = 1\nmodel = \"AX-12\"\n",
            "x",
        )
        .unwrap_err();
        assert!(e.to_string().contains("unknown model"), "{e}");
        let e = DeviceList::parse("[dynamixel]\nbaud = \"fast\"\n", "x").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }
}
