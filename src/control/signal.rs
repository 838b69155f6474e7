//! Ctrl-C and SIGTERM as a counter, without a signal crate: the handler only
//! increments an atomic, the thread waiting on the run reads it. The first
//! signal asks the loop to ease to neutral and stop; a second cuts torque.

use std::sync::atomic::{AtomicU32, Ordering};

static SIGNALS: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_signal(_: libc::c_int) {
    SIGNALS.fetch_add(1, Ordering::SeqCst);
}

/// Install the handler for SIGINT and SIGTERM.
pub fn install() {
    // SAFETY: the handler is async-signal-safe (one atomic add); the
    // sigaction struct is zeroed and then filled before the call.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        sa.sa_flags = libc::SA_RESTART;
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
    }
}

/// How many stop signals have arrived.
pub fn count() -> u32 {
    SIGNALS.load(Ordering::SeqCst)
}
