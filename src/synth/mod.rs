//! The GretaEngine model (Mancini, Hartmann, Pelachaud, Raouzaiou &
//! Karpouzis, "Expressive avatars in MPEG-4"): emotion words and APML text to
//! FAP and BAP frames. Offline and deterministic: a pure function of the input
//! and the seed, so the same document gives the same bytes.
//!
//! ```text
//! word / point ─► emotion (lexicon, wheel) ─► expression (profiles, rules) ─┐
//! APML / FML ───► apml (parse) ─► plan (time the text, choose signals) ─────┼─► envelope ─► frames
//!                                            expressivity (six parameters) ─┘   (ADSR, PCHIP)
//! ```
//!
//! - [`emotion`]: the lexicon of words on Whissell's scale and Plutchik's wheel.
//! - [`expression`]: archetypal profiles and the intermediate-expression rules.
//! - [`envelope`]: ADSR phases through a monotone cubic (Fritsch–Carlson).
//! - [`expressivity`]: the six expressivity parameters and their formulas.
//! - [`apml`]: the APML and FML-APML readers.
//! - [`plan`]: timing the text and placing the signals; the frames come out.
//! - [`fit`]: ADSR phases fitted to measured curves (the paper's §3.1).

pub mod apml;
pub mod emotion;
pub mod envelope;
pub mod expression;
pub mod expressivity;
pub mod plan;
pub mod rng;

use crate::mpeg4::UnknownName;
use crate::mpeg4::file::Location;

/// What can go wrong in synthesis, worded for the user.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SynthError {
    /// An emotion word that is not in the lexicon, with the nearest ones.
    #[error("{0}")]
    UnknownEmotion(#[from] UnknownName),
    /// Malformed markup: where, in which tag, and what was expected.
    #[error("{at}: <{tag}>: {message}")]
    Markup {
        at: Location,
        tag: String,
        message: String,
    },
    /// A malformed input file that is not markup (XML syntax, timing file).
    #[error("{at}: {message}")]
    Input { at: Location, message: String },
    /// A bad argument or option.
    #[error("{0}")]
    Invalid(String),
}

pub use expression::apex;
pub use expressivity::Expressivity;
pub use plan::{FPS, Options, Timing};

use crate::mpeg4::frame::{BapSequence, FapSequence};

/// Synthesise an APML or FML-APML document: the face as FAPs, the head as
/// BAPs, at 25 fps. `file_name` names the document in errors and the
/// sequences' headers.
pub fn synthesize_apml(
    text: &str,
    file_name: &str,
    opts: &Options,
) -> Result<(FapSequence, BapSequence), SynthError> {
    let doc = apml::parse(text, file_name)?;
    let stem = std::path::Path::new(file_name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("animatron");
    let plan = plan::plan_document(&doc, &format!("{stem}.fap"), opts)?;
    Ok(plan.render(FPS))
}

/// Synthesise one emotion (a word, `ACTIVATION@ANGLE`, or `word#profile`)
/// at `intensity` (0–1, default 1) for `duration` seconds (default 3 s).
pub fn synthesize_emotion(
    spec: &str,
    intensity: Option<f64>,
    duration: Option<f64>,
    opts: &Options,
) -> Result<(FapSequence, BapSequence), SynthError> {
    let plan = plan::plan_emotion(spec, intensity.unwrap_or(1.0), duration, opts)?;
    Ok(plan.render(FPS))
}
