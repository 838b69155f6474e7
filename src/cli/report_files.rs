//! The files a run leaves in its report folder (`play --report DIR`, and
//! the demo): report.json and the plots drawn from it. Glue between the
//! control loop's report and the renderer, which know nothing of each other.

use std::path::{Path, PathBuf};

use super::Failure;
use crate::control::RunReport;
use crate::control::metrics::Histogram;
use crate::render::plot::{self, ChannelSeries, PlotOptions};

fn write(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    std::fs::write(path, bytes).map_err(|e| Failure(format!("{}: {e}", path.display())))
}

/// A file name from a channel or bus name (they are identifiers already,
/// but a rig may use anything).
fn safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Write report.json and, under plots/, per channel the commanded and
/// achieved position and the velocity against its limit, and per bus the
/// tick lateness histogram. Returns the files written.
pub fn write_report(report: &RunReport, dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| Failure(format!("{}: {e}", plots.display())))?;
    let mut written = Vec::new();
    let json = dir.join("report.json");
    write(&json, report.to_json().as_bytes())?;
    written.push(json);
    let options = PlotOptions::default();
    for c in &report.channels {
        let s = ChannelSeries {
            name: &c.name,
            unit: &c.unit,
            t0: c.series.t0,
            dt: c.series.dt,
            commanded: &c.series.commanded,
            achieved: &c.series.achieved,
            velocity: &c.series.velocity,
            min: c.min,
            max: c.max,
            max_velocity: c.max_velocity,
        };
        if s.commanded.is_empty() {
            continue;
        }
        let p = plots.join(format!("{}-position.png", safe(&c.name)));
        write(&p, &plot::channel_position_png(&s, &options)?)?;
        written.push(p);
        let v = plots.join(format!("{}-velocity.png", safe(&c.name)));
        write(&v, &plot::channel_velocity_png(&s, &options)?)?;
        written.push(v);
    }
    for b in &report.buses {
        // The last bucket collects everything beyond the histogram's span;
        // it would stretch the axis, and its count is in the max figure.
        let samples: Vec<(f64, u64)> = b
            .lateness_histogram
            .iter()
            .filter(|&&(us, _)| (us as usize) < Histogram::SPAN_US)
            .map(|&(us, n)| (us as f64, n as u64))
            .collect();
        let p = plots.join(format!("lateness-{}.png", safe(&b.name)));
        let title = format!(
            "bus {}: tick lateness (p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs)",
            b.name, b.lateness.p50_us, b.lateness.p99_us, b.lateness.max_us
        );
        let o = options.clone().labels("lateness (µs)", "ticks");
        write(&p, &plot::weighted_histogram_png(&title, &samples, 40, &o)?)?;
        written.push(p);
    }
    Ok(written)
}
