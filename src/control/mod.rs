//! The real-time loop: clock, scheduler, sampler, safety and metrics. It
//! samples a `Timeline` at each tick, maps it through the rig and hands the
//! targets to a bus backend. Lands with issue 4.
