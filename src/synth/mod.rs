//! The GretaEngine model: emotion words and APML text to FAP and BAP frames.
//! Offline and deterministic. Lands with issue 6.
