//! `animatron play INPUT --rig RIG [--bus sim] [--record FILE] [--report DIR]
//! [--duration S] [--sim-clock]`: play a .fap/.bap file on a rig.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{CliResult, Failure};
use crate::bus::hw::{self, Target};
use crate::bus::{Bus, sim};
use crate::control::clock::{self, Clock, SimClock};
use crate::control::{Input, RunControl, RunOptions, RunReport, Sampler, Timeline, rt, signal};
use crate::mpeg4::file::{self, Kind};
use crate::rig::{BusKind, Rig};

pub struct Args {
    pub input: PathBuf,
    pub rig: PathBuf,
    pub bus: Option<String>,
    pub record: Option<PathBuf>,
    pub report: Option<PathBuf>,
    pub duration: Option<f64>,
    pub sim_clock: bool,
}

/// Read a .fap or .bap file into a timeline, printing what the reader
/// tolerated.
pub fn read_input(path: &Path) -> Result<Timeline, Failure> {
    let kind = Kind::from_path(path).ok_or_else(|| {
        Failure(format!(
            "{}: expected a .fap or .bap file (the extension says which)",
            path.display()
        ))
    })?;
    Ok(match kind {
        Kind::Fap => {
            let p = file::read_fap(path)?;
            for w in &p.warnings {
                eprintln!("{w}");
            }
            Timeline::from_fap(p.sequence)
        }
        Kind::Bap => {
            let p = file::read_bap(path)?;
            for w in &p.warnings {
                eprintln!("{w}");
            }
            Timeline::from_bap(p.sequence)
        }
    })
}

/// The capture file of one bus: FILE itself for a one-bus rig, else
/// FILE with the bus name before the extension.
pub fn record_path(base: &Path, rig: &Rig, bus: usize) -> PathBuf {
    if rig.buses.len() == 1 {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map_or("capture".into(), |s| s.to_string_lossy());
    let name = match base.extension() {
        Some(e) => format!("{stem}.{}.{}", rig.buses[bus].name, e.to_string_lossy()),
        None => format!("{stem}.{}", rig.buses[bus].name),
    };
    base.with_file_name(name)
}

pub fn run(args: Args) -> CliResult {
    let rig = Rig::load(&args.rig).map_err(|e| Failure(e.to_string()))?;
    let timeline = read_input(&args.input)?;
    let target = match args.bus.as_deref() {
        Some("sim") => Target::Emulated,
        Some(other) => {
            return Err(Failure(format!(
                "unknown --bus `{other}`; the only replacement bus is `sim`"
            )));
        }
        None if args.sim_clock => {
            return Err(Failure(
                "--sim-clock runs on the simulator only; add --bus sim".into(),
            ));
        }
        None => Target::Hardware,
    };
    if args.record.is_some() && target == Target::Hardware {
        eprintln!(
            "animatron: warning: --record captures the emulator's wire; on hardware it records nothing yet"
        );
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(Failure(format!(
            "--duration must be a positive number of seconds, found {d}"
        )));
    }
    let report = run_timeline(
        &rig,
        &timeline,
        &PlayOptions {
            sim_clock: args.sim_clock,
            target,
            record: args.record.clone(),
            duration: args.duration,
            input_name: args.input.display().to_string(),
            progress: None,
        },
    )?;
    for b in &report.buses {
        if b.scheduling.contains("refused") {
            eprintln!("animatron: warning: bus `{}`: {}", b.name, b.scheduling);
        }
    }
    print!("{}", report.summary());
    if let Some(dir) = &args.report {
        let files = super::report_files::write_report(&report, dir)?;
        println!(
            "report: {} ({} files: report.json and plots)",
            dir.display(),
            files.len()
        );
    }
    if let Some(b) = report.buses.iter().find(|b| b.ended.starts_with("gave up")) {
        return Err(Failure(format!(
            "bus `{}`: {}{}",
            b.name,
            b.ended,
            b.first_error
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})"))
        )));
    }
    Ok(())
}

/// How to play a timeline on a rig (what `play` and `demo` share).
pub struct PlayOptions {
    /// Run on the simulated clock, every bus in process (Dynamixel only).
    pub sim_clock: bool,
    /// On the real clock: the rig's hardware, or emulators behind ptys.
    pub target: Target,
    /// Capture file base name (one file per bus).
    pub record: Option<PathBuf>,
    pub duration: Option<f64>,
    pub input_name: String,
    /// Called every 10 ms of wall time with the seconds played so far.
    pub progress: Option<Box<dyn Fn(f64)>>,
}

/// Play `timeline` on `rig` to the end (or `duration`, or a signal) and
/// return the run report.
pub fn run_timeline(
    rig: &Rig,
    timeline: &Timeline,
    opts: &PlayOptions,
) -> Result<RunReport, Failure> {
    let sampler = Arc::new(Sampler::new(timeline, &rig.params));
    let options = RunOptions {
        duration: opts.duration,
        realtime: !opts.sim_clock,
        series: true,
        input_name: opts.input_name.clone(),
    };
    if opts.sim_clock {
        let clocks: Vec<SimClock> = rig.buses.iter().map(|_| SimClock::new()).collect();
        go(rig, opts, sampler, clocks, &options, None)
    } else {
        if let Err(w) = rt::lock_memory() {
            eprintln!("animatron: warning: {w}");
        }
        let c = clock::monotonic();
        let clocks = rig.buses.iter().map(|_| c.clone()).collect();
        go(rig, opts, sampler, clocks, &options, Some(opts.target))
    }
}

fn go<C: Clock>(
    rig: &Rig,
    args: &PlayOptions,
    sampler: Arc<Sampler>,
    clocks: Vec<C>,
    options: &RunOptions,
    ports: Option<Target>,
) -> Result<RunReport, Failure> {
    let sink = |i: usize| -> Result<Option<Box<dyn Write + Send>>, Failure> {
        Ok(match &args.record {
            Some(base) => {
                let path = record_path(base, rig, i);
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .map_err(|e| Failure(format!("{}: {e}", dir.display())))?;
                }
                let f =
                    File::create(&path).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
                let mut w = std::io::BufWriter::new(f);
                // What `animatron replay` needs to rerun this session (serial
                // captures only: a candump log stays as can-utils expects it).
                if rig.buses[i].kind != BusKind::RmdSocketcan {
                    writeln!(
                        w,
                        "{}",
                        capture_note(
                            &rig.buses[i].name,
                            ports.is_none(),
                            args.duration,
                            &args.input_name
                        )
                    )
                    .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
                }
                Some(Box::new(w))
            }
            None => None,
        })
    };
    let mut backends: Vec<Box<dyn Bus>> = Vec::new();
    // Keeps the emulators of `--bus sim` serving until the run is over.
    let mut _attached = None;
    match ports {
        // The simulated clock: each bus's emulator in process, on that clock.
        None => {
            for (i, clock) in clocks.iter().enumerate() {
                backends.push(sim::any(rig, i, clock.clone(), sink(i)?)?);
            }
        }
        // The real clock: the real backends, on the rig's ports or on
        // emulators behind ptys and socket pairs.
        Some(target) => {
            let mut sinks = Vec::new();
            for i in 0..rig.buses.len() {
                sinks.push(std::sync::Mutex::new(sink(i)?));
            }
            let mut a = hw::attach(rig, target, &|i| sinks[i].lock().ok()?.take())?;
            for d in &a.described {
                eprintln!("animatron: {d}");
            }
            backends = std::mem::take(&mut a.backends);
            _attached = Some(a);
        }
    }
    run_backends(
        rig,
        sampler,
        backends,
        clocks,
        options,
        args.progress.as_deref(),
    )
}

/// The first line of a capture `play` records: the bus, the clock, how long
/// it played and the input (last, as a path may hold spaces).
pub fn capture_note(bus: &str, simulated: bool, duration: Option<f64>, input: &str) -> String {
    format!(
        "# animatron play: bus={bus} clock={} duration={} input={input}",
        if simulated { "simulated" } else { "real" },
        duration.map_or("all".to_string(), |d| d.to_string())
    )
}

/// What [`capture_note`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct CaptureNote {
    pub bus: String,
    pub simulated: bool,
    pub duration: Option<f64>,
    pub input: String,
}

pub fn parse_capture_note(text: &str) -> Option<CaptureNote> {
    let line = text.lines().find(|l| l.starts_with("# animatron play: "))?;
    let rest = line.strip_prefix("# animatron play: ")?;
    let (fields, input) = rest.split_once(" input=")?;
    let field = |k: &str| fields.split(' ').find_map(|f| f.strip_prefix(k));
    Some(CaptureNote {
        bus: field("bus=")?.to_string(),
        simulated: field("clock=")? == "simulated",
        duration: field("duration=").and_then(|d| d.parse().ok()),
        input: input.to_string(),
    })
}

/// Run prepared backends (one per bus, in rig order) to the end, forwarding
/// Ctrl-C and SIGTERM: the first eases to neutral, the second cuts torque.
pub fn run_backends<C: Clock>(
    rig: &Rig,
    sampler: Arc<Sampler>,
    backends: Vec<Box<dyn Bus>>,
    clocks: Vec<C>,
    options: &RunOptions,
    progress: Option<&dyn Fn(f64)>,
) -> Result<RunReport, Failure> {
    let control = RunControl::new();
    // tokio watches the signals beside the loop; the ticks never see it.
    let _signals = signal::watch(control.clone())
        .map_err(|e| Failure(format!("cannot watch for Ctrl-C: {e}")))?;
    let started = std::time::Instant::now();
    let report = crate::control::run(
        rig,
        Input::Timeline(sampler),
        backends,
        clocks,
        control,
        options,
        |_| {
            if let Some(p) = progress {
                p(started.elapsed().as_secs_f64());
            }
        },
    )?;
    Ok(report)
}
