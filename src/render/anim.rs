//! Animated GIF (lands next).
