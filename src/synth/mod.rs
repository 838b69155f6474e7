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

pub mod emotion;
pub mod envelope;
pub mod expression;
pub mod expressivity;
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
