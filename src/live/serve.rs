//! `serve` put together: the rig attached by the session layer and run from
//! a live input, a composer thread writing that input at the bus rate, and
//! the network on a tokio runtime of its own thread.
//!
//! ```text
//!  network thread (tokio)                      composer thread            bus threads
//!  WebSocket ─┐                                                           (session::run_live)
//!  (OSC) ─────┴─► mpsc<Command> ─► prepare ─► std mpsc<Prepared> ─► Composer ─► LiveInput ─► tick
//!                 (synthesis in spawn_blocking)                                       │
//!  status ◄───────────────────────────────────────────────────────── snapshots ◄──────┘
//! ```
//!
//! Stop and estop go to the run's [`RunControl`] (an eased stop, or torque
//! off now), the same the signals use. The composer wakes on each command
//! and at every period of the fastest bus; a tick never waits for it (it
//! `try_lock`s), and a composer that stalls is the loops' watchdog's to
//! catch: the face eases to neutral.

use std::net::{SocketAddr, TcpListener as StdListener};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc as std_mpsc};
use std::time::Duration;

use tokio::sync::mpsc;

use super::LiveError;
use super::calibrate::Jogs;
use super::command::{Command, EmotionRef};
use super::compose::{Composer, LayerInfo, Prepared, Slot};
use super::server::{self, Shared};
use crate::control::clock::{self, Clock, RealClock, SEC};
use crate::control::run::grid_wait;
use crate::control::{LiveInput, RunControl, StopReason, Timeline};
use crate::rig::Rig;
use crate::session::{self, Played, Target};
use crate::synth::{self, Options, Timing};

/// Where `serve` listens unless told otherwise.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:7480";

/// Commands waiting for the composer (a client past it gets an error
/// reply, not a wait).
pub const QUEUE: usize = 1024;

/// An emotion without a duration is synthesised this long and held at its
/// middle, well inside the sustain whatever the expressivity's tempo.
const HOLD_TOTAL_S: f64 = 20.0;
const HOLD_AT_S: f64 = 10.0;

/// How to serve.
pub struct ServeOptions {
    pub target: Target,
    pub listen: SocketAddr,
    /// Required from clients when set; required to listen beyond loopback.
    pub token: Option<String>,
    /// Seed of the idle layer's blinks and saccades.
    pub seed: u64,
    /// Record every bus to captures with this base name (as `play --record`).
    pub record: Option<std::path::PathBuf>,
    /// Take OSC (and VMC face tracking) on this UDP address; `None`: no OSC.
    pub osc: Option<SocketAddr>,
    /// The blendshape map for VMC tracking; `None`: the shipped ARKit map.
    pub retarget: Option<super::retarget::Retarget>,
    /// Join Zenoh as this figure; `None`: no Zenoh.
    pub zenoh: Option<super::zenoh_api::ZenohOptions>,
}

/// A running face, for whoever started it (the CLI, `bench live`).
pub struct Handle {
    /// The address bound (the port chosen, for `127.0.0.1:0`).
    pub addr: SocketAddr,
    pub live: Arc<LiveInput>,
    pub control: Arc<RunControl>,
    pub clock: RealClock,
    /// Hand a clone to any other transport to feed the same face.
    pub commands: mpsc::Sender<Command>,
    /// The UDP address OSC is taken on, when it is.
    pub osc: Option<SocketAddr>,
    /// The Zenoh keys and where they listen, when Zenoh is on.
    pub zenoh: Option<String>,
}

/// Refuse to listen beyond loopback without a token (before anything is
/// bound or opened).
pub fn check_listen(addr: &SocketAddr, token: Option<&str>) -> Result<(), LiveError> {
    if addr.ip().is_loopback() || token.is_some_and(|t| !t.is_empty()) {
        return Ok(());
    }
    Err(LiveError::Insecure(*addr))
}

/// Read a token file: its first line, trimmed; an empty one is refused.
pub fn read_token(path: &std::path::Path) -> Result<String, LiveError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| LiveError::Token(format!("{}: {e}", path.display())))?;
    let t = text.lines().next().unwrap_or("").trim().to_string();
    if t.is_empty() {
        return Err(LiveError::Token(format!(
            "{}: the first line is empty; write the token there",
            path.display()
        )));
    }
    Ok(t)
}

/// Serve `rig` until a stop (a client's, or a signal). `ready` is called
/// once the port is bound and the composer runs, before the buses start.
pub fn serve(
    rig: &Rig,
    opts: ServeOptions,
    ready: impl FnOnce(&Handle),
) -> Result<Played, LiveError> {
    check_listen(&opts.listen, opts.token.as_deref())?;
    let (control, _signals) = session::play::watch_signals()?;
    let listener = StdListener::bind(opts.listen).map_err(|e| LiveError::Bind(opts.listen, e))?;
    let addr = listener
        .local_addr()
        .map_err(|e| LiveError::Bind(opts.listen, e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| LiveError::Bind(addr, e))?;
    // OSC has no authentication of its own: bound before anything starts
    // (a taken port fails the start, not the show), loopback unless told.
    let osc = match opts.osc {
        Some(a) => {
            let sock = std::net::UdpSocket::bind(a).map_err(|e| LiveError::OscBind(a, e))?;
            sock.set_nonblocking(true)
                .map_err(|e| LiveError::OscBind(a, e))?;
            let bound = sock.local_addr().map_err(|e| LiveError::OscBind(a, e))?;
            Some((sock, bound))
        }
        None => None,
    };
    let osc_addr = osc.as_ref().map(|(_, a)| *a);
    let decoder = super::osc::Decoder::new(
        opts.retarget
            .unwrap_or_else(super::retarget::Retarget::arkit),
        true,
    );

    let live = LiveInput::for_rig(rig);
    let clock = clock::monotonic();
    let wall_epoch = clock::wall_epoch(&clock);
    let layers: Arc<Mutex<Vec<LayerInfo>>> = Arc::default();
    let (tx, rx) = mpsc::channel::<Command>(QUEUE);
    let (prep_tx, prep_rx) = std_mpsc::channel::<Prepared>();
    let done = Arc::new(AtomicBool::new(false));

    let rate = rig
        .buses
        .iter()
        .map(|b| b.rate_hz)
        .fold(0.0, f64::max)
        .clamp(10.0, 250.0);
    let composer = {
        let mut c = Composer::new(
            &rig.params,
            rig.safety.watchdog.as_secs_f64(),
            opts.seed,
            secs(clock.now()),
        )
        .with_frame_credit(1.0 / rate);
        let (live, clock, layers, done, stop) = (
            live.clone(),
            clock.clone(),
            layers.clone(),
            done.clone(),
            control.clone(),
        );
        std::thread::Builder::new()
            .name("animatron-composer".into())
            .spawn({
                let rig = rig.clone();
                move || {
                    compose_loop(
                        &mut c, prep_rx, &rig, &live, &clock, &layers, &done, rate, wall_epoch,
                        &stop,
                    )
                }
            })
            .map_err(LiveError::Thread)?
    };

    let shared = Arc::new(Shared {
        rig: rig.clone(),
        live: live.clone(),
        layers,
        clock: clock.clone(),
        token: opts.token.clone(),
        tx: tx.clone(),
        control: control.clone(),
        connections: AtomicUsize::new(0),
        status_cache: Mutex::new(None),
        faces_cache: Mutex::new(None),
        face_watchers: AtomicUsize::new(0),
    });
    // Zenoh opens before anything moves: a config it refuses, or a port
    // taken, fails the start.
    let zenoh = match &opts.zenoh {
        Some(z) => Some(super::zenoh_api::start(
            z,
            shared.clone(),
            prep_tx.clone(),
            wall_epoch,
            done.clone(),
        )?),
        None => None,
    };
    let faces = {
        let (shared, done) = (shared.clone(), done.clone());
        std::thread::Builder::new()
            .name("animatron-faces".into())
            .spawn(move || server::draw_faces(&shared, &done))
            .map_err(LiveError::Thread)?
    };
    let (stop_net, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (net_ready_tx, net_ready_rx) = std_mpsc::channel::<std::io::Result<()>>();
    let network = {
        let control = control.clone();
        let tx = tx.clone();
        std::thread::Builder::new()
            .name("animatron-network".into())
            .spawn(move || {
                let rt = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(rt) => rt,
                    Err(e) => {
                        let _ = net_ready_tx.send(Err(e));
                        return;
                    }
                };
                rt.block_on(async move {
                    let listener = match tokio::net::TcpListener::from_std(listener) {
                        Ok(l) => l,
                        Err(e) => {
                            let _ = net_ready_tx.send(Err(e));
                            return;
                        }
                    };
                    tokio::spawn(server::accept(listener, shared));
                    tokio::spawn(prepare(rx, prep_tx, control));
                    // OSC feeds the same queue as the WebSocket.
                    if let Some((sock, _)) = osc {
                        match tokio::net::UdpSocket::from_std(sock) {
                            Ok(sock) => {
                                tokio::spawn(super::osc::serve_with(sock, tx.clone(), decoder));
                            }
                            Err(e) => {
                                let _ = net_ready_tx.send(Err(e));
                                return;
                            }
                        }
                    }
                    let _ = net_ready_tx.send(Ok(()));
                    let _ = stop_rx.await;
                });
            })
            .map_err(LiveError::Thread)?
    };
    net_ready_rx
        .recv()
        .map_err(|_| LiveError::Thread(std::io::Error::other("the network thread ended")))?
        .map_err(LiveError::Thread)?;

    let handle = Handle {
        addr,
        live: live.clone(),
        control: control.clone(),
        clock: clock.clone(),
        commands: tx,
        osc: osc_addr,
        zenoh: zenoh.as_ref().map(|z| z.description.clone()),
    };
    ready(&handle);
    drop(handle);
    let played = session::play::run_live(
        rig,
        opts.target,
        live,
        &clock,
        control,
        opts.record.as_deref(),
    );
    done.store(true, Ordering::SeqCst);
    let _ = stop_net.send(());
    let _ = network.join();
    let _ = composer.join();
    let _ = faces.join();
    if let Some(z) = zenoh {
        z.join();
    }
    Ok(played?)
}

fn secs(n: u64) -> f64 {
    n as f64 / SEC as f64
}

/// Where rig channel `i`'s command is now: its loop's last target, else
/// where the face puts it.
fn last_target(rig: &Rig, live: &LiveInput, i: usize, values: &[f64]) -> f64 {
    let c = &rig.channels[i];
    let k = rig.buses[c.bus].channels.iter().position(|&j| j == i);
    k.and_then(|k| {
        live.with_snapshot(c.bus, |s| s.targets.get(k).copied())
            .flatten()
    })
    .filter(|t| t.is_finite())
    .unwrap_or_else(|| c.map.eval(values))
}

/// The composer's thread: a step at every period and after each command.
#[allow(clippy::too_many_arguments)]
fn compose_loop(
    c: &mut Composer,
    rx: std_mpsc::Receiver<Prepared>,
    rig: &Rig,
    live: &LiveInput,
    clock: &RealClock,
    layers: &Mutex<Vec<LayerInfo>>,
    done: &AtomicBool,
    rate_hz: f64,
    wall_epoch: u64,
    control: &RunControl,
) {
    // The wall-clock grid of the fastest rate (the first bus ticks on it,
    // the others a fraction of a period later: `RunOptions::wall_epoch`).
    // Each step computes the face for the next grid point, ahead of it, so
    // the value a tick sends is the face at (about) the tick's own time and
    // a show's cue reaches the wire on the same tick on every figure.
    let period = ((SEC as f64 / rate_hz).round() as u64).max(1);
    let next_tick = |now: u64| now + 1 + grid_wait(wall_epoch + now + 1, period);
    // Woken this far ahead of each tick: a composer that wakes a few ms
    // late on a loaded machine still has the face ready for its tick. A
    // stream frame or command wakes it at once whenever it comes.
    let ahead = period * 4 / 5;
    // The bus threads report what the system refused; this one is quiet.
    let _ = crate::control::rt::make_realtime_at(crate::control::rt::COMPOSER_PRIORITY);
    let mut published = 0u64;
    let mut jogs = Jogs::new(rig);
    let mut values: Vec<f64> = vec![0.0; rig.params.len()];
    let mut last = clock.now();
    while !done.load(Ordering::SeqCst) {
        let now = clock.now();
        let mut wake = next_tick(now).saturating_sub(ahead);
        if wake <= now {
            wake += period;
        }
        let wait = Duration::from_nanos(wake - now);
        let mut take = |p: Prepared, now: u64| match p {
            Prepared::Jog(cmd) => {
                let from = match &cmd {
                    Command::Jog { channel, .. } | Command::Sweep { channel, .. }
                        if *channel < rig.channels.len() =>
                    {
                        last_target(rig, live, *channel, &values)
                    }
                    _ => f64::NAN,
                };
                jogs.apply(&cmd, from);
            }
            p => c.apply(p, secs(now)),
        };
        match rx.recv_timeout(wait) {
            Ok(p) => {
                let now = clock.now();
                take(p, now);
                // Every command already waiting is taken before the step.
                while let Ok(p) = rx.try_recv() {
                    take(p, now);
                }
            }
            Err(std_mpsc::RecvTimeoutError::Timeout) => {}
            // Nothing can send any more (the network ended): keep the face
            // composed until the run ends.
            Err(std_mpsc::RecvTimeoutError::Disconnected) => {
                std::thread::sleep(wait);
            }
        }
        let now = clock.now();
        values.copy_from_slice(c.step(secs(next_tick(now))));
        if c.take_stop() {
            control.stop(StopReason::Client);
        }
        jogs.step(secs(now.saturating_sub(last)), |i| {
            rig.channels[i].map.eval(&values)
        });
        last = now;
        live.update_with_overrides(&values, jogs.overrides(), now);
        // The status's layer list, ten times a second.
        if now.saturating_sub(published) >= SEC / 10 {
            published = now;
            if let Ok(mut l) = layers.lock() {
                *l = c.layers(secs(now));
            }
        }
    }
}

/// Clips waiting for synthesis; past this a new emotion or document is
/// dropped (and said so in the log) rather than queued without bound.
pub const SYNTH_QUEUE: usize = 16;

/// Turn commands into what the composer takes. Streams, gaze, neutral and
/// the stops go on at once; emotions and documents are synthesised in
/// order on tokio's blocking pool, so neither the network, the composer
/// nor a stream waits for a long document. A `neutral` cancels the clips
/// still being synthesised (each is tagged with the count of neutrals
/// before it and dropped if another came since).
async fn prepare(
    mut rx: mpsc::Receiver<Command>,
    out: std_mpsc::Sender<Prepared>,
    control: Arc<RunControl>,
) {
    let neutrals = Arc::new(AtomicU64::new(0));
    let (clip_tx, mut clip_rx) = mpsc::channel::<(u64, Command)>(SYNTH_QUEUE);
    {
        let (out, neutrals) = (out.clone(), neutrals.clone());
        tokio::spawn(async move {
            while let Some((n, c)) = clip_rx.recv().await {
                match tokio::task::spawn_blocking(move || synthesize(c)).await {
                    Ok(Ok(p)) if neutrals.load(Ordering::SeqCst) == n => {
                        if out.send(p).is_err() {
                            return;
                        }
                    }
                    Ok(Ok(_)) => {}
                    Ok(Err(e)) => eprintln!("animatron: serve: {e}"),
                    Err(_) => eprintln!("animatron: serve: a synthesis failed"),
                }
            }
        });
    }
    while let Some(cmd) = rx.recv().await {
        let p = match cmd {
            Command::Faps(v) => Prepared::Faps(v),
            Command::Baps(v) => Prepared::Baps(v),
            Command::Gaze { yaw_deg, pitch_deg } => Prepared::Gaze { yaw_deg, pitch_deg },
            Command::Neutral => {
                neutrals.fetch_add(1, Ordering::SeqCst);
                Prepared::Neutral
            }
            Command::Stop => {
                control.stop(StopReason::Client);
                continue;
            }
            Command::Estop => {
                control.abort();
                continue;
            }
            c @ (Command::Jog { .. } | Command::Sweep { .. }) => Prepared::Jog(c),
            c @ (Command::Emotion { .. } | Command::Perform { .. }) => {
                let n = neutrals.load(Ordering::SeqCst);
                if clip_tx.try_send((n, c)).is_err() {
                    eprintln!(
                        "animatron: serve: {SYNTH_QUEUE} clips are waiting for synthesis; one more was dropped"
                    );
                }
                continue;
            }
        };
        if out.send(p).is_err() {
            return;
        }
    }
}

/// Synthesise an emotion or a document into a clip.
pub fn synthesize(c: Command) -> Result<Prepared, LiveError> {
    let err = |e: synth::SynthError| LiveError::Synth(e.to_string());
    match c {
        Command::Emotion {
            what,
            intensity,
            duration,
            expressivity,
        } => {
            let spec = match &what {
                EmotionRef::Word(w) => w.clone(),
                EmotionRef::Point {
                    activation,
                    angle_deg,
                } => format!("{activation}@{angle_deg}"),
            };
            let opts = Options {
                expressivity,
                // The idle layer blinks.
                blinks: false,
                ..Options::default()
            };
            let total = duration.unwrap_or(HOLD_TOTAL_S);
            let (fap, bap) = synth::synthesize_emotion(&spec, Some(intensity), Some(total), &opts)
                .map_err(err)?;
            Ok(Prepared::Clip {
                slot: Slot::Expression,
                name: spec,
                timeline: Timeline {
                    fap: Some(fap),
                    bap: Some(bap),
                },
                hold_at: duration.is_none().then_some(HOLD_AT_S),
            })
        }
        Command::Perform { document, timing } => {
            let timing = timing
                .map(|t| Timing::parse(&t, "timing"))
                .transpose()
                .map_err(err)?;
            let opts = Options {
                timing,
                blinks: false,
                ..Options::default()
            };
            let (fap, bap) =
                synth::synthesize_apml(&document, "document.xml", &opts).map_err(err)?;
            Ok(Prepared::Clip {
                slot: Slot::Document,
                name: "document".into(),
                timeline: Timeline {
                    fap: Some(fap),
                    bap: Some(bap),
                },
                hold_at: None,
            })
        }
        other => Err(LiveError::Synth(format!("{other:?} is not synthesised"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beyond_loopback_needs_a_token() {
        let lan: SocketAddr = "192.168.1.20:7480".parse().unwrap();
        assert!(matches!(
            check_listen(&lan, None),
            Err(LiveError::Insecure(_))
        ));
        assert!(check_listen(&lan, Some("")).is_err());
        assert!(check_listen(&lan, Some("s3cret")).is_ok());
        assert!(check_listen(&"127.0.0.1:0".parse().unwrap(), None).is_ok());
        assert!(check_listen(&"[::1]:7480".parse().unwrap(), None).is_ok());
    }

    #[test]
    fn streams_pass_a_synthesis_and_a_neutral_cancels_it() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let (tx, rx) = mpsc::channel(QUEUE);
        let (out, got) = std_mpsc::channel();
        let control = RunControl::new();
        let seen = rt.block_on(async {
            tokio::spawn(prepare(rx, out, control.clone()));
            // A minute of speech: its synthesis takes a while.
            let doc = crate::synth::long_document(60.0);
            tx.send(Command::Perform {
                document: doc,
                timing: None,
            })
            .await
            .unwrap();
            tx.send(Command::Faps(vec![(3, 300.0)])).await.unwrap();
            tx.send(Command::Neutral).await.unwrap();
            tx.send(Command::Emotion {
                what: EmotionRef::Word("joy".into()),
                intensity: 0.5,
                duration: Some(1.0),
                expressivity: Default::default(),
            })
            .await
            .unwrap();
            drop(tx);
            // Until the emotion (synthesised after the document) is out.
            let mut seen: Vec<String> = Vec::new();
            let give_up = tokio::time::Instant::now() + Duration::from_secs(120);
            while !seen.iter().any(|s| s.starts_with("clip joy")) {
                assert!(tokio::time::Instant::now() < give_up, "{seen:?}");
                tokio::time::sleep(Duration::from_millis(20)).await;
                seen.extend(got.try_iter().map(|p| match p {
                    Prepared::Clip { name, .. } => format!("clip {name}"),
                    Prepared::Faps(_) => "faps".into(),
                    Prepared::Neutral => "neutral".into(),
                    other => format!("{other:?}"),
                }));
            }
            seen
        });
        // The frame did not wait for the document; the neutral dropped the
        // document asked before it, not the emotion asked after.
        assert_eq!(seen, ["faps", "neutral", "clip joy"]);
    }

    #[test]
    fn an_emotion_without_duration_holds() {
        let c = Command::Emotion {
            what: EmotionRef::Word("joy".into()),
            intensity: 0.8,
            duration: None,
            expressivity: Default::default(),
        };
        let Prepared::Clip {
            hold_at, timeline, ..
        } = synthesize(c).unwrap()
        else {
            panic!()
        };
        assert_eq!(hold_at, Some(HOLD_AT_S));
        assert!(timeline.duration() >= HOLD_TOTAL_S - 0.1);
    }
}
