//! The device list file: which emulated devices sit on a link, until the project's rig format lands.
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
    /// Parse from TOML text; `path` only labels errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, RigError> {
        let list: DeviceList = toml::from_str(text).map_err(|source| RigError::Toml {
            path: path.to_string(),
            source,
        })?;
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
