//! `animatron-sim`: emulated hardware on a pseudo-terminal, for any program to open as a serial port.
//!
//! `animatron-sim dynamixel|maestro|rmd-slcan --rig FILE --link PATH [--baud B] [--capture FILE]`
//! builds the devices of the device list, creates a pty, symlinks PATH to it and serves until
//! SIGINT or SIGTERM, then removes the symlink.

use animatron_sim::DeviceList;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

const USAGE: &str = "usage: animatron-sim dynamixel|maestro|rmd-slcan --rig FILE --link PATH [--baud B] [--capture FILE]
       animatron-sim replay --capture FILE --link PATH [--baud B]

  --rig FILE      device list (TOML; see sim/README.md)
  --link PATH     symlink to create, pointing at the pty's device; removed on exit
  --baud B        line rate, overriding the device list
  --capture FILE  record every byte with its direction and time (capture format, see sim/README.md);
                  (rmd-slcan: a candump log of the CAN bus); with `replay`, the capture to
                  answer from (the first divergence is printed on exit)";

struct Args {
    kind: String,
    rig: PathBuf,
    link: PathBuf,
    baud: Option<u32>,
    capture: Option<PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let kind = it.next().ok_or("missing the device kind")?;
    if kind == "-h" || kind == "--help" {
        return Err(String::new());
    }
    if !matches!(kind.as_str(), "dynamixel" | "maestro" | "rmd-slcan") {
        return Err(format!(
            "unknown device kind {kind:?}; expected dynamixel, maestro or rmd-slcan"
        ));
    }
    let (mut rig, mut link, mut baud, mut capture) = (None, None, None, None);
    while let Some(a) = it.next() {
        let mut val = || it.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--rig" => rig = Some(PathBuf::from(val()?)),
            "--link" => link = Some(PathBuf::from(val()?)),
            "--baud" => {
                let v = val()?;
                baud = Some(v.parse().map_err(|_| {
                    format!("--baud {v:?} is not a whole number of bits per second")
                })?)
            }
            "--capture" => capture = Some(PathBuf::from(val()?)),
            _ => return Err(format!("unknown option {a:?}")),
        }
    }
    Ok(Args {
        rig: match rig {
            Some(r) => r,
            None if kind == "replay" => PathBuf::new(),
            None => return Err("missing --rig FILE".into()),
        },
        link: link.ok_or("missing --link PATH")?,
        kind,
        baud,
        capture,
    })
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            if !e.is_empty() {
                eprintln!("animatron-sim: {e}");
            }
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("animatron-sim: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let list = if args.kind == "replay" {
        DeviceList::default()
    } else {
        DeviceList::load(&args.rig)?
    };
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let served = animatron_sim::serve::serve(
        &args.kind,
        &list,
        &args.link,
        args.baud,
        args.capture.as_deref(),
    )?;
    eprintln!(
        "animatron-sim: {} on {} -> {}",
        args.kind,
        args.link.display(),
        served.describe()
    );
    while !STOP.load(Ordering::SeqCst) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    if let Some(r) = served.report() {
        eprintln!("animatron-sim: {r}");
    }
    served.stop()?;
    Ok(())
}
