//! Pictures: the 2D MPEG-4 face drawn from FAP frames, and plots of a run.
//! Lands with issue 7.
