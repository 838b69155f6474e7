//! Dynamixel Protocol 2.0, X series: framing ([`packet`]), control table ([`table`]), one servo
//! ([`servo`]) and the bus of servos ([`bus`]) that a transport drives.

pub mod bus;
pub mod packet;
pub mod servo;
pub mod table;

pub use bus::DxlBus;
pub use servo::{Servo, ServoState};
pub use table::Model;
