//! Ctrl-C and SIGTERM, watched by tokio around the loop (never in it).
//!
//! The bus threads run the ticks; a small tokio runtime on a thread of its
//! own waits for signals and turns them into requests on the run's
//! [`RunControl`]: the first asks every bus to ease to neutral and stop, a
//! second cuts torque at once. When the run ends the watcher is shut down.

use std::sync::Arc;

use tokio::signal::unix::{SignalKind, signal};

use super::run::RunControl;

/// A running signal watcher.
pub struct SignalWatch {
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// Start watching SIGINT and SIGTERM for `control`. Returns once the
/// handlers are installed, so a signal right after start is not missed.
pub fn watch(control: Arc<RunControl>) -> std::io::Result<SignalWatch> {
    let (tx, mut rx) = tokio::sync::oneshot::channel::<()>();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<std::io::Result<()>>();
    let thread = std::thread::Builder::new()
        .name("animatron-signals".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_io()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            rt.block_on(async move {
                let (mut int, mut term) = match (
                    signal(SignalKind::interrupt()),
                    signal(SignalKind::terminate()),
                ) {
                    (Ok(i), Ok(t)) => (i, t),
                    (Err(e), _) | (_, Err(e)) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(()));
                let mut seen = 0u32;
                loop {
                    tokio::select! {
                        _ = int.recv() => seen += 1,
                        _ = term.recv() => seen += 1,
                        _ = &mut rx => return,
                    }
                    if seen == 1 {
                        control.stop();
                    } else {
                        control.abort();
                    }
                }
            });
        })?;
    ready_rx
        .recv()
        .map_err(|_| std::io::Error::other("the signal thread ended before it started"))??;
    Ok(SignalWatch {
        shutdown: Some(tx),
        thread: Some(thread),
    })
}

impl Drop for SignalWatch {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
