//! Zenoh: the live face's second transport, for the programs that decide
//! what a face shows from another machine (dialogue, perception), for the
//! figures of one show, and for ROS 2 through its Zenoh bridge
//! (docs/ros2.md). The same commands and status as the WebSocket, over
//! keys under `animatron/R/` for a figure named `R`:
//!
//! | key | what |
//! |---|---|
//! | `animatron/R/cmd` | subscribed: one JSON command, exactly the WebSocket's (`emotion`, `perform`, `faps`, `baps`, `gaze`, `neutral`, `stop`, `estop`, and a show's `show`); also a queryable: a `get` with the command as its payload is answered `{"type":"ok"}` or `{"type":"error","message":…}` |
//! | `animatron/R/faps`, `animatron/R/baps` | subscribed: binary frames ([`super::frames`]) for 100 Hz streams |
//! | `animatron/R/status` | published at `--zenoh-status-hz`: the WebSocket's status, plus the frame counts |
//! | `animatron/R/query/{rig,lexicon,layers,status,clock}` | queryables: the channel table, the emotion words, the layers now, one status, this figure's wall clock |
//!
//! ```text
//! Zenoh callbacks ─┬─ faps/baps ─► frames::decode ─► Command ─► try_send ─► serve's queue
//!                  └─ cmd, queries ─► inbox ─► the Zenoh thread ─► protocol::parse ─► blocking_send ─┘
//!                                                    └─► status every 1/status_hz s ─► put
//! ```
//!
//! Security, as the WebSocket's: loopback unless Zenoh's own user/password
//! authentication (`transport/auth/usrpwd`) is configured. Multicast
//! scouting is off unless a `--zenoh-config` file turns it on, so nothing
//! is announced on a LAN unasked. Every message is bounded and validated;
//! what a sender gets wrong is answered (queries) or summed up in the log
//! at most once a second (puts), never per message.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc as std_mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::sync::mpsc;
use zenoh::Wait;

use super::LiveError;
use super::command::Command;
use super::compose::Prepared;
use super::frames::{self, Kind, Sequence};
use super::protocol::{self, Message};
use super::server::{self, Shared};
use crate::control::RunControl;
use crate::control::clock::{Clock, SEC, wall_now};

/// Where a figure listens, and where a client connects, unless told.
/// Zenoh's own default port, on loopback.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// Status publications a second, unless told.
pub const DEFAULT_STATUS_HZ: f64 = 10.0;
/// The largest command taken (a long APML document fits), as the
/// WebSocket's largest message.
pub const MAX_COMMAND_BYTES: usize = server::MAX_MESSAGE_BYTES;
/// Commands and queries waiting for the Zenoh thread; past it they are
/// refused (and counted), never queued without bound.
pub const INBOX: usize = 256;
/// The longest figure name (the `R` of `animatron/R/...`).
pub const MAX_NAME: usize = 64;
/// Cues one show message may carry.
pub const MAX_CUES: usize = 1000;
/// The latest a show may start, from when it is sent.
pub const MAX_SHOW_LEAD_S: f64 = 3600.0;
/// The longest a show's cue list may run.
pub const MAX_SHOW_S: f64 = 86_400.0;

/// Where a Zenoh session goes: a config file, and endpoints that override
/// its own.
#[derive(Clone, Debug, Default)]
pub struct Endpoints {
    pub config: Option<PathBuf>,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

/// How `serve` joins Zenoh.
#[derive(Clone, Debug)]
pub struct ZenohOptions {
    pub endpoints: Endpoints,
    /// The figure's name: `R` in its keys.
    pub name: String,
    pub status_hz: f64,
    /// Publish the status as a ROS 2 `std_msgs/msg/String` (CDR), for
    /// subscribers through `zenoh-bridge-ros2dds`.
    pub ros: bool,
}

/// A figure's keys start with this.
pub fn prefix(name: &str) -> String {
    format!("animatron/{name}")
}

/// A figure name must be one chunk of a key expression: no `/`, no
/// wildcards, nothing Zenoh reserves. `*` (every figure) is taken where
/// `allow_all`.
pub fn check_name(name: &str, allow_all: bool) -> Result<(), LiveError> {
    let ok = !name.is_empty()
        && name.len() <= MAX_NAME
        && (allow_all && name == "*"
            || name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')));
    if ok {
        Ok(())
    } else {
        Err(LiveError::Zenoh(format!(
            "figure name `{name}`: expected 1 to {MAX_NAME} letters, digits, `-`, `_` or `.` (it is one chunk of the keys animatron/NAME/...){}",
            if allow_all {
                ", or `*` for every figure"
            } else {
                ""
            }
        )))
    }
}

/// The config a session opens with: the file's (or Zenoh's defaults),
/// then the endpoints given, then ours where the file is silent: peer
/// mode, multicast scouting off, a figure listening on
/// [`DEFAULT_ENDPOINT`] and a client connecting to it. Refused when it
/// would reach beyond loopback without user/password authentication.
pub fn session_config(e: &Endpoints, serving: bool) -> Result<zenoh::Config, LiveError> {
    let mut c = match &e.config {
        Some(p) => zenoh::Config::from_file(p)
            .map_err(|err| LiveError::Zenoh(format!("{}: {err}", p.display())))?,
        None => zenoh::Config::default(),
    };
    let defaults = zenoh::Config::default();
    let unset = |c: &zenoh::Config, key: &str| c.get_json(key).ok() == defaults.get_json(key).ok();
    let set = |c: &mut zenoh::Config, key: &str, v: Value| {
        c.insert_json5(key, &v.to_string())
            .map_err(|err| LiveError::Zenoh(format!("{key} = {v}: {err}")))
    };
    let endpoints = |flag: &str, list: &[String]| -> Result<Value, LiveError> {
        for s in list {
            s.parse::<zenoh::config::EndPoint>().map_err(|err| {
                LiveError::Zenoh(format!(
                    "{flag} {s}: {err}; expected an endpoint such as tcp/127.0.0.1:7447"
                ))
            })?;
        }
        Ok(json!(list))
    };
    if unset(&c, "mode") {
        set(&mut c, "mode", json!("peer"))?;
    }
    if !e.listen.is_empty() {
        let v = endpoints("--zenoh-listen", &e.listen)?;
        set(&mut c, "listen/endpoints", v)?;
    } else if unset(&c, "listen/endpoints") {
        // A client listens too (a peer does), on loopback only.
        let v = if serving {
            DEFAULT_ENDPOINT
        } else {
            "tcp/127.0.0.1:0"
        };
        set(&mut c, "listen/endpoints", json!([v]))?;
    }
    if !e.connect.is_empty() {
        let v = endpoints("--zenoh-connect", &e.connect)?;
        set(&mut c, "connect/endpoints", v)?;
    } else if !serving && unset(&c, "connect/endpoints") {
        set(&mut c, "connect/endpoints", json!([DEFAULT_ENDPOINT]))?;
    }
    if unset(&c, "scouting/multicast/enabled") {
        set(&mut c, "scouting/multicast/enabled", json!(false))?;
    }
    let beyond = exposure(&c);
    let authenticated = c
        .get_json("transport/auth/usrpwd/user")
        .is_ok_and(|u| u != "null");
    if !beyond.is_empty() && !authenticated {
        return Err(LiveError::Zenoh(format!(
            "{} reach beyond loopback: anyone who reaches them could move the face; configure Zenoh's user/password authentication (transport/auth/usrpwd in a --zenoh-config file; docs/live.md shows one), or keep to 127.0.0.1",
            beyond.join(", ")
        )));
    }
    Ok(c)
}

/// What in a config reaches beyond loopback: endpoints on other hosts, and
/// multicast scouting.
fn exposure(c: &zenoh::Config) -> Vec<String> {
    let mut out = Vec::new();
    for key in ["listen/endpoints", "connect/endpoints"] {
        let v: Value = c
            .get_json(key)
            .ok()
            .and_then(|j| serde_json::from_str(&j).ok())
            .unwrap_or(Value::Null);
        let mut list = Vec::new();
        strings(&v, &mut list);
        for s in list {
            if !loopback_endpoint(&s) {
                out.push(format!("{key} {s}"));
            }
        }
    }
    if c.get_json("scouting/multicast/enabled")
        .is_ok_and(|v| v == "true")
    {
        out.push("multicast scouting".into());
    }
    out
}

/// Every string in a JSON value (endpoints may sit in mode-dependent maps
/// and lists of lists).
fn strings(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        Value::Object(o) => o.values().for_each(|x| strings(x, out)),
        _ => {}
    }
}

/// `tcp/127.0.0.1:7447`, `tcp/[::1]:7447`, `tcp/localhost:7447` are
/// loopback; anything else (another host, `0.0.0.0`, `[::]`) is not.
pub fn loopback_endpoint(endpoint: &str) -> bool {
    let address = endpoint.split(['?', '#']).next().unwrap_or("");
    let Some((_, address)) = address.split_once('/') else {
        return false;
    };
    let host = match address.rsplit_once(':') {
        Some((h, _)) => h,
        None => address,
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Open a session.
pub fn open(config: zenoh::Config) -> Result<zenoh::Session, LiveError> {
    zenoh::open(config)
        .wait()
        .map_err(|e| LiveError::Zenoh(format!("cannot open a Zenoh session: {e}")))
}

/// What the Zenoh side has seen since it started, for its status.
#[derive(Debug, Default)]
pub struct Counts {
    pub faps: Mutex<Sequence>,
    pub baps: Mutex<Sequence>,
    /// Frames that broke the layout or a bound.
    pub bad_frames: AtomicU64,
    /// Frames and commands refused because a queue was full.
    pub dropped: AtomicU64,
    pub commands: AtomicU64,
    pub bad_commands: AtomicU64,
    /// The latest reason a frame or put command was refused.
    pub last_error: Mutex<Option<String>>,
}

impl Counts {
    fn json(&self) -> Value {
        let seq = |m: &Mutex<Sequence>| m.lock().map(|s| *s).unwrap_or_default();
        json!({
            "faps": seq(&self.faps),
            "baps": seq(&self.baps),
            "bad_frames": self.bad_frames.load(Ordering::Relaxed),
            "dropped": self.dropped.load(Ordering::Relaxed),
            "commands": self.commands.load(Ordering::Relaxed),
            "bad_commands": self.bad_commands.load(Ordering::Relaxed),
        })
    }

    fn refused(&self, what: String) {
        if let Ok(mut l) = self.last_error.lock() {
            *l = Some(what);
        }
    }
}

/// What reaches the Zenoh thread.
enum In {
    Put(Vec<u8>),
    Query(zenoh::query::Query, Ask),
}

#[derive(Clone, Copy)]
enum Ask {
    Cmd,
    Rig,
    Lexicon,
    Layers,
    Status,
    Clock,
}

impl Ask {
    const ALL: [Ask; 6] = [
        Ask::Cmd,
        Ask::Rig,
        Ask::Lexicon,
        Ask::Layers,
        Ask::Status,
        Ask::Clock,
    ];

    /// The key under the figure's prefix.
    fn key(self) -> &'static str {
        match self {
            Ask::Cmd => "cmd",
            Ask::Rig => "query/rig",
            Ask::Lexicon => "query/lexicon",
            Ask::Layers => "query/layers",
            Ask::Status => "query/status",
            Ask::Clock => "query/clock",
        }
    }
}

/// The Zenoh side of a running face.
pub struct Running {
    thread: std::thread::JoinHandle<()>,
    /// What `serve` prints: the keys and where.
    pub description: String,
}

impl Running {
    /// Wait for the thread (it ends with the run) and close the session.
    pub fn join(self) {
        let _ = self.thread.join();
    }
}

/// Join Zenoh for a face: declare its keys and start the thread that
/// serves them until `done`.
pub fn start(
    opts: &ZenohOptions,
    shared: Arc<Shared>,
    composer: std_mpsc::Sender<Prepared>,
    wall_epoch: u64,
    done: Arc<AtomicBool>,
) -> Result<Running, LiveError> {
    check_name(&opts.name, false)?;
    let config = session_config(&opts.endpoints, true)?;
    let listen = config.get_json("listen/endpoints").unwrap_or_default();
    let session = open(config)?;
    let p = prefix(&opts.name);
    let counts = Arc::new(Counts::default());
    let (inbox, rx) = std_mpsc::sync_channel::<In>(INBOX);
    let decl = |e: zenoh::Error| LiveError::Zenoh(format!("cannot declare {p}/...: {e}"));

    let mut subscribers = Vec::new();
    for (key, kind) in [("faps", Kind::Faps), ("baps", Kind::Baps)] {
        let (tx, counts) = (shared.tx.clone(), counts.clone());
        let sub = session
            .declare_subscriber(format!("{p}/{key}"))
            .callback(move |s: zenoh::sample::Sample| frame(kind, &s, &tx, &counts))
            .wait()
            .map_err(decl)?;
        subscribers.push(sub);
    }
    let put = {
        let (inbox, counts) = (inbox.clone(), counts.clone());
        session
            .declare_subscriber(format!("{p}/cmd"))
            .callback(move |s: zenoh::sample::Sample| {
                let bytes = s.payload().to_bytes();
                if bytes.len() > MAX_COMMAND_BYTES {
                    counts.bad_commands.fetch_add(1, Ordering::Relaxed);
                    counts.refused(format!(
                        "a {}-byte command, more than the {MAX_COMMAND_BYTES} taken",
                        bytes.len()
                    ));
                } else if inbox.try_send(In::Put(bytes.into_owned())).is_err() {
                    counts.dropped.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(decl)?
    };
    subscribers.push(put);
    let mut queryables = Vec::new();
    for ask in Ask::ALL {
        let (inbox, counts) = (inbox.clone(), counts.clone());
        let q = session
            .declare_queryable(format!("{p}/{}", ask.key()))
            .callback(move |q: zenoh::query::Query| {
                if inbox.try_send(In::Query(q, ask)).is_err() {
                    counts.dropped.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(decl)?;
        queryables.push(q);
    }
    let status = session
        .declare_publisher(format!("{p}/status"))
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .map_err(decl)?;
    let description = format!(
        "Zenoh: {p}/cmd, {p}/faps, {p}/baps, {p}/status, {p}/query/* (listening on {listen})"
    );
    let worker = Worker {
        shared,
        composer,
        counts,
        wall_epoch,
        name: opts.name.clone(),
        prefix: p.clone(),
        last_log: None,
        logged: 0,
    };
    let period = Duration::from_secs_f64(1.0 / opts.status_hz.clamp(0.1, 100.0));
    let ros = opts.ros;
    let thread = std::thread::Builder::new()
        .name("animatron-zenoh".into())
        .spawn(move || {
            let mut w = worker;
            let mut next = Instant::now();
            while !done.load(Ordering::SeqCst) {
                match rx.recv_timeout(next.saturating_duration_since(Instant::now())) {
                    Ok(In::Put(bytes)) => w.put(&bytes),
                    Ok(In::Query(q, ask)) => w.query(&q, ask),
                    Err(std_mpsc::RecvTimeoutError::Timeout) => {}
                    Err(std_mpsc::RecvTimeoutError::Disconnected) => break,
                }
                if Instant::now() >= next {
                    next += period;
                    let text = w.status().to_string();
                    let _ = if ros {
                        status.put(frames::cdr::from_string(&text)).wait()
                    } else {
                        status.put(text).wait()
                    };
                }
            }
            drop((subscribers, queryables, status));
            let _ = session.close().wait();
        })
        .map_err(LiveError::Thread)?;
    Ok(Running {
        thread,
        description,
    })
}

/// A frame from a subscriber callback: decoded, counted, queued. Only the
/// latest frame matters, so a full queue drops it (and counts it) rather
/// than holding up Zenoh's own thread.
fn frame(kind: Kind, s: &zenoh::sample::Sample, tx: &mpsc::Sender<Command>, counts: &Counts) {
    let payload = s.payload().to_bytes();
    let decoded = if frames::cdr::is_cdr(&payload) {
        frames::cdr::bytes(&payload).and_then(|b| frames::decode(kind, b))
    } else {
        frames::decode(kind, &payload)
    };
    match decoded {
        Ok(f) => {
            let seq = match kind {
                Kind::Faps => &counts.faps,
                Kind::Baps => &counts.baps,
            };
            if let Ok(mut q) = seq.lock() {
                q.saw(f.sequence);
            }
            if tx.try_send(f.command).is_err() {
                counts.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        Err(e) => {
            counts.bad_frames.fetch_add(1, Ordering::Relaxed);
            counts.refused(format!("{}: {e}", s.key_expr()));
        }
    }
}

struct Worker {
    shared: Arc<Shared>,
    composer: std_mpsc::Sender<Prepared>,
    counts: Arc<Counts>,
    wall_epoch: u64,
    name: String,
    prefix: String,
    last_log: Option<Instant>,
    logged: u64,
}

impl Worker {
    fn status(&self) -> Value {
        let mut s = server::status(&self.shared);
        s["zenoh"] = self.counts.json();
        s
    }

    /// A put on `cmd`: no one to answer, so a refusal is counted and
    /// summed up in the log.
    fn put(&mut self, bytes: &[u8]) {
        if let Err(e) = self.command(bytes, None) {
            self.counts.bad_commands.fetch_add(1, Ordering::Relaxed);
            self.counts.refused(e);
        }
        self.log_refusals();
    }

    /// At most one line a second on what was refused since the last.
    fn log_refusals(&mut self) {
        let refused = self.counts.bad_commands.load(Ordering::Relaxed)
            + self.counts.bad_frames.load(Ordering::Relaxed);
        if refused == self.logged
            || self
                .last_log
                .is_some_and(|t| t.elapsed().as_secs_f64() < 1.0)
        {
            return;
        }
        let last = self
            .counts
            .last_error
            .lock()
            .ok()
            .and_then(|l| l.clone())
            .unwrap_or_default();
        eprintln!(
            "animatron: zenoh: {} message(s) refused on animatron/{}/...; the latest: {last}",
            refused - self.logged,
            self.name
        );
        self.logged = refused;
        self.last_log = Some(Instant::now());
    }

    fn query(&mut self, q: &zenoh::query::Query, ask: Ask) {
        let reply = match ask {
            Ask::Cmd => {
                let bytes = q.payload().map(|p| p.to_bytes().into_owned());
                match bytes {
                    None => {
                        json!({"type": "error", "message": "a query on cmd carries the command as its payload"})
                    }
                    Some(b) if b.len() > MAX_COMMAND_BYTES => json!({"type": "error",
                        "message": format!("a {}-byte command, more than the {MAX_COMMAND_BYTES} taken", b.len())}),
                    Some(b) => match self.command(&b, Some(q)) {
                        // A show answers from its own thread once its cues are ready.
                        Ok(None) => return,
                        Ok(Some(v)) => v,
                        Err(e) => {
                            self.counts.bad_commands.fetch_add(1, Ordering::Relaxed);
                            json!({"type": "error", "message": e})
                        }
                    },
                }
            }
            Ask::Rig => {
                let r = server::rig_json(&self.shared);
                json!({"type": "rig", "name": r["name"], "file": r["file"],
                       "channels": r["channels"], "buses": r["buses"]})
            }
            Ask::Lexicon => {
                let r = server::rig_json(&self.shared);
                json!({"type": "lexicon", "words": r["words"], "archetypes": r["archetypes"]})
            }
            Ask::Layers => {
                let layers = self
                    .shared
                    .layers
                    .lock()
                    .map(|l| l.clone())
                    .unwrap_or_default();
                json!({"type": "layers", "layers": layers})
            }
            Ask::Status => self.status(),
            Ask::Clock => json!({"type": "clock", "wall_ns": wall_now(), "figure": self.name}),
        };
        // Our own key: the query's may be a wildcard (`animatron/*/cmd`).
        let key = format!("{}/{}", self.prefix, ask.key());
        let _ = q.reply(key, reply.to_string()).wait();
    }

    /// One command: queued for the face. `Ok(Some(reply))` to answer now,
    /// `Ok(None)` when a show's thread will answer `q`.
    fn command(
        &mut self,
        bytes: &[u8],
        q: Option<&zenoh::query::Query>,
    ) -> Result<Option<Value>, String> {
        // A std_msgs/String from ROS 2's bridge carries the JSON inside.
        let text = if frames::cdr::is_cdr(bytes) {
            frames::cdr::string(bytes)
                .map_err(|e| format!("{e} (a ROS 2 std_msgs/String is taken)"))?
        } else {
            std::str::from_utf8(bytes).map_err(|_| "a command is UTF-8 JSON text")?
        };
        if serde_json::from_str::<Value>(text)
            .ok()
            .is_some_and(|v| v["type"] == "show")
        {
            let plan = ShowPlan::parse(text)?;
            self.counts.commands.fetch_add(1, Ordering::Relaxed);
            let reply = self.play(plan, q.cloned());
            return Ok(reply);
        }
        let c = zenoh_command(text)?;
        self.counts.commands.fetch_add(1, Ordering::Relaxed);
        // The Zenoh thread is not tokio's: it may wait for room.
        self.shared
            .tx
            .blocking_send(c)
            .map_err(|_| "the face is stopping".to_string())?;
        Ok(Some(json!({"type": "ok"})))
    }

    /// Prepare a show's cues on a thread of their own (synthesis takes a
    /// while), hand them to the composer, answer, then carry out its stops.
    fn play(&mut self, plan: ShowPlan, q: Option<zenoh::query::Query>) -> Option<Value> {
        let key = format!("{}/cmd", self.prefix);
        let composer = self.composer.clone();
        let control = self.shared.control.clone();
        let clock = self.shared.clock.clone();
        let (epoch, name) = (self.wall_epoch, self.name.clone());
        let answered_later = q.is_some();
        let spawned = std::thread::Builder::new()
            .name("animatron-show".into())
            .spawn(move || {
                let reply = prepare_show(&plan, &composer, &control, &clock, epoch, &name);
                let text = match &reply {
                    Ok(v) => v.to_string(),
                    Err(e) => json!({"type": "error", "message": e}).to_string(),
                };
                if let Some(q) = &q {
                    let _ = q.reply(key, text).wait();
                }
                match reply {
                    Ok(v) => eprintln!(
                        "animatron: show `{}`: {} cue(s) ready; the show's clock reads {} µs behind ours (one way, latency included)",
                        plan.show, plan.cues.len(), v["seen_offset_us"]
                    ),
                    Err(e) => eprintln!("animatron: show `{}` refused: {e}", plan.show),
                }
            });
        match spawned {
            Ok(_) if answered_later => None,
            Ok(_) => Some(json!({"type": "ok"})),
            Err(e) => {
                Some(json!({"type": "error", "message": format!("cannot start a thread: {e}")}))
            }
        }
    }
}

/// A WebSocket message that is a command taken over Zenoh.
pub fn zenoh_command(text: &str) -> Result<Command, String> {
    match protocol::parse(text).map_err(|e| e.0)? {
        Message::Command(c @ (Command::Jog { .. } | Command::Sweep { .. })) => Err(format!(
            "{c:?} is the control room's; calibrate over the WebSocket"
        )),
        Message::Command(c) => Ok(c),
        Message::Status => {
            Err("ask animatron/R/query/status, or subscribe to animatron/R/status".into())
        }
        Message::Rig => Err("ask animatron/R/query/rig".into()),
        Message::Subscribe { .. } => Err("subscribe to animatron/R/status".into()),
        Message::Hello { .. } => {
            Err("Zenoh authenticates the session (transport/auth/usrpwd); no hello".into())
        }
        Message::Jog { .. } | Message::Sweep { .. } | Message::Calibration { .. } => {
            Err("calibration is the control room's, over the WebSocket".into())
        }
    }
}

/// A show's cues for this figure, as its `show` message gives them.
#[derive(Clone, Debug, PartialEq)]
pub struct ShowPlan {
    pub show: String,
    /// When the show sent it and when it starts, on this figure's wall
    /// clock (ns since the Unix epoch): the show corrected them by the
    /// offset it measured.
    pub sent_ns: u64,
    pub start_ns: u64,
    /// The figure's wall clock when the message arrived.
    pub received_ns: u64,
    pub cues: Vec<(f64, Command)>,
}

impl ShowPlan {
    /// `{"type":"show","show":NAME,"sent_ns":N,"start_ns":N,"cues":[{"at":S,"command":{...}}]}`,
    /// each cue's command validated as the WebSocket's.
    pub fn parse(text: &str) -> Result<ShowPlan, String> {
        let received_ns = wall_now();
        let v: Value = serde_json::from_str(text).map_err(|e| format!("malformed JSON: {e}"))?;
        let show = v["show"]
            .as_str()
            .filter(|s| !s.is_empty() && s.len() <= MAX_NAME)
            .ok_or(format!(
                "show: field `show`: expected a name of 1 to {MAX_NAME} bytes"
            ))?
            .to_string();
        let ns = |f: &str| {
            v[f].as_u64().ok_or(format!(
                "show: field `{f}`: expected ns since the Unix epoch"
            ))
        };
        let (sent_ns, start_ns) = (ns("sent_ns")?, ns("start_ns")?);
        let lead = (start_ns as f64 - received_ns as f64) / SEC as f64;
        if !(-1.0..=MAX_SHOW_LEAD_S).contains(&lead) {
            return Err(format!(
                "show `{show}`: it starts {lead:.3} s from now on this figure's clock; expected within {MAX_SHOW_LEAD_S} s ahead (are the clocks far apart?)"
            ));
        }
        let Some(list) = v["cues"].as_array() else {
            return Err(format!("show `{show}`: field `cues`: expected a list"));
        };
        if list.len() > MAX_CUES {
            return Err(format!(
                "show `{show}`: {} cues, more than the {MAX_CUES} one message may carry",
                list.len()
            ));
        }
        let mut cues = Vec::with_capacity(list.len());
        for (i, c) in list.iter().enumerate() {
            let at = c["at"]
                .as_f64()
                .filter(|a| (0.0..=MAX_SHOW_S).contains(a))
                .ok_or(format!(
                    "show `{show}`: cue {}: field `at`: expected seconds from the start, 0 to {MAX_SHOW_S}",
                    i + 1
                ))?;
            let cmd = zenoh_command(&c["command"].to_string())
                .map_err(|e| format!("show `{show}`: cue {} at {at} s: {e}", i + 1))?;
            if matches!(cmd, Command::Estop) {
                return Err(format!(
                    "show `{show}`: cue {}: estop is not a cue (it is for emergencies); use stop",
                    i + 1
                ));
            }
            cues.push((at, cmd));
        }
        Ok(ShowPlan {
            show,
            sent_ns,
            start_ns,
            received_ns,
            cues,
        })
    }

    /// Cue `at` on the run clock, seconds.
    fn run_time(&self, at: f64, epoch: u64) -> f64 {
        (self.start_ns as f64 - epoch as f64) / SEC as f64 + at
    }
}

/// Synthesise the cues and hand them to the composer, scheduled.
fn prepare_show(
    plan: &ShowPlan,
    composer: &std_mpsc::Sender<Prepared>,
    control: &RunControl,
    clock: &crate::control::clock::RealClock,
    epoch: u64,
    name: &str,
) -> Result<Value, String> {
    let began = Instant::now();
    let mut scheduled = Vec::with_capacity(plan.cues.len());
    for (at, c) in &plan.cues {
        let t = plan.run_time(*at, epoch);
        let p = match c.clone() {
            c @ (Command::Emotion { .. } | Command::Perform { .. }) => {
                super::serve::synthesize(c).map_err(|e| format!("cue at {at} s: {e}"))?
            }
            Command::Faps(v) => Prepared::Faps(v),
            Command::Baps(v) => Prepared::Baps(v),
            Command::Gaze { yaw_deg, pitch_deg } => Prepared::Gaze { yaw_deg, pitch_deg },
            Command::Neutral => Prepared::Neutral,
            Command::Stop => Prepared::Stop,
            // Refused by `ShowPlan::parse` (estop) or not a cue (jogs).
            _ => continue,
        };
        scheduled.push((t, p));
    }
    if control.state() != "running" {
        return Err("the face is stopping".into());
    }
    let now = clock.now() as f64 / SEC as f64;
    let late = scheduled.iter().filter(|(t, _)| *t < now).count();
    composer
        .send(Prepared::Scheduled(scheduled))
        .map_err(|_| "the face is stopping".to_string())?;
    Ok(json!({
        "type": "ok",
        "figure": name,
        "cues": plan.cues.len(),
        "late": late,
        "ready_ms": began.elapsed().as_secs_f64() * 1e3,
        "seen_offset_us": (plan.received_ns as f64 - plan.sent_ns as f64) / 1e3,
        "starts_in_s": (plan.start_ns as f64 - wall_now() as f64) / SEC as f64,
    }))
}

/// The client side: one query, every reply (key, text) until `timeout`.
pub fn ask(
    session: &zenoh::Session,
    key: &str,
    payload: Option<&str>,
    timeout: Duration,
) -> Result<Vec<(String, String)>, LiveError> {
    let mut get = session
        .get(key)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .target(zenoh::query::QueryTarget::All)
        .timeout(timeout);
    if let Some(p) = payload {
        get = get.payload(p.to_string());
    }
    let replies = get
        .wait()
        .map_err(|e| LiveError::Zenoh(format!("{key}: {e}")))?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        match r.result() {
            Ok(s) => out.push((
                s.key_expr().to_string(),
                s.payload()
                    .try_to_string()
                    .map(|t| t.into_owned())
                    .unwrap_or_default(),
            )),
            Err(e) => out.push((
                key.to_string(),
                json!({"type": "error", "message": e.payload().try_to_string().unwrap_or_default()})
                    .to_string(),
            )),
        }
    }
    Ok(out)
}

/// What a client says when no figure answered.
pub fn nobody(key: &str, endpoints: &Endpoints) -> LiveError {
    let at = if endpoints.connect.is_empty() {
        DEFAULT_ENDPOINT.to_string()
    } else {
        endpoints.connect.join(", ")
    };
    LiveError::Zenoh(format!(
        "no figure answered on {key}: is `animatron serve --zenoh` running and listening where this connects ({at})? give its endpoint with --zenoh-connect"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_endpoints_are_told_from_the_rest() {
        for e in [
            "tcp/127.0.0.1:7447",
            "tcp/127.0.0.5:0",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "tcp/127.0.0.1:7447#iface=lo",
        ] {
            assert!(loopback_endpoint(e), "{e}");
        }
        for e in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:0",
            "tcp/192.168.1.20:7447",
            "tcp/robot.local:7447",
            "udp/224.0.0.224:7446",
            "nonsense",
        ] {
            assert!(!loopback_endpoint(e), "{e}");
        }
    }

    #[test]
    fn our_defaults_keep_to_loopback_and_a_lan_needs_a_password() {
        let c = session_config(&Endpoints::default(), true).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(
            c.get_json("listen/endpoints").unwrap(),
            format!("[\"{DEFAULT_ENDPOINT}\"]")
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        let client = session_config(&Endpoints::default(), false).unwrap();
        assert_eq!(
            client.get_json("connect/endpoints").unwrap(),
            format!("[\"{DEFAULT_ENDPOINT}\"]")
        );
        let lan = Endpoints {
            listen: vec!["tcp/0.0.0.0:7447".into()],
            ..Endpoints::default()
        };
        let e = session_config(&lan, true).unwrap_err().to_string();
        assert!(
            e.contains("tcp/0.0.0.0:7447") && e.contains("usrpwd"),
            "{e}"
        );
        let bad = Endpoints {
            connect: vec!["tcp/nowhere".into()],
            ..Endpoints::default()
        };
        // Not an endpoint Zenoh can parse, or not loopback: refused either way.
        assert!(session_config(&bad, false).is_err());
    }

    #[test]
    fn a_config_file_with_a_password_may_listen_on_a_lan() {
        let dir = std::env::temp_dir().join(format!("animatron-zcfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("z.json5");
        std::fs::write(
            &f,
            r#"{ listen: { endpoints: ["tcp/0.0.0.0:7447"] },
                 transport: { auth: { usrpwd: { user: "show", password: "s3cret" } } } }"#,
        )
        .unwrap();
        let e = Endpoints {
            config: Some(f.clone()),
            ..Endpoints::default()
        };
        assert!(session_config(&e, true).is_ok());
        std::fs::write(&f, r#"{ scouting: { multicast: { enabled: true } } }"#).unwrap();
        let err = session_config(&e, true).unwrap_err().to_string();
        assert!(err.contains("multicast scouting"), "{err}");
        std::fs::write(&f, "{ mode: ").unwrap();
        let err = session_config(&e, true).unwrap_err().to_string();
        assert!(err.contains("z.json5"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn figure_names_are_one_key_chunk() {
        assert!(check_name("reference-head", false).is_ok());
        assert!(check_name("left_1.b", false).is_ok());
        for bad in ["", "a/b", "*", "**", "a$b", "a b", &"x".repeat(65)] {
            assert!(check_name(bad, false).is_err(), "{bad}");
        }
        assert!(check_name("*", true).is_ok());
    }

    #[test]
    fn a_show_message_is_validated_cue_by_cue() {
        let now = wall_now();
        let msg = |cues: Value, start: u64| {
            json!({"type": "show", "show": "twins", "sent_ns": now, "start_ns": start, "cues": cues})
                .to_string()
        };
        let ok = msg(
            json!([{"at": 0.5, "command": {"type": "emotion", "word": "joy", "intensity": 0.8}},
                   {"at": 2.0, "command": {"type": "gaze", "yaw_deg": 10, "pitch_deg": 0}},
                   {"at": 4.0, "command": {"type": "stop"}}]),
            now + 2 * SEC,
        );
        let p = ShowPlan::parse(&ok).unwrap();
        assert_eq!(p.cues.len(), 3);
        assert_eq!(p.start_ns, now + 2 * SEC);
        // Cue 2's time on a run clock whose zero was 10 s before the start.
        let epoch = now - 8 * SEC;
        assert!((p.run_time(2.0, epoch) - 12.0).abs() < 1e-6);
        let e = ShowPlan::parse(&msg(
            json!([{"at": 1, "command": {"type": "emotion", "word": "blorp"}}]),
            now,
        ))
        .unwrap_err();
        assert!(e.contains("cue 1 at 1 s"), "{e}");
        let e = ShowPlan::parse(&msg(json!([{"at": 1, "command": {"type": "estop"}}]), now))
            .unwrap_err();
        assert!(e.contains("estop is not a cue"), "{e}");
        let e = ShowPlan::parse(&msg(json!([]), now + 7200 * SEC)).unwrap_err();
        assert!(e.contains("clocks"), "{e}");
        let e = ShowPlan::parse(&msg(
            json!([{"at": -1, "command": {"type": "neutral"}}]),
            now,
        ))
        .unwrap_err();
        assert!(e.contains("field `at`"), "{e}");
    }
}
