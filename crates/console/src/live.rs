//! The live console of a run: an [`Observer`] of the pipeline that keeps the latest state for
//! `GET /api/state`, pushes one Server-Sent Event per frame and per command to `GET /api/events`,
//! hands frames to its own encoder thread for the annotated MJPEG stream (`GET /video.mjpeg`,
//! `GET /video.jpg`), and turns `POST /api/control` into [`ControlRequest`]s that the run's loop
//! takes between frames.
//!
//! The pipeline's thread only ever copies: the state under a short lock, events into per-client
//! bounded queues with `try_send` (a full queue loses the event for that client), a frame into a
//! latest-value slot (the encoder takes the newest, skipped frames are never encoded). A slow or
//! stalled browser loses frames; the pipeline does not wait for it.

use crate::http::{Handler, Reply, Request, Response, Server};
use crate::ConsoleError;
use diversign_core::image::RgbImage;
use diversign_pipeline::control::{
    check_token as authorise, parse_controls, ControlRequest, ControlView, Origin, TokenRefusal,
};
use diversign_pipeline::wire::{self, CommandRecord, EndRecord, LogicState, MarkRecord, Phase, Recognition};
use diversign_pipeline::{CommandEvent, EndEvent, FrameEvent, Observer, PipelineError};
use diversign_vehicle::{Setpoint, VehicleStatus};
pub use diversign_wire::{GestureCard, RunInfo};
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Commands kept for `/api/state` (older ones are counted, not listed).
pub const MAX_COMMANDS: usize = 1000;
/// Events queued per `/api/events` client before it loses events.
pub const EVENT_QUEUE: usize = 64;
/// `/api/events` clients at once.
pub const MAX_EVENT_CLIENTS: usize = 16;
/// `/video.mjpeg` clients at once.
pub const MAX_VIDEO_CLIENTS: usize = 8;
/// How long a control waits for the run's loop to take it.
pub const CONTROL_TIMEOUT: Duration = Duration::from_secs(5);

/// The logic's time windows, seconds (for the countdown bars).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Windows {
    /// Authorisation window after Hold.
    pub authorisation_s: f64,
    /// Tracking persistence without the diver in view.
    pub tracking_s: f64,
    /// Confirmation time per gesture.
    pub confirm_s: BTreeMap<String, f64>,
}

impl Windows {
    /// The windows in effect under the run's condition (`formed` raises the confirmations).
    pub fn of(p: &diversign_pipeline::Pipeline) -> Windows {
        let vocab = p.vocabulary();
        let s = p.settings().effective(vocab, p.config().condition);
        Windows {
            authorisation_s: s.auth_window_us as f64 / 1e6,
            tracking_s: s.track_persistence_us.unwrap_or(0) as f64 / 1e6,
            confirm_s: vocab
                .gestures()
                .iter()
                .zip(&s.confirm_us)
                .map(|(g, c)| (g.name.clone(), *c as f64 / 1e6))
                .collect(),
        }
    }
}

/// How the console is set up.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Controls need this token (`Authorization: Bearer T`); without one, only a loopback console
    /// may be started, and its controls are open to this machine.
    pub token: Option<String>,
    /// Width of the annotated video, pixels.
    pub video_width: u32,
    /// About the run.
    pub info: RunInfo,
    /// The logic's windows.
    pub windows: Windows,
    /// The recording in progress at the start, if any.
    pub recording: Option<String>,
    /// Where the run's recordings go (`--record-root`): browsed and downloaded under
    /// `/recordings/` (the recordings browser of `diversign serve`, read-only).
    pub recordings: Option<std::path::PathBuf>,
}

/// A running countdown of the logic.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Countdown {
    /// `authorisation`, `confirmation` or `tracking`.
    pub what: &'static str,
    /// Seconds left.
    pub left_s: f64,
    /// The whole window, seconds.
    pub window_s: f64,
}

/// The vehicle as the console shows it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VehicleView {
    /// The setpoint in force.
    pub setpoint: Setpoint,
    /// The simulator's pose `[north m, east m, depth m, heading rad]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose: Option<[f32; 4]>,
    /// The sink's status.
    #[serde(flatten)]
    pub status: VehicleStatus,
}

/// Recent arrival → command times, ms.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LatencyView {
    /// The last frame's.
    pub last: f64,
    /// Median of the last 100 frames.
    pub p50: f64,
    /// 95th percentile of the last 100 frames.
    pub p95: f64,
}

/// The recording, as the console shows it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RecordingView {
    /// Frames are being recorded.
    pub active: bool,
    /// Into this folder.
    pub dir: Option<String>,
    /// Markers written.
    pub marks: usize,
}

/// The state after a frame: one `frame` event, and `/api/state` without the command list.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameState {
    /// The frame, as recorded and published (its hands as boxes).
    #[serde(flatten)]
    pub recognition: Recognition,
    /// The logic's state, as published.
    #[serde(flatten)]
    pub phase: Phase,
    /// Frames processed so far.
    pub frames: usize,
    /// Frames in the source, when it knows.
    pub frames_total: Option<usize>,
    /// The running countdowns.
    pub countdowns: Vec<Countdown>,
    /// The last command.
    pub last_command: Option<CommandRecord>,
    /// The vehicle.
    pub vehicle: VehicleView,
    /// Frames per second processed (last 30 frames, wall clock).
    pub fps: f64,
    /// Frames the source dropped (processing behind a live source).
    pub dropped: u64,
    /// Latency.
    pub latency_ms: LatencyView,
    /// The recording.
    pub recording: RecordingView,
    /// Seconds since the source last delivered an image.
    pub frame_age_s: f64,
    /// The run is going on.
    pub running: bool,
    /// How it ended.
    pub end: Option<EndRecord>,
    /// What is wrong with the frame, if something is.
    pub problem: Option<String>,
}

/// `GET /api/state`.
#[derive(Clone, Debug, Serialize)]
pub struct LiveState {
    /// The latest frame's state.
    #[serde(flatten)]
    pub frame: FrameState,
    /// The commands of the run, oldest first (the last [`MAX_COMMANDS`]).
    pub commands: VecDeque<CommandRecord>,
    /// Commands issued in all (more than listed when over [`MAX_COMMANDS`]).
    pub commands_total: usize,
    /// About the run.
    pub info: RunInfo,
    /// The logic's windows.
    pub windows: Windows,
    /// Controls need a token.
    pub token_required: bool,
}

/// A frame waiting for the encoder.
struct VideoJob {
    /// What perception saw: the conditioned view when the frame was conditioned.
    image: RgbImage,
    /// The frame's width, pixels (the box's unit).
    frame_width: u32,
    hands: Vec<[[f32; 3]; 21]>,
    bbox: Option<[f32; 4]>,
    lines: Vec<String>,
}

#[derive(Default)]
struct Video {
    job: Mutex<Option<VideoJob>>,
    job_ready: Condvar,
    latest: Mutex<(u64, Option<Arc<Vec<u8>>>)>,
    encoded: Condvar,
    clients: AtomicUsize,
    /// Milliseconds since the console started of the last `/video.jpg`, plus one (0: never).
    snapshot_asked: AtomicU64,
    encoded_frames: AtomicU64,
}

struct Shared {
    state: Mutex<LiveState>,
    events: Mutex<Vec<SyncSender<Arc<str>>>>,
    events_lost: AtomicU64,
    video: Video,
    controls: Mutex<Sender<ControlRequest>>,
    token: Option<String>,
    loopback: bool,
    closed: AtomicBool,
    started: Instant,
    video_width: u32,
    recordings: Option<std::path::PathBuf>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    fn broadcast(&self, event: &str, data: &impl Serialize) {
        let mut clients = lock(&self.events);
        if clients.is_empty() {
            return;
        }
        let Ok(text) = serde_json::to_string(data) else { return };
        let msg: Arc<str> = Arc::from(format!("event: {event}\ndata: {text}\n\n"));
        clients.retain(|c| match c.try_send(Arc::clone(&msg)) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.events_lost.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
    }

    fn wants_video(&self) -> bool {
        if self.video.clients.load(Ordering::Relaxed) > 0 {
            return true;
        }
        let asked = self.video.snapshot_asked.load(Ordering::Relaxed);
        asked > 0 && (self.started.elapsed().as_millis() as u64 + 1).saturating_sub(asked) < 10_000
    }
}

/// The live console: its server, its encoder, and the controls it received.
pub struct LiveConsole {
    shared: Arc<Shared>,
    server: Option<Server>,
    encoder: Option<std::thread::JoinHandle<()>>,
    controls: Receiver<ControlRequest>,
    recent: VecDeque<Instant>,
    latencies: VecDeque<f64>,
    windows: Windows,
}

/// Checks a `--token`: 8 to 256 visible ASCII characters (it travels in an HTTP header).
pub fn check_token(t: &str) -> Result<(), ConsoleError> {
    let n = t.chars().count();
    if !(8..=256).contains(&n) {
        return Err(ConsoleError::Token(format!("{n} characters: use 8 to 256")));
    }
    if let Some(c) = t.chars().find(|c| !c.is_ascii_graphic()) {
        return Err(ConsoleError::Token(format!(
            "{c:?} is not allowed: use visible ASCII characters (no spaces)"
        )));
    }
    Ok(())
}

impl LiveConsole {
    /// Starts the console on `addr`. A non-loopback address needs a token.
    pub fn start(addr: SocketAddr, opts: LiveOptions) -> Result<LiveConsole, ConsoleError> {
        if let Some(t) = &opts.token {
            check_token(t)?;
        }
        if !addr.ip().is_loopback() && opts.token.is_none() {
            return Err(ConsoleError::NeedsToken(addr.to_string()));
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let state = LiveState {
            frame: FrameState {
                running: true,
                phase: Phase { state: LogicState::default(), ..Phase::default() },
                recognition: Recognition { label: "NONE".into(), ..Recognition::default() },
                recording: RecordingView {
                    active: opts.recording.is_some(),
                    dir: opts.recording.clone(),
                    marks: 0,
                },
                ..FrameState::default()
            },
            commands: VecDeque::new(),
            commands_total: 0,
            info: opts.info.clone(),
            windows: opts.windows.clone(),
            token_required: opts.token.is_some(),
        };
        let shared = Arc::new(Shared {
            state: Mutex::new(state),
            events: Mutex::new(Vec::new()),
            events_lost: AtomicU64::new(0),
            video: Video::default(),
            controls: Mutex::new(tx),
            token: opts.token.clone(),
            loopback: addr.ip().is_loopback(),
            closed: AtomicBool::new(false),
            started: Instant::now(),
            video_width: opts.video_width.clamp(16, 4096),
            recordings: opts.recordings.clone(),
        });
        let server = Server::start(addr, Arc::new(LiveHandler { shared: Arc::clone(&shared) }))?;
        let s2 = Arc::clone(&shared);
        let encoder = std::thread::Builder::new()
            .name("console-video".into())
            .spawn(move || encode_loop(&s2))
            .map_err(|e| ConsoleError::Bind { addr: addr.to_string(), why: e.to_string() })?;
        Ok(LiveConsole {
            shared,
            server: Some(server),
            encoder: Some(encoder),
            controls: rx,
            recent: VecDeque::new(),
            latencies: VecDeque::new(),
            windows: opts.windows,
        })
    }

    /// The address the console listens on.
    pub fn addr(&self) -> Option<SocketAddr> {
        self.server.as_ref().map(Server::addr)
    }

    /// Where to open the console and who may use its controls, for the operator.
    pub fn describe(&self) -> String {
        let shown = match self.addr() {
            Some(a) if a.ip().is_unspecified() => {
                format!("port {} on every interface of this machine", a.port())
            }
            Some(a) => format!("http://{a}/"),
            None => "stopped".into(),
        };
        let controls = if self.shared.token.is_some() {
            " (controls need the token)"
        } else {
            " (controls open to this machine)"
        };
        format!("{shown}{controls}")
    }

    /// Events lost by slow clients, and frames encoded, so far.
    pub fn counters(&self) -> (u64, u64) {
        (
            self.shared.events_lost.load(Ordering::Relaxed),
            self.shared.video.encoded_frames.load(Ordering::Relaxed),
        )
    }

    fn countdowns(&self, f: &FrameEvent) -> Vec<Countdown> {
        let t = f.t.secs();
        let st = &f.state;
        let ms = |s: f64| (s.max(0.0) * 1e3).round() / 1e3;
        let mut v = Vec::new();
        if let Some(dl) = st.auth_deadline {
            v.push(Countdown {
                what: "authorisation",
                left_s: ms(dl - t),
                window_s: self.windows.authorisation_s,
            });
        }
        if let (Some(g), Some(at)) = (st.confirming, f.confirms_at) {
            let w = self.windows.confirm_s.get(g).copied().unwrap_or(0.0);
            v.push(Countdown { what: "confirmation", left_s: ms(at - t), window_s: w });
        }
        if let Some(tu) = st.tracking_until {
            v.push(Countdown { what: "tracking", left_s: ms(tu - t), window_s: self.windows.tracking_s });
        }
        v
    }

    fn frame_state(&mut self, f: &FrameEvent) -> FrameState {
        let now = Instant::now();
        self.recent.push_back(now);
        while self.recent.len() > 30 {
            self.recent.pop_front();
        }
        let fps = match (self.recent.front(), self.recent.len()) {
            (Some(first), n) if n > 1 => (n - 1) as f64 / now.duration_since(*first).as_secs_f64().max(1e-9),
            _ => 0.0,
        };
        self.latencies.push_back(f.timings.total);
        while self.latencies.len() > 100 {
            self.latencies.pop_front();
        }
        let lat: Vec<f64> = self.latencies.iter().copied().collect();
        let q = |p| diversign_core::stats::quantile(&lat, p).unwrap_or(0.0);
        let r4 = |v: f64| (v * 1e4).round() / 1e4;
        FrameState {
            recognition: wire::recognition_boxes(f),
            phase: wire::phase(f),
            frames: f.index + 1,
            frames_total: f.frames_total,
            countdowns: self.countdowns(f),
            last_command: None,
            vehicle: VehicleView { setpoint: f.setpoint, pose: f.pose, status: f.vehicle.clone() },
            fps: (fps * 100.0).round() / 100.0,
            dropped: f.dropped,
            latency_ms: LatencyView { last: r4(f.timings.total), p50: r4(q(0.5)), p95: r4(q(0.95)) },
            recording: RecordingView::default(),
            frame_age_s: (f.frame_age_s * 100.0).round() / 100.0,
            running: true,
            end: None,
            problem: f.problem.map(str::to_string),
        }
    }

    fn offer_video(&self, f: &FrameEvent) {
        // A conditioned frame whose picture was not made (a viewer arrived after the pipeline
        // asked `wants_picture`) is skipped, not shown raw.
        if f.enhanced && f.seen.is_none() {
            return;
        }
        let Some(img) = f.seen.or(f.image) else { return };
        if !self.shared.wants_video() {
            return;
        }
        let job = VideoJob {
            image: img.clone(),
            frame_width: f.size.0,
            hands: f.hands.iter().map(|h| h.landmarks).collect(),
            bbox: f.prediction.bbox,
            lines: diversign_pipeline::annotate::overlay_lines(f),
        };
        *lock(&self.shared.video.job) = Some(job);
        self.shared.video.job_ready.notify_one();
    }

    fn push_commands<'a>(&self, cmds: impl Iterator<Item = &'a CommandEvent>) {
        for c in cmds {
            let item = wire::command(c);
            {
                let mut s = lock(&self.shared.state);
                s.commands.push_back(item.clone());
                s.commands_total += 1;
                while s.commands.len() > MAX_COMMANDS {
                    s.commands.pop_front();
                }
                s.frame.last_command = Some(item.clone());
            }
            self.shared.broadcast("command", &item);
        }
    }

    /// Stops serving (the port is freed).
    pub fn shutdown(&mut self) {
        self.shared.closed.store(true, Ordering::SeqCst);
        lock(&self.shared.events).clear();
        self.shared.video.job_ready.notify_all();
        self.shared.video.encoded.notify_all();
        self.server = None;
        if let Some(t) = self.encoder.take() {
            let _ = t.join();
        }
    }
}

impl diversign_pipeline::session::Outlet for LiveConsole {
    /// The controls posted since the last call (the run's loop applies and answers them).
    fn take_controls(&mut self) -> Vec<ControlRequest> {
        self.controls.try_iter().collect()
    }

    fn view(&self) -> Option<&dyn ControlView> {
        Some(self)
    }
}

impl ControlView for LiveConsole {
    /// The run's loop says how recording stands (after a control, or at the start); a new
    /// recording starts with no marks.
    fn set_recording(&self, active: bool, dir: Option<String>) {
        let mut s = lock(&self.shared.state);
        if active && (!s.frame.recording.active || s.frame.recording.dir != dir) {
            s.frame.recording.marks = 0;
        }
        s.frame.recording.active = active;
        s.frame.recording.dir = dir;
    }

    /// A marker was written.
    fn marked(&self, text: &str, t: f64) {
        lock(&self.shared.state).frame.recording.marks += 1;
        self.shared.broadcast("mark", &MarkRecord { t, mark: text.to_string() });
    }

    /// The run's loop says whether gesture control is paused.
    fn set_paused(&self, paused: bool) {
        lock(&self.shared.state).frame.phase.paused = paused;
    }
}

impl Drop for LiveConsole {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl Observer for LiveConsole {
    fn wants_picture(&self) -> bool {
        self.shared.wants_video()
    }

    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        let mut st = self.frame_state(f);
        self.push_commands(f.commands.iter());
        {
            let mut s = lock(&self.shared.state);
            st.recording = s.frame.recording.clone();
            st.last_command = s.frame.last_command.clone();
            s.frame = st.clone();
        }
        self.shared.broadcast("frame", &st);
        self.offer_video(f);
        Ok(())
    }

    fn command(&mut self, c: &CommandEvent) -> Result<(), PipelineError> {
        self.push_commands(std::iter::once(c));
        Ok(())
    }

    fn end(&mut self, e: &EndEvent) -> Result<(), PipelineError> {
        let end = wire::end(e);
        {
            let mut s = lock(&self.shared.state);
            s.frame.running = false;
            s.frame.end = Some(end.clone());
            s.frame.vehicle.setpoint = e.setpoint;
        }
        self.shared.broadcast("end", &end);
        Ok(())
    }
}

fn encode_loop(shared: &Shared) {
    let v = &shared.video;
    loop {
        let job = {
            let mut slot = lock(&v.job);
            loop {
                if shared.closed.load(Ordering::SeqCst) {
                    return;
                }
                if let Some(j) = slot.take() {
                    break j;
                }
                slot = v
                    .job_ready
                    .wait_timeout(slot, Duration::from_millis(500))
                    .map_or_else(|e| e.into_inner().0, |r| r.0);
            }
        };
        let small = diversign_media::annotate::fit(&job.image, job.frame_width, shared.video_width);
        let k = small.width as f32 / job.frame_width.max(1) as f32;
        let a = diversign_media::annotate::Annotation {
            hands: &job.hands,
            bbox: job.bbox.map(|b| b.map(|x| x * k)),
            lines: &job.lines,
        };
        let img = diversign_media::annotate::annotate(&small, &a);
        if let Ok(bytes) = diversign_media::annotate::encode_jpeg(&img, 75) {
            let mut l = lock(&v.latest);
            l.0 += 1;
            l.1 = Some(Arc::new(bytes));
            v.encoded_frames.fetch_add(1, Ordering::Relaxed);
            v.encoded.notify_all();
        }
    }
}

/// Answers the live console's routes.
struct LiveHandler {
    shared: Arc<Shared>,
}

/// Whether a `Host` header names this machine's loopback (a page from elsewhere that was made to
/// resolve to 127.0.0.1, "DNS rebinding", sends its own name).
pub fn loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split(']').next().unwrap_or(""),
        None => {
            host.rsplit_once(':')
                .map_or(host, |(h, p)| if p.bytes().all(|c| c.is_ascii_digit()) { h } else { host })
        }
    };
    name.eq_ignore_ascii_case("localhost")
        || name.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

impl Handler for LiveHandler {
    fn handle(&self, req: &Request) -> Reply {
        if self.shared.loopback && req.header("host").is_some_and(|h| !loopback_host(h)) {
            return Response::error(403, "this console answers only to localhost (Host header)").into();
        }
        let get = req.method == "GET";
        if let Some(rest) = req.path.strip_prefix("/recordings") {
            return self.recordings(req, rest);
        }
        match (req.path.as_str(), get) {
            ("/" | "/index.html", true) => {
                Response::new(200, "text/html; charset=utf-8", crate::assets::console_page()).into()
            }
            ("/icon.svg", true) => Response::new(200, "image/svg+xml", crate::assets::ICON).into(),
            ("/api/state", true) => {
                let s = lock(&self.shared.state);
                Response::new(200, "application/json", serde_json::to_string(&*s).unwrap_or_default()).into()
            }
            ("/api/events", true) => self.events(),
            ("/video.mjpeg", true) => self.mjpeg(),
            ("/video.jpg", true) => self.snapshot(),
            ("/register_service", true) => Response::json(200, &crate::assets::register_service()).into(),
            ("/cockpit_extras.json", true) => Response::json(200, &crate::assets::cockpit_extras()).into(),
            ("/api/control", false) if req.method == "POST" => self.control(req).into(),
            ("/api/control", _) => {
                Response::error(405, "POST a JSON object to /api/control").with("Allow", "POST").into()
            }
            (_, false) => Response::error(405, "this console answers GET (and POST /api/control)")
                .with("Allow", "GET")
                .into(),
            _ => Response::error(404, "no such page").into(),
        }
    }
}

impl LiveHandler {
    /// `/recordings/…`: the recordings browser over the run's `--record-root` (its page, list,
    /// sessions, frames and archives), read-only; an empty list before the first recording.
    fn recordings(&self, req: &Request, rest: &str) -> Reply {
        if rest.is_empty() {
            return Response::new(301, "text/plain", "see /recordings/")
                .with("Location", "/recordings/")
                .into();
        }
        let Some(rest) = rest.strip_prefix('/') else { return Response::error(404, "no such page").into() };
        let root = self.shared.recordings.as_deref().filter(|r| r.is_dir());
        let browser = root.and_then(|r| crate::offline::Browser::new(r).ok());
        // (The Host header was checked above when this console is on loopback.)
        let Some(browser) = browser.map(|b| b.on_loopback(self.shared.loopback)) else {
            return match rest {
                "" | "index.html" => {
                    Response::new(200, "text/html; charset=utf-8", crate::assets::browser_page()).into()
                }
                "api/sessions" => {
                    Response::json(200, &json!({"root": "", "sessions": [], "reports": []})).into()
                }
                _ => Response::error(404, "no recording yet").into(),
            };
        };
        let mut inner = req.clone();
        inner.path = format!("/{rest}");
        crate::http::Handler::handle(&browser, &inner)
    }

    fn control(&self, req: &Request) -> Response {
        let header = req
            .header("authorization")
            .and_then(|a| a.strip_prefix("Bearer "))
            .or_else(|| req.header("x-diversign-token"));
        // Without a header, a JSON body's "token" (what a Cockpit action can carry); a body that
        // does not parse is refused as tokenless, before anything else is said about it.
        let in_body = match header {
            None => diversign_pipeline::control::parse_with_token(&req.body).ok().and_then(|(_, t)| t),
            Some(_) => None,
        };
        match authorise(header.or(in_body.as_deref()), self.shared.token.as_deref()) {
            Ok(()) => {}
            Err(TokenRefusal::Missing) => {
                return Response::error(
                    401,
                    "controls need the console's token (Authorization: Bearer TOKEN, or \"token\" in the JSON body)",
                )
                .with("WWW-Authenticate", "Bearer")
            }
            Err(TokenRefusal::Wrong) => return Response::error(403, "wrong token"),
        }
        // A page elsewhere can post text/plain to a loopback port without asking; JSON needs a
        // preflight this console never grants.
        let ct = req.header("content-type").unwrap_or("");
        if !ct.to_ascii_lowercase().starts_with("application/json") {
            return Response::error(415, "send the control as Content-Type: application/json");
        }
        let controls = match parse_controls(&req.body) {
            Ok(c) => c,
            Err(e) => return Response::error(400, &e),
        };
        if self.shared.closed.load(Ordering::SeqCst) || !lock(&self.shared.state).frame.running {
            return Response::error(409, "the run has ended");
        }
        let (req, rx) = ControlRequest::new(controls, Origin::Console);
        if lock(&self.shared.controls).send(req).is_err() {
            return Response::error(409, "the run has ended");
        }
        match rx.recv_timeout(CONTROL_TIMEOUT) {
            Ok(Ok(mut v)) => {
                let s = lock(&self.shared.state);
                if let Value::Object(m) = &mut v {
                    m.insert("paused".into(), json!(s.frame.phase.paused));
                    m.insert("recording".into(), json!(s.frame.recording));
                    m.insert("ok".into(), json!(true));
                }
                Response::json(200, &v)
            }
            Ok(Err(e)) => Response::error(409, &e),
            Err(RecvTimeoutError::Timeout) => {
                Response::error(503, "the run did not take the control within 5 s (is the source stalled?)")
            }
            Err(RecvTimeoutError::Disconnected) => Response::error(409, "the run has ended"),
        }
    }

    fn events(&self) -> Reply {
        // A page opened after the run has ended gets the final state and the end, then the stream
        // closes (otherwise it would wait for events that never come).
        let ended = {
            let st = lock(&self.shared.state);
            st.frame.end.as_ref().map(|e| {
                (
                    serde_json::to_string(&*st).unwrap_or_default(),
                    serde_json::to_string(e).unwrap_or_default(),
                )
            })
        };
        if let Some((state, end)) = ended {
            return Reply::Stream(Box::new(move |s: &mut TcpStream| {
                s.write_all(b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\nretry: 1000\n\n")?;
                s.write_all(
                    format!("event: state\ndata: {state}\n\nevent: end\ndata: {end}\n\n").as_bytes(),
                )?;
                s.flush()
            }));
        }
        let (tx, rx) = std::sync::mpsc::sync_channel::<Arc<str>>(EVENT_QUEUE);
        {
            let mut clients = lock(&self.shared.events);
            if clients.len() >= MAX_EVENT_CLIENTS {
                return Response::error(503, "too many event clients").into();
            }
            clients.push(tx);
        }
        let first = serde_json::to_string(&*lock(&self.shared.state)).unwrap_or_default();
        let shared = Arc::clone(&self.shared);
        Reply::Stream(Box::new(move |s: &mut TcpStream| {
            s.write_all(b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\nretry: 1000\n\n")?;
            s.write_all(format!("event: state\ndata: {first}\n\n").as_bytes())?;
            s.flush()?;
            loop {
                match rx.recv_timeout(Duration::from_secs(15)) {
                    Ok(m) => s.write_all(m.as_bytes())?,
                    Err(RecvTimeoutError::Timeout) => s.write_all(b": keep-alive\n\n")?,
                    Err(RecvTimeoutError::Disconnected) => return s.flush(),
                }
                s.flush()?;
                if shared.closed.load(Ordering::SeqCst) {
                    return Ok(());
                }
            }
        }))
    }

    fn mjpeg(&self) -> Reply {
        let v = &self.shared.video;
        if v.clients.fetch_add(1, Ordering::SeqCst) >= MAX_VIDEO_CLIENTS {
            v.clients.fetch_sub(1, Ordering::SeqCst);
            return Response::error(503, "too many video clients").into();
        }
        let shared = Arc::clone(&self.shared);
        Reply::Stream(Box::new(move |s: &mut TcpStream| {
            let r = stream_mjpeg(&shared, s);
            shared.video.clients.fetch_sub(1, Ordering::SeqCst);
            r
        }))
    }

    fn snapshot(&self) -> Reply {
        let v = &self.shared.video;
        v.snapshot_asked.store(self.shared.started.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        let mut l = lock(&v.latest);
        let deadline = Instant::now() + Duration::from_secs(3);
        while l.1.is_none() && Instant::now() < deadline && !self.shared.closed.load(Ordering::SeqCst) {
            l = v
                .encoded
                .wait_timeout(l, Duration::from_millis(200))
                .map_or_else(|e| e.into_inner().0, |r| r.0);
        }
        match &l.1 {
            Some(j) => Response::new(200, "image/jpeg", j.to_vec()).into(),
            None => Response::error(503, "no frame yet").into(),
        }
    }
}

fn stream_mjpeg(shared: &Shared, s: &mut TcpStream) -> std::io::Result<()> {
    s.write_all(b"HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=frame\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n")?;
    let v = &shared.video;
    let mut seen = 0u64;
    loop {
        let jpeg = {
            let mut l = lock(&v.latest);
            while l.0 == seen {
                if shared.closed.load(Ordering::SeqCst) {
                    return Ok(());
                }
                l = v
                    .encoded
                    .wait_timeout(l, Duration::from_millis(500))
                    .map_or_else(|e| e.into_inner().0, |r| r.0);
            }
            seen = l.0;
            l.1.clone()
        };
        if let Some(j) = jpeg {
            write!(s, "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n", j.len())?;
            s.write_all(&j)?;
            s.write_all(b"\r\n")?;
            s.flush()?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_checked() {
        assert!(check_token("s3cret-token").is_ok());
        assert!(check_token("short").is_err());
        assert!(check_token("has a space").is_err());
        assert!(check_token(&"x".repeat(300)).is_err());
    }

    #[test]
    fn loopback_hosts() {
        for h in ["localhost", "localhost:8080", "127.0.0.1:8080", "127.1.2.3", "[::1]:8080", "LOCALHOST"] {
            assert!(loopback_host(h), "{h}");
        }
        for h in ["evil.example:8080", "192.168.2.2:8080", "[fe80::1]:80", "localhost.evil.example"] {
            assert!(!loopback_host(h), "{h}");
        }
    }
}
