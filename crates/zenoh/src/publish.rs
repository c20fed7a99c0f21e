//! A run on Zenoh: an [`Observer`] of the pipeline that turns each frame, command and state
//! change into JSON samples and hands them to a thread of its own, which owns the Zenoh session,
//! the publishers, the liveliness token, the `info` queryable and the control subscriber.
//!
//! The pipeline's side is a serialisation and a `try_send` into a bounded queue: a full queue
//! (a dead link, a slow network) drops the sample and counts it, and the publisher thread puts
//! with congestion control `Drop`. The pipeline never waits for the network.

use crate::{key, linked, open, Join, Mode, ZenohError};
use diversign_pipeline::control::{parse_authorised, ControlRequest, Origin};
use diversign_pipeline::wire::{self, Phase, RunInfo, StateChange, VehicleSample};
use diversign_pipeline::{CommandEvent, EndEvent, FrameEvent, Observer, PipelineError};
use serde::Serialize;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, Sender, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// Samples waiting for the publisher thread at most.
pub const QUEUE: usize = 1024;
/// Fewest milliseconds between two `vehicle` samples (ten a second at most).
pub const VEHICLE_MIN_MS: u64 = 100;
/// Most milliseconds between two `vehicle` samples (one a second at least).
pub const VEHICLE_MAX_MS: u64 = 1000;
/// Most milliseconds between two `state` samples (a watcher that joins mid-run hears the state
/// within a second even when it does not change).
pub const STATE_MAX_MS: u64 = 1000;
/// Milliseconds between two looks of the publisher thread at its queue (the delay it adds).
pub const POLL_MS: u64 = 2;

/// The topics a run publishes, under `diversign/NAME/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// Every frame.
    Recognition,
    /// Changes of the logic's phase.
    State,
    /// Every command.
    Command,
    /// Setpoint and vehicle status.
    Vehicle,
    /// The end of the run.
    End,
    /// Answers to controls.
    ControlResult,
}

impl Topic {
    /// Every topic, in the order of the publishers.
    pub const ALL: [Topic; 6] =
        [Topic::Recognition, Topic::State, Topic::Command, Topic::Vehicle, Topic::End, Topic::ControlResult];

    /// The key chunk(s) after `diversign/NAME/`.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Recognition => "recognition",
            Topic::State => "state",
            Topic::Command => "command",
            Topic::Vehicle => "vehicle",
            Topic::End => "end",
            Topic::ControlResult => "control/result",
        }
    }
}

impl std::str::FromStr for Topic {
    type Err = String;

    /// The topic of a key chunk (`recognition`, …, `control/result`).
    fn from_str(s: &str) -> Result<Topic, String> {
        Topic::ALL.into_iter().find(|t| t.name() == s).ok_or_else(|| {
            format!("no topic {s:?}: expected recognition, state, command, vehicle, end or control/result")
        })
    }
}

enum Msg {
    Put(Topic, Vec<u8>),
    Stop,
}

pub use crate::front::PublishOptions;

/// Counters of the publisher.
#[derive(Debug, Default)]
pub struct Stats {
    /// Samples handed to zenoh.
    pub sent: AtomicU64,
    /// Samples dropped (the queue was full, or zenoh refused them).
    pub dropped: AtomicU64,
    /// Nanoseconds of each put on the publisher thread (the last 100 000).
    pub put_ns: Mutex<Vec<u64>>,
}

/// A run's publisher.
pub struct Publisher {
    tx: SyncSender<Msg>,
    done: Receiver<()>,
    thread: Option<std::thread::JoinHandle<()>>,
    controls: Receiver<ControlRequest>,
    stats: Arc<Stats>,
    /// The last `state` sample, and when it went.
    last_state: Option<(Instant, Phase)>,
    /// The last `vehicle` sample, and when it went.
    last_vehicle: Option<(Instant, VehicleSample)>,
    frame_ns: Vec<u64>,
}

impl Publisher {
    /// Opens the session and starts publishing as `opts.name`.
    pub fn start(opts: PublishOptions) -> Result<Publisher, ZenohError> {
        crate::check_name(&opts.name)?;
        // A peer or router opens at once (a bad listen address is an error before the run
        // starts); a client needs its router, and its thread keeps trying while the run goes on.
        let session = match opts.join.mode {
            Mode::Client => {
                crate::config(&opts.join)?;
                None
            }
            _ => Some(open(&opts.join)?),
        };
        let (tx, rx) = sync_channel(QUEUE);
        let (ctl_tx, ctl_rx) = std::sync::mpsc::channel();
        let (done_tx, done) = sync_channel(1);
        let stats = Arc::new(Stats::default());
        let st = Arc::clone(&stats);
        let thread = std::thread::Builder::new()
            .name("zenoh-publish".into())
            .spawn(move || {
                let session = match session {
                    Some(s) => s,
                    None => match open_retrying(&opts.join, &rx, &st) {
                        Some(s) => s,
                        None => return,
                    },
                };
                publish_loop(session, &opts, &rx, &ctl_tx, &st, &done_tx)
            })
            .map_err(ZenohError::z)?;
        Ok(Publisher {
            tx,
            done,
            thread: Some(thread),
            controls: ctl_rx,
            stats,
            last_state: None,
            last_vehicle: None,
            frame_ns: Vec::new(),
        })
    }

    /// Hands a sample to the publisher thread; a full queue drops it (counted).
    pub fn send(&self, topic: Topic, v: &impl Serialize) {
        let Ok(bytes) = serde_json::to_vec(v) else { return };
        match self.tx.try_send(Msg::Put(topic, bytes)) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The counters.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Nanoseconds the observer spent on each frame so far (serialising and queueing).
    pub fn frame_ns(&self) -> &[u64] {
        &self.frame_ns
    }

    /// Stops publishing (the liveliness token goes away) and closes the session.
    ///
    /// Bounded: once the last samples are out and the token is gone, the session's own closing
    /// (which waits up to 10 s for a stalled peer) is left to finish in the background.
    pub fn close(&mut self) {
        let _ = self.tx.send(Msg::Stop);
        if let Some(t) = self.thread.take() {
            if self.done.recv_timeout(Duration::from_secs(5)).is_ok() || t.is_finished() {
                // Give the session a moment to close cleanly; never wait for a stalled peer.
                let until = Instant::now() + Duration::from_millis(500);
                while !t.is_finished() && Instant::now() < until {
                    std::thread::sleep(Duration::from_millis(10));
                }
                if t.is_finished() {
                    let _ = t.join();
                }
            }
        }
    }

    fn vehicle_due(&self, f: &FrameEvent) -> bool {
        match &self.last_vehicle {
            Some((at, l)) => {
                let ms = at.elapsed().as_millis() as u64;
                let changed = l.setpoint != f.setpoint || l.pose != f.pose || l.status != f.vehicle;
                (ms >= VEHICLE_MIN_MS && changed) || ms >= VEHICLE_MAX_MS
            }
            None => true,
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.close();
    }
}

impl diversign_pipeline::session::Outlet for Publisher {
    /// Controls received over Zenoh (with `--zenoh-control`) since the last call.
    fn take_controls(&mut self) -> Vec<ControlRequest> {
        self.controls.try_iter().collect()
    }

    fn published(&self) -> Option<diversign_pipeline::session::Published> {
        use std::sync::atomic::Ordering;
        Some(diversign_pipeline::session::Published {
            frame_ns: self.frame_ns().to_vec(),
            sent: self.stats.sent.load(Ordering::Relaxed),
            dropped: self.stats.dropped.load(Ordering::Relaxed),
        })
    }

    fn close(&mut self) {
        Publisher::close(self);
    }
}

impl Observer for Publisher {
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        let s = Instant::now();
        self.send(Topic::Recognition, &wire::recognition_boxes(f));
        for c in f.commands {
            self.send(Topic::Command, &wire::command(c));
        }
        let phase = wire::phase(f);
        let due = match &self.last_state {
            Some((at, last)) => *last != phase || at.elapsed() >= Duration::from_millis(STATE_MAX_MS),
            None => true,
        };
        if due {
            self.send(Topic::State, &StateChange { t: f.t.secs(), phase: phase.clone() });
            self.last_state = Some((Instant::now(), phase));
        }
        if self.vehicle_due(f) {
            let v = VehicleSample {
                t: f.t.secs(),
                setpoint: f.setpoint,
                pose: f.pose,
                status: f.vehicle.clone(),
            };
            self.send(Topic::Vehicle, &v);
            self.last_vehicle = Some((Instant::now(), v));
        }
        if self.frame_ns.len() < 1_000_000 {
            self.frame_ns.push(s.elapsed().as_nanos() as u64);
        }
        Ok(())
    }

    fn command(&mut self, c: &CommandEvent) -> Result<(), PipelineError> {
        self.send(Topic::Command, &wire::command(c));
        Ok(())
    }

    fn end(&mut self, e: &EndEvent) -> Result<(), PipelineError> {
        self.send(Topic::End, &wire::end(e));
        Ok(())
    }
}

/// Why a control over Zenoh is refused without `--zenoh-control`.
pub const REFUSED: &str =
    "controls over Zenoh are refused: start the run with --zenoh-control to accept them";

/// The publisher thread's side: the session's publishers, the counters, the controls owed an
/// answer, the link state.
struct Link<'a> {
    session: &'a zenoh::Session,
    opts: &'a PublishOptions,
    pubs: Vec<zenoh::pubsub::Publisher<'static>>,
    stats: &'a Stats,
    pending: Vec<Receiver<Result<Value, String>>>,
    told_refused: bool,
    next_check: Instant,
    was_linked: bool,
}

impl Link<'_> {
    /// Puts one sample (congestion control Drop: never waits for a slow link).
    fn put(&self, t: Topic, bytes: Vec<u8>) {
        let s = Instant::now();
        // `pubs` was declared in the order of `Topic::ALL`, which is the declaration order.
        let ok = self.pubs[t as usize].put(bytes).wait().is_ok();
        let ns = s.elapsed().as_nanos() as u64;
        if let Ok(mut v) = self.stats.put_ns.lock() {
            if v.len() < 100_000 {
                v.push(ns);
            }
        }
        let c = if ok { &self.stats.sent } else { &self.stats.dropped };
        c.fetch_add(1, Ordering::Relaxed);
    }

    fn result(&self, v: Value) {
        self.put(Topic::ControlResult, v.to_string().into_bytes());
    }

    /// Puts what the pipeline queued; false once it said stop (or went away).
    fn drain_queue(&self, rx: &Receiver<Msg>) -> bool {
        loop {
            match rx.try_recv() {
                Ok(Msg::Put(t, b)) => self.put(t, b),
                Ok(Msg::Stop) | Err(TryRecvError::Disconnected) => return false,
                Err(TryRecvError::Empty) => return true,
            }
        }
    }

    /// A control heard on `…/control`: refused without `--zenoh-control`, else handed to the run.
    fn control(&mut self, body: &[u8], controls: &Sender<ControlRequest>) {
        let Some(token) = self.opts.control_token.as_deref() else {
            if !self.told_refused {
                eprintln!("zenoh: a control arrived on {}: {REFUSED}", key(&self.opts.name, "control"));
                self.told_refused = true;
            }
            return self.result(json!({"ok": false, "error": REFUSED}));
        };
        match parse_authorised(body, Some(token)) {
            Ok(c) => {
                let (req, answer) = ControlRequest::new(c, Origin::Zenoh);
                if controls.send(req).is_ok() {
                    self.pending.push(answer);
                }
            }
            Err(e) => self.result(json!({"ok": false, "error": e})),
        }
    }

    /// Publishes the run's answers to controls that have one now.
    fn answer_pending(&mut self) {
        let mut pending = std::mem::take(&mut self.pending);
        pending.retain(|a| match a.try_recv() {
            Ok(Ok(mut v)) => {
                if let Value::Object(m) = &mut v {
                    m.insert("ok".into(), json!(true));
                }
                self.result(v);
                false
            }
            Ok(Err(e)) => {
                self.result(json!({"ok": false, "error": e}));
                false
            }
            Err(TryRecvError::Empty) => true,
            Err(TryRecvError::Disconnected) => false,
        });
        self.pending = pending;
    }

    /// Every 2 s: says once when no router or peer is reachable, and when one is again.
    fn check_link(&mut self) {
        if Instant::now() < self.next_check {
            return;
        }
        self.next_check = Instant::now() + Duration::from_secs(2);
        let n = linked(self.session);
        if n == 0 && self.was_linked {
            let at = &self.opts.join.connect;
            eprintln!(
                "zenoh: no router or peer reachable{}; the run goes on and samples are dropped until one is",
                if at.is_empty() { String::new() } else { format!(" at {}", at.join(", ")) }
            );
        } else if n > 0 && !self.was_linked {
            eprintln!("zenoh: linked ({n} router(s)/peer(s))");
        }
        self.was_linked = n > 0;
    }
}

/// The `info` queryable: the run's configuration, with `run` (this session's id), which tells a
/// watcher that hears the vehicle again (a router restarted) whether it is the same run.
fn declare_info(
    session: &zenoh::Session,
    opts: &PublishOptions,
) -> zenoh::Result<zenoh::query::Queryable<()>> {
    let info = RunInfo { run: Some(session.zid().to_string()), ..opts.info.clone() };
    let info = serde_json::to_vec(&info).unwrap_or_default();
    session
        .declare_queryable(key(&opts.name, "info"))
        .callback(move |q| {
            let _ = q.reply(q.key_expr().clone(), info.clone()).encoding(Encoding::APPLICATION_JSON).wait();
        })
        .wait()
}

fn publish_loop(
    session: zenoh::Session,
    opts: &PublishOptions,
    rx: &Receiver<Msg>,
    controls: &Sender<ControlRequest>,
    stats: &Stats,
    done: &SyncSender<()>,
) {
    let name = &opts.name;
    warn_if_taken(&session, name);
    let declare = |t: &Topic| {
        session
            .declare_publisher(key(name, t.name()))
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .wait()
    };
    let pubs = match Topic::ALL.iter().map(declare).collect::<Result<Vec<_>, _>>() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("zenoh: cannot declare the publishers: {e}; the run goes on without publishing");
            return drain(rx, stats);
        }
    };
    let queryable = declare_info(&session, opts);
    let (ctl_tx, ctl_rx) = sync_channel::<Vec<u8>>(64);
    let control_sub = session
        .declare_subscriber(key(name, "control"))
        .callback(move |s| {
            let _ = ctl_tx.try_send(s.payload().to_bytes().into_owned());
        })
        .wait();
    // The token last: a watcher that sees it may at once ask `info` or send a control.
    let token = session.liveliness().declare_token(key(name, "alive")).wait();
    if let Err(e) = &token {
        eprintln!("zenoh: no liveliness token ({e}); watchers will not see this vehicle come and go");
    }
    let mut link = Link {
        session: &session,
        opts,
        pubs,
        stats,
        pending: Vec::new(),
        told_refused: false,
        next_check: Instant::now() + Duration::from_secs(2),
        was_linked: true,
    };
    loop {
        // Polled, not woken: a sender that woke this thread per sample would pay the wake-up
        // (and, on a busy CPU, be preempted by this thread's put) inside the frame.
        std::thread::sleep(Duration::from_millis(POLL_MS));
        if !link.drain_queue(rx) {
            break;
        }
        while let Ok(body) = ctl_rx.try_recv() {
            link.control(&body, controls);
        }
        link.answer_pending();
        link.check_link();
    }
    // The last samples (the `end`) go out before the token goes (declarations travel at a
    // higher priority than data and could overtake them), then the session closes.
    drop(control_sub);
    std::thread::sleep(Duration::from_millis(300));
    drop(queryable);
    drop(token);
    drop(link);
    std::thread::sleep(Duration::from_millis(100));
    let _ = done.try_send(());
    let _ = session.close().wait();
}

/// A client's session: tried every second while the run goes on (what it queues meanwhile is
/// dropped and counted), said once; `None` when the run ends first.
fn open_retrying(join: &Join, rx: &Receiver<Msg>, stats: &Stats) -> Option<zenoh::Session> {
    let mut told = false;
    loop {
        match open(join) {
            Ok(s) => {
                if told {
                    eprintln!("zenoh: linked to the router");
                }
                return Some(s);
            }
            Err(e) if !told => {
                eprintln!("zenoh: {e}; the run goes on, samples are dropped until the router answers");
                told = true;
            }
            Err(_) => {}
        }
        let until = Instant::now() + Duration::from_secs(1);
        while Instant::now() < until {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(Msg::Put(..)) => {
                    stats.dropped.fetch_add(1, Ordering::Relaxed);
                }
                Ok(Msg::Stop) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return None,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            }
        }
    }
}

/// Says when another run already publishes under this name (watchers could not tell the two
/// apart); asked before this run's own token exists.
fn warn_if_taken(session: &zenoh::Session, name: &str) {
    // The links come up in the background: give them a second.
    let until = Instant::now() + Duration::from_secs(1);
    while linked(session) == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
    }
    let Ok(replies) = session.liveliness().get(key(name, "alive")).timeout(Duration::from_millis(500)).wait()
    else {
        return;
    };
    if replies.recv().is_ok() {
        eprintln!(
            "zenoh: another run already publishes as diversign/{name}/: watchers cannot tell the two apart; give this run another --name"
        );
    }
}

fn drain(rx: &Receiver<Msg>, stats: &Stats) {
    while let Ok(m) = rx.recv() {
        match m {
            Msg::Put(..) => {
                stats.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Msg::Stop => return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_index_their_publishers_and_parse_back() {
        for (i, t) in Topic::ALL.iter().enumerate() {
            assert_eq!(*t as usize, i, "{t:?}");
            assert_eq!(t.name().parse::<Topic>(), Ok(*t));
        }
        assert_eq!(
            "alive".parse::<Topic>(),
            Err("no topic \"alive\": expected recognition, state, command, vehicle, end or control/result"
                .into())
        );
    }
}
