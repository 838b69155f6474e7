//! `animatron ports`: the serial ports of this machine, with USB details.

use super::CliResult;
use crate::bus::ports;

pub fn run() -> CliResult {
    let found = ports::list();
    if found.is_empty() {
        println!(
            "no serial ports found (a USB adapter shows up as /dev/ttyUSB* or /dev/ttyACM* once plugged in)"
        );
    }
    for p in found {
        println!("{p}");
    }
    Ok(())
}
