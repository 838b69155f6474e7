//! CAN: frames ([`frame`]), the in-process bus ([`bus`]), MyActuator RMD-X motors ([`rmd`]), the
//! SLCAN serial adapter ([`slcan`]) and the socket-pair stand-in for SocketCAN ([`socket`]).

pub mod bus;
pub mod frame;
pub mod rmd;
pub mod slcan;
pub mod socket;

pub use bus::{CanBus, CanNode};
pub use frame::CanFrame;
pub use rmd::RmdMotor;
pub use slcan::Slcan;
pub use socket::CanSocketServer;
