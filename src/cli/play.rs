//! `animatron play INPUT --rig RIG [--bus sim] [--record FILE] [--report DIR]
//! [--duration S] [--sim-clock]`: play a .fap/.bap file on a rig.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{CliResult, Failure};
use crate::bus::{Bus, hardware, sim};
use crate::control::clock::{self, Clock, SimClock};
use crate::control::{Input, RunControl, RunOptions, RunReport, Sampler, Timeline, rt, signal};
use crate::mpeg4::file::{self, Kind};
use crate::rig::Rig;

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
    let hardware = match args.bus.as_deref() {
        Some("sim") => false,
        Some(other) => {
            return Err(Failure(format!(
                "unknown --bus `{other}`; the only replacement bus is `sim`"
            )));
        }
        None => true,
    };
    if hardware && args.sim_clock {
        return Err(Failure(
            "--sim-clock needs --bus sim: real hardware runs on the real clock".into(),
        ));
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(Failure(format!(
            "--duration must be a positive number of seconds, found {d}"
        )));
    }
    let sampler = Arc::new(Sampler::new(&timeline, &rig.params));
    let options = RunOptions {
        duration: args.duration,
        realtime: !args.sim_clock,
        series: true,
        input_name: args.input.display().to_string(),
    };
    let report = if args.sim_clock {
        let clocks: Vec<SimClock> = rig.buses.iter().map(|_| SimClock::new()).collect();
        go(&rig, &args, sampler, clocks, &options, false)?
    } else {
        if let Err(w) = rt::lock_memory() {
            eprintln!("animatron: warning: {w}");
        }
        let c = clock::monotonic();
        let clocks = rig.buses.iter().map(|_| c.clone()).collect();
        go(&rig, &args, sampler, clocks, &options, hardware)?
    };
    for b in &report.buses {
        if b.scheduling.contains("refused") {
            eprintln!("animatron: warning: bus `{}`: {}", b.name, b.scheduling);
        }
    }
    print!("{}", report.summary());
    if let Some(dir) = &args.report {
        std::fs::create_dir_all(dir).map_err(|e| Failure(format!("{}: {e}", dir.display())))?;
        let path = dir.join("report.json");
        std::fs::write(&path, report.to_json())
            .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
        write_plots(&report, dir)?;
        println!(
            "report: {} (and a plot per channel and bus)",
            path.display()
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

fn go<C: Clock>(
    rig: &Rig,
    args: &Args,
    sampler: Arc<Sampler>,
    clocks: Vec<C>,
    options: &RunOptions,
    hardware: bool,
) -> Result<RunReport, Failure> {
    let mut backends: Vec<Box<dyn Bus>> = Vec::new();
    for (i, clock) in clocks.iter().enumerate() {
        if hardware {
            if args.record.is_some() && i == 0 {
                eprintln!(
                    "animatron: warning: --record captures the simulator's wire; on hardware it records nothing yet"
                );
            }
            let b = &rig.buses[i];
            let at = b.port.as_deref().or(b.interface.as_deref()).unwrap_or("?");
            backends.push(
                hardware::open(rig, i)
                    .map_err(|e| Failure(format!("bus `{}` on {at}: {e}", b.name)))?,
            );
            continue;
        }
        let sink: Option<Box<dyn Write + Send>> = match &args.record {
            Some(base) => {
                let path = record_path(base, rig, i);
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .map_err(|e| Failure(format!("{}: {e}", dir.display())))?;
                }
                let f =
                    File::create(&path).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
                Some(Box::new(std::io::BufWriter::new(f)))
            }
            None => None,
        };
        backends.push(sim::any(rig, i, clock.clone(), sink)?);
    }
    signal::install();
    let control = RunControl::new();
    let seen = signal::count();
    let report = crate::control::run(
        rig,
        Input::Timeline(sampler),
        backends,
        clocks,
        control,
        options,
        |c| match signal::count() - seen {
            0 => {}
            1 => c.stop(),
            _ => c.abort(),
        },
    )?;
    Ok(report)
}

/// Per channel, commanded and achieved position against the limits; per
/// bus, the histogram of tick lateness.
fn write_plots(report: &RunReport, dir: &Path) -> Result<(), Failure> {
    use crate::render::plot::{
        PlotOptions, SERIES_COLOURS, Series, histogram_png, time_series_png,
    };
    let save = |name: String, png: Result<Vec<u8>, crate::render::RenderError>| {
        let path = dir.join(name);
        let bytes = png.map_err(|e| Failure(format!("{}: {e}", path.display())))?;
        std::fs::write(&path, bytes).map_err(|e| Failure(format!("{}: {e}", path.display())))
    };
    for c in &report.channels {
        let s = &c.series;
        let t = |i: usize| s.t0 + i as f64 * s.dt;
        let cmd: Vec<(f64, f64)> = s
            .commanded
            .iter()
            .enumerate()
            .map(|(i, &v)| (t(i), f64::from(v)))
            .collect();
        let got: Vec<(f64, f64)> = s
            .achieved
            .iter()
            .enumerate()
            .map(|(i, &v)| (t(i), f64::from(v)))
            .collect();
        let end = t(s.commanded.len().max(1));
        let lo = [(0.0, c.min), (end, c.min)];
        let hi = [(0.0, c.max), (end, c.max)];
        let series = [
            Series::line("commanded", &cmd, SERIES_COLOURS[0]),
            Series::line("achieved", &got, SERIES_COLOURS[1]),
            Series::dashed("min", &lo, SERIES_COLOURS[6]),
            Series::dashed("max", &hi, SERIES_COLOURS[6]),
        ];
        let margin = 0.05 * (c.max - c.min).max(1e-9);
        let opts = PlotOptions::default().labels("time (s)", &c.unit);
        save(
            format!("channel-{}.png", c.name),
            time_series_png(
                &c.name,
                &series,
                Some((c.min - margin, c.max + margin)),
                &opts,
            ),
        )?;
    }
    for b in &report.buses {
        let samples: Vec<f64> = b
            .lateness_histogram
            .iter()
            .flat_map(|&(us, n)| std::iter::repeat_n(f64::from(us), n as usize))
            .collect();
        let opts = PlotOptions::default().labels("lateness (µs)", "ticks");
        save(
            format!("lateness-{}.png", b.name),
            histogram_png(
                &format!("tick lateness, bus {}", b.name),
                &samples,
                40,
                &opts,
            ),
        )?;
    }
    Ok(())
}
