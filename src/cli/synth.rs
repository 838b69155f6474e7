//! `animatron synth INPUT -o OUT.fap [--bap OUT.bap]` and
//! `animatron synth --emotion WORD [--intensity X] [--duration S] -o OUT.fap`.

use std::path::{Path, PathBuf};

use super::{CliResult, Failure};
use crate::mpeg4::file::{bap_to_string, fap_to_string};
use crate::synth::{self, Expressivity, Options, Timing};

pub struct Args {
    pub input: Option<PathBuf>,
    pub output: PathBuf,
    pub bap: Option<PathBuf>,
    pub seed: u64,
    pub emotion: Option<String>,
    pub intensity: Option<f64>,
    pub duration: Option<f64>,
    pub timing: Option<PathBuf>,
    pub rate: f64,
    pub expressivity: Option<String>,
    pub profile: Option<usize>,
    pub blinks: bool,
}

fn read(path: &Path) -> Result<String, Failure> {
    std::fs::read_to_string(path).map_err(|e| Failure(format!("{}: {e}", path.display())))
}

fn write(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text).map_err(|e| Failure(format!("{}: {e}", path.display())))
}

pub fn run(a: Args) -> CliResult {
    let mut opts = Options {
        seed: a.seed,
        speech_rate: a.rate,
        profile: a.profile,
        blinks: a.blinks,
        ..Options::default()
    };
    if let Some(x) = &a.expressivity {
        opts.expressivity = Expressivity::parse(x)?;
    }
    if let Some(t) = &a.timing {
        opts.timing = Some(Timing::parse(&read(t)?, &t.display().to_string())?);
    }
    let (faps, mut baps) = match (&a.input, &a.emotion) {
        (Some(_), Some(_)) => {
            return Err(Failure(
                "give either an APML/FML file or --emotion WORD, not both".into(),
            ));
        }
        (None, None) => {
            return Err(Failure(
                "nothing to synthesise: give an APML/FML file, or --emotion WORD".into(),
            ));
        }
        (Some(input), None) => {
            if a.intensity.is_some() || a.duration.is_some() {
                return Err(Failure(
                    "--intensity and --duration go with --emotion; an APML file sets its own"
                        .into(),
                ));
            }
            let text = read(input)?;
            synth::synthesize_apml(&text, &input.display().to_string(), &opts)?
        }
        (None, Some(word)) => synth::synthesize_emotion(word, a.intensity, a.duration, &opts)?,
    };
    let mut faps = faps;
    if let Some(name) = a.output.file_name().and_then(|n| n.to_str()) {
        faps.name = name.to_string();
    }
    write(&a.output, &fap_to_string(&faps))?;
    if let Some(bap) = &a.bap {
        if let Some(name) = bap.file_name().and_then(|n| n.to_str()) {
            baps.name = name.to_string();
        }
        write(bap, &bap_to_string(&baps))?;
    }
    println!(
        "{}: {} frames at {} fps ({:.2} s), {} FAPs",
        a.output.display(),
        faps.frames.len(),
        faps.fps,
        faps.duration(),
        faps.frames.first().map_or(0, |f| f.mask.count())
    );
    if let Some(bap) = &a.bap {
        println!("{}: head as BAPs 48-50", bap.display());
    }
    Ok(())
}
