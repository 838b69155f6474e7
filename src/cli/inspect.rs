//! `animatron inspect FILE`: the summary of a .fap or .bap file.

use std::fmt::Write as _;
use std::path::Path;

use super::{CliResult, Failure};
use crate::mpeg4::file::{self, Kind, Parsed};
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
    Ok(match kind {
        Kind::Fap => report(path, "FAP", &file::read_fap(path)?, false),
        Kind::Bap => report(path, "BAP", &file::read_bap(path)?, true),
    })
}

fn report<const N: usize>(path: &Path, kind: &str, p: &Parsed<N>, degrees: bool) -> String {
    for w in &p.warnings {
        eprintln!("animatron: {w}");
    }
    let seq = &p.sequence;
    let mut out = String::new();
    let _ = writeln!(out, "file:     {}", path.display());
    let _ = writeln!(
        out,
        "kind:     {kind} (version {}, {} mask tokens)",
        p.version, p.mask_tokens
    );
    let _ = writeln!(out, "name:     {}", seq.name);
    let _ = writeln!(out, "fps:      {}", seq.fps);
    let _ = writeln!(out, "frames:   {}", seq.frames.len());
    let _ = writeln!(out, "duration: {:.3} s", seq.duration());
    table(&mut out, &summary::stats(seq), degrees);
    out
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
