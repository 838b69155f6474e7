//! One physical face: the rig file (TOML), its validation, and the
//! per-channel maps from FAP/BAP values to servo positions. Lands with issue 4.
