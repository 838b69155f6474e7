//! `animatron inspect FILE`: the summary of a .fap or .bap file.

use std::fmt::Write as _;
use std::path::Path;

use super::{CliResult, Failure};
use crate::mpeg4::file::{self, Kind, Warning};
use crate::mpeg4::summary::{self, ParamStats};

pub fn run(path: &Path) -> CliResult {
    let text = describe(path)?;
    print!("{text}");
    Ok(())
}

/// The whole report as text (warnings go to stderr as they are found).
pub fn describe(path: &Path) -> Result<String, Failure> {
    let kind = Kind::from_path(path).ok_or_else(|| {
        Failure(format!(
            "{}: expected a .fap or .bap file (the extension tells which)",
            path.display()
        ))
    })?;
    let mut out = String::new();
    match kind {
        Kind::Fap => {
            let p = file::read_fap(path)?;
            warn(&p.warnings);
            header(
                &mut out,
                path,
                "FAP",
                &p.version,
                p.mask_tokens,
                &p.sequence.name,
                p.sequence.fps,
                p.sequence.frames.len(),
                p.sequence.duration(),
            );
            table(&mut out, &summary::stats(&p.sequence), false);
        }
        Kind::Bap => {
            let p = file::read_bap(path)?;
            warn(&p.warnings);
            header(
                &mut out,
                path,
                "BAP",
                &p.version,
                p.mask_tokens,
                &p.sequence.name,
                p.sequence.fps,
                p.sequence.frames.len(),
                p.sequence.duration(),
            );
            table(&mut out, &summary::stats(&p.sequence), true);
        }
    }
    Ok(out)
}

fn warn(warnings: &[Warning]) {
    for w in warnings {
        eprintln!("animatron: {w}");
    }
}

#[allow(clippy::too_many_arguments)]
fn header(
    out: &mut String,
    path: &Path,
    kind: &str,
    version: &str,
    masks: usize,
    name: &str,
    fps: f64,
    frames: usize,
    duration: f64,
) {
    let _ = writeln!(out, "file:     {}", path.display());
    let _ = writeln!(
        out,
        "kind:     {kind} (version {version}, {masks} mask tokens)"
    );
    let _ = writeln!(out, "name:     {name}");
    let _ = writeln!(out, "fps:      {fps}");
    let _ = writeln!(out, "frames:   {frames}");
    let _ = writeln!(out, "duration: {duration:.3} s");
}

fn table(out: &mut String, stats: &[ParamStats], degrees: bool) {
    let moving: Vec<&ParamStats> = stats.iter().filter(|s| s.moves()).collect();
    let still = stats.len() - moving.len();
    let _ = writeln!(
        out,
        "moving:   {} parameter{} ({still} set but still)",
        moving.len(),
        if moving.len() == 1 { "" } else { "s" }
    );
    if moving.is_empty() {
        return;
    }
    let width = moving
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = write!(
        out,
        "{:>5}  {:<width$}  {:<9} {:>8} {:>8} {:>10}",
        "#", "name", "unit", "min", "max", "mean"
    );
    if degrees {
        let _ = write!(out, "  {:>17}", "range (deg)");
    }
    out.push('\n');
    for s in moving {
        let _ = write!(
            out,
            "{:>5}  {:<width$}  {:<9} {:>8} {:>8} {:>10.1}",
            s.number, s.name, s.unit, s.min, s.max, s.mean
        );
        if degrees && s.unit == "1e-5 rad" {
            let deg = |v: i32| (v as f64 * 1e-5).to_degrees();
            let _ = write!(out, "  {:>8.2}..{:.2}", deg(s.min), deg(s.max));
        }
        out.push('\n');
    }
}
