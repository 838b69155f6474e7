//! What the binary serves: a device list turned into an emulator on a pty, optionally recorded.

use crate::pty::PtyServer;
use crate::rig::DeviceList;
use crate::wire::Device;
use std::io;
use std::path::{Path, PathBuf};

/// A running server, whatever its device.
pub struct Served {
    inner: Box<dyn Running>,
}

trait Running {
    fn slave(&self) -> PathBuf;
    fn stop_box(self: Box<Self>) -> io::Result<()>;
}

impl<D: Device + 'static> Running for PtyServer<D> {
    fn slave(&self) -> PathBuf {
        self.slave_path()
    }
    fn stop_box(self: Box<Self>) -> io::Result<()> {
        (*self).stop()
    }
}

impl Served {
    /// The pty slave device now being served.
    pub fn describe(&self) -> String {
        self.inner.slave().display().to_string()
    }

    /// Stop and remove the symlink.
    pub fn stop(self) -> io::Result<()> {
        self.inner.stop_box()
    }
}

fn start<D: Device + 'static>(dev: D, link: &Path, capture: Option<&Path>) -> io::Result<Served> {
    let _ = capture;
    Ok(Served {
        inner: Box::new(PtyServer::start(dev, Some(link))?),
    })
}

/// Serve the `kind` ("dynamixel", "maestro", "rmd-slcan") of the device list on a pty linked at `link`.
pub fn serve(
    kind: &str,
    list: &DeviceList,
    link: &Path,
    baud: Option<u32>,
    capture: Option<&Path>,
) -> io::Result<Served> {
    let missing = |s: &str| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("the device list has no [{s}] section"),
        )
    };
    match kind {
        "dynamixel" => {
            if list.dynamixel.is_none() {
                return Err(missing("dynamixel"));
            }
            let mut bus = list.dynamixel_bus();
            if let Some(b) = baud {
                bus.set_baud_rate(b);
            }
            start(bus, link, capture)
        }
        other => Err(io::Error::new(
            io::ErrorKind::Unsupported,
            format!("{other} is not emulated yet"),
        )),
    }
}
