//! animatron-sim: the hardware, seen from outside.
//!
//! This crate stands in for the servo bus at the far right of the data flow
//! (`backend ─► port ─► device`). It knows nothing of animatron: it only speaks
//! the devices' wire protocols, so the controller's real backends cannot tell
//! it from hardware.
