//! The `Bus` trait and the hardware backends: the last stage of the data flow,
//! turning channel targets into bytes on a port. Lands with issue 5.

pub mod can;
pub mod capture;
pub mod dynamixel;
pub mod maestro;
pub mod ports;
pub mod rmd;
pub mod slcan;
