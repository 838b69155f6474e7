//! CAN: frames ([`frame`]), the in-process bus ([`bus`]), MyActuator RMD-X motors ([`rmd`]), the
//! SLCAN serial adapter ([`slcan`]), the socket-pair stand-in for SocketCAN ([`socket`]) and replay of
//! candump logs ([`replay`]).

pub mod bus;
pub mod frame;
pub mod replay;
pub mod rmd;
pub mod slcan;
pub mod socket;

pub use bus::{CanBus, CanNode};
pub use frame::CanFrame;
pub use replay::CanReplay;
pub use rmd::RmdMotor;
pub use slcan::Slcan;
pub use socket::CanSocketServer;
