//! Plots (land next).
