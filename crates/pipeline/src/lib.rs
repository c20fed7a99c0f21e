//! The live pipeline as a library: frames from a source → hands → recognition → interaction
//! logic → vehicle sink, one frame per [`Pipeline::step`] in four named stages (perceive,
//! recognise, decide, drive), with the stall safety hold, pause, latency accounting and every end
//! of a run leaving the vehicle neutral. The source ([`FrameSource`]) and perception
//! ([`Perception`]) are seams: [`Pipeline::with_parts`] takes any, so that a test drives the
//! whole pipeline with scripted frames and hands. Each processed frame
//! is one typed [`FrameEvent`] (the frame, its hands and recognition, the commands it caused, the
//! logic's state, the vehicle's setpoint) handed to [`Observer`]s: the recorder
//! ([`record::Recorder`]), the annotator ([`annotate::Annotator`]), and the console and
//! publishers of other crates. Nothing here reads the wall clock for a decision: time is the
//! frames' own; the clock only measures latency and paces `--pace` runs.

pub mod annotate;
pub mod bench;
pub mod control;
pub mod detect;
pub mod enroll;
pub mod latency;
pub mod record;
pub mod run;
pub mod session;
pub mod stop;
pub mod wire;

use diversign_core::image::{LazyImage, PixelBox, RgbImage};
use diversign_core::{Command, Label, Timestamp, Vocabulary};
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::tracker::HandTracker;
use diversign_hands::HandsError;
use diversign_interact::{Condition, Machine, Settings, StateView};
use diversign_media::{FrameSource, SourceSpec};
use diversign_recognize::{
    Decision, Hand, HandQuality, Observation, Outcome, Prediction, QualityGate, RefSet,
};
use diversign_vehicle::control::Control;
use diversign_vehicle::sink::Delivery;
use diversign_vehicle::{CommandSink, Setpoint, VehicleStatus};
use std::time::{Duration, Instant};

/// Errors of a run; each names what failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The source.
    #[error(transparent)]
    Media(#[from] diversign_media::MediaError),
    /// Perception.
    #[error(transparent)]
    Hands(#[from] diversign_hands::HandsError),
    /// The vehicle sink.
    #[error(transparent)]
    Vehicle(#[from] diversign_vehicle::mavlink::VehicleError),
    /// The interaction logic (time going backwards).
    #[error(transparent)]
    Interact(#[from] diversign_interact::InteractError),
    /// Writing an output (a recording, annotated frames).
    #[error("{0}")]
    Output(String),
    /// The vehicle could not be given to the diver (a pilot's joystick is forwarding).
    #[error("control not given to the diver: {0}")]
    Control(String),
    /// An operator's control that cannot be done (nothing of its request was).
    #[error("{0}")]
    Refused(String),
    /// A run that cannot be set up as asked: its vocabulary, reference set or logic settings (the
    /// message names the file or flag).
    #[error("{0}")]
    Setup(String),
}

/// The hands in `img` into `hands`, as every diversign command sees them: conditioned for water
/// when `cond` says so (with the noisy frame's finer view beside it for small hands), as it is
/// otherwise. Returns whether the frame was conditioned. The conditioned frame is made where
/// perception reads it (`Conditioner::condition_frame`): whole on a frame with palm detection,
/// only the tracked hands' crops on the others — the same hands as from the whole frame.
pub fn see<P: Perception + ?Sized>(
    cond: &mut diversign_enhance::Conditioner,
    tracker: &mut P,
    img: &RgbImage,
    hands: &mut Vec<HandLandmarks>,
) -> Result<bool, HandsError> {
    // Averaging over frames is for small hands: not paid on a frame whose hands are all tracked
    // and none of them small (such a tracked frame costs what it did).
    cond.set_averaging(tracker.wants_averaging());
    let mut regions = [PixelBox { x0: 0, y0: 0, x1: 0, y1: 0 }; diversign_enhance::temporal::MAX_REGIONS];
    let n = tracker.hand_regions((img.width, img.height), &mut regions);
    cond.set_follow(&regions[..n.min(regions.len())]);
    match cond.condition_frame(img) {
        Some((mut frame, mut fine)) => {
            tracker.process_frame(&mut frame, fine.as_mut().map(|f| f as &mut dyn LazyImage), hands)?;
            Ok(true)
        }
        None => {
            tracker.process_into(img, hands)?;
            Ok(false)
        }
    }
}

/// What the pipeline needs from perception: the hands in an image, and the tracker's controls.
/// [`HandTracker`] is the real one; a test scripts the hands.
pub trait Perception {
    /// Finds the hands in `image` into `out` (cleared first).
    fn process_into(&mut self, image: &RgbImage, out: &mut Vec<HandLandmarks>) -> Result<(), HandsError>;
    /// [`Perception::process_into`] on a conditioned frame made where it is read, with a
    /// noisy frame's finer view beside it for small hands (`Conditioner::condition_frame`;
    /// [`HandTracker::process_frame`]); the default makes the frame whole and ignores the view.
    fn process_frame(
        &mut self,
        frame: &mut dyn LazyImage,
        fine: Option<&mut dyn LazyImage>,
        out: &mut Vec<HandLandmarks>,
    ) -> Result<(), HandsError> {
        let _ = fine;
        self.process_into(frame.get(), out)
    }
    /// Forgets the tracked hands (a frame without an image).
    fn reset(&mut self);
    /// Asks for palm detection on the next frame (a second hand may be appearing).
    fn request_detection(&mut self);
    /// The inference backend's name (`litert`, `tract`, or a test's).
    fn backend_name(&self) -> &str;
    /// The CPUs the inference threads are pinned to, when pinned.
    fn pinned(&self) -> Option<String> {
        None
    }
    /// A person in view while no hand is found (the person detector's last sight), if any.
    fn person(&self) -> Option<diversign_hands::pose::PersonSeen> {
        None
    }
    /// Whether averaging a stream's frames can help the next frame (perception searches for
    /// hands, or tracks a small one): a stream's conditioning averages frames only then.
    fn wants_averaging(&self) -> bool {
        true
    }
    /// Where the tracked hands are expected in the next frame (boxes in the pixels of an image
    /// of `size`, as many as fit in `out`; returns how many): a stream's average follows each on
    /// its own. None here.
    fn hand_regions(&self, size: (u32, u32), out: &mut [PixelBox]) -> usize {
        let _ = (size, out);
        0
    }
}

impl Perception for HandTracker {
    fn process_into(&mut self, image: &RgbImage, out: &mut Vec<HandLandmarks>) -> Result<(), HandsError> {
        HandTracker::process_into(self, image, out)
    }
    fn process_frame(
        &mut self,
        frame: &mut dyn LazyImage,
        fine: Option<&mut dyn LazyImage>,
        out: &mut Vec<HandLandmarks>,
    ) -> Result<(), HandsError> {
        HandTracker::process_frame(self, frame, fine, out)
    }
    fn reset(&mut self) {
        HandTracker::reset(self)
    }
    fn wants_averaging(&self) -> bool {
        HandTracker::wants_averaging(self)
    }
    fn hand_regions(&self, size: (u32, u32), out: &mut [PixelBox]) -> usize {
        HandTracker::hand_regions(self, size, out)
    }
    fn request_detection(&mut self) {
        HandTracker::request_detection(self)
    }
    fn backend_name(&self) -> &str {
        HandTracker::backend_name(self)
    }
    fn pinned(&self) -> Option<String> {
        HandTracker::pinned(self).map(|p| p.to_string())
    }
    fn person(&self) -> Option<diversign_hands::pose::PersonSeen> {
        HandTracker::person(self)
    }
}

/// What a run does, besides its parts (source, tracker, sink, reference set).
#[derive(Clone, Debug)]
pub struct Config {
    /// The source.
    pub source: SourceSpec,
    /// Clock of folders and playlists, frames per second.
    pub fps: f64,
    /// A live source silent this long makes the vehicle hold station.
    pub stall_timeout: Duration,
    /// How video sources are decoded (their H.264 decoder and width).
    pub decoding: diversign_media::Decoding,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
    /// Deliver a recorded source's frames no faster than their timestamps.
    pub pace: bool,
    /// Interaction condition.
    pub condition: Condition,
    /// A gesture that, recognised on one hand, asks for palm detection at once (the first half
    /// of a two-hand gesture).
    pub detect_on: Option<String>,
    /// Image conditioning for water before perception (docs/underwater.md).
    pub enhance: diversign_enhance::Mode,
    /// The landmark-quality gate in front of the recognizer (docs/recognition.md).
    pub gate: QualityGate,
}

/// Default clock of folders and playlists, frames per second.
pub const DEFAULT_FPS: f64 = 10.0;
/// Default stall timeout of live sources, seconds.
pub const DEFAULT_STALL_S: f64 = 1.0;
/// `run`'s palm re-detection cadence, frames (owned by the perception settings).
pub const DEFAULT_REDETECT_EVERY: u32 = diversign_hands::settings::RUN_REDETECT_EVERY;
/// The gesture that asks for palm detection by default (the first half of SurfacingTop).
pub const DEFAULT_DETECT_ON: &str = "Surfacing";

impl Config {
    /// A run of `source` with the defaults: 10 fps for stills, a 1 s stall timeout, the `full`
    /// logic, palm detection on a single Surfacing, conditioning for water where a frame looks
    /// underwater, not paced, no frame limit.
    pub fn new(source: SourceSpec) -> Config {
        Config {
            source,
            fps: DEFAULT_FPS,
            stall_timeout: Duration::from_secs_f64(DEFAULT_STALL_S),
            decoding: diversign_media::Decoding::default(),
            max_frames: None,
            pace: false,
            condition: Condition::Formed,
            detect_on: Some(DEFAULT_DETECT_ON.to_string()),
            enhance: diversign_enhance::Mode::Auto,
            gate: QualityGate::default(),
        }
    }
}

/// A command the pipeline issued.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandEvent {
    /// When (the frame's or a deadline's time).
    pub t: Timestamp,
    /// What.
    pub command: Command,
    /// Set for a safety command (the stall hold, a stop): why.
    pub safety: Option<String>,
    /// False while gesture control is paused or the vehicle not the diver's: logged, not sent.
    pub sent: bool,
    /// What became of it when issued (a mode request's answer comes later, in
    /// [`VehicleStatus::deliveries`]).
    pub delivery: Delivery,
    /// Why, when withheld or refused.
    pub why: Option<String>,
}

/// Stage times of one frame, milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Getting the frame from the source (decoding it).
    pub decode: f64,
    /// Hands (palm detection, landmarks, tracking).
    pub hands: f64,
    /// Recognition.
    pub recognize: f64,
    /// Interaction logic and the vehicle sink.
    pub logic: f64,
    /// Arrival → commands issued.
    pub total: f64,
}

/// Everything about one processed frame.
pub struct FrameEvent<'a> {
    /// The frame's time on the source's clock.
    pub t: Timestamp,
    /// Index of the frame in the run (0-based).
    pub index: usize,
    /// Where it came from.
    pub name: &'a str,
    /// The image (absent when it could not be decoded: a frame without hands).
    pub image: Option<&'a RgbImage>,
    /// The frame was conditioned for water.
    pub enhanced: bool,
    /// The conditioned image perception saw instead, when the frame was conditioned and an
    /// observer draws it ([`Observer::wants_picture`]: otherwise only the regions perception read
    /// were made, `Conditioner::condition_frame`); possibly at half resolution: landmarks are
    /// image-normalised, boxes in `size` pixels.
    pub seen: Option<&'a RgbImage>,
    /// Width and height in pixels (1×1 without an image).
    pub size: (u32, u32),
    /// What is wrong with the frame (damaged, or why it has no image).
    pub problem: Option<&'a str>,
    /// The source delivered nothing within the stall timeout: this frame stands for the silence.
    pub stalled: bool,
    /// The hands found.
    pub hands: &'a [HandLandmarks],
    /// No hand is found but a person (a diver) is in view: what the person detector saw.
    pub person: Option<diversign_hands::pose::PersonSeen>,
    /// The recognizer's prediction.
    pub prediction: Prediction,
    /// The label handed to the logic.
    pub label: Label,
    /// Its name (a gesture, `REJECT`, `NONE`).
    pub label_name: &'a str,
    /// The class the recognizer's decision was about (accepted or not).
    pub candidate: Option<&'a str>,
    /// Commands issued on this frame, in order.
    pub commands: &'a [CommandEvent],
    /// The logic's state after the frame.
    pub state: StateView<'a>,
    /// When the gesture being confirmed will be, if it holds (seconds; the logic's own figure).
    pub confirms_at: Option<f64>,
    /// The vehicle's setpoint after the frame.
    pub setpoint: Setpoint,
    /// The vehicle's pose, when the sink knows it (the simulator).
    pub pose: Option<[f32; 4]>,
    /// The vehicle's status (mode; a real vehicle's armed state, link, sticks).
    pub vehicle: VehicleStatus,
    /// The diver's normalised image error (x right, y down) from the hand box.
    pub error: Option<[f32; 2]>,
    /// The last command of the run so far.
    pub last_command: Option<&'a (Timestamp, Command)>,
    /// Stage times.
    pub timings: Timings,
    /// Frames the source dropped so far (processing behind a live source).
    pub dropped: u64,
    /// Frames in the source, when it knows (a file; asked on every frame: a video file knows its
    /// length only once its first frames are decoded).
    pub frames_total: Option<usize>,
    /// Whether gesture control is paused (by the operator, or because the pilot took over).
    pub paused: bool,
    /// Why it is paused.
    pub paused_why: Option<&'a str>,
    /// Seconds since the source last delivered an image (0 on a frame with one).
    pub frame_age_s: f64,
}

pub use diversign_wire::EndReason;

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct EndEvent {
    /// The last frame's time.
    pub t: Timestamp,
    /// Why: the end of the source, `--max-frames`, a signal, an error.
    pub reason: EndReason,
    /// Frames processed.
    pub frames: usize,
    /// The neutral setpoint the vehicle was left with.
    pub setpoint: Setpoint,
    /// Commands issued in the run.
    pub commands: usize,
}

/// Something that follows a run frame by frame: a recorder, an annotator, a console, a
/// publisher. An observer must not block: a slow consumer drops, the pipeline does not wait.
pub trait Observer {
    /// One processed frame.
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError>;
    /// Whether this observer draws the next frame as perception saw it ([`FrameEvent::seen`]):
    /// a conditioned frame is then made whole, which a frame perception only cropped is not.
    fn wants_picture(&self) -> bool {
        false
    }
    /// A command issued outside a frame (the safety hold when a signal stops the run).
    fn command(&mut self, _c: &CommandEvent) -> Result<(), PipelineError> {
        Ok(())
    }
    /// The run ended (the vehicle is neutral).
    fn end(&mut self, _e: &EndEvent) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// The running pipeline.
pub struct Pipeline {
    config: Config,
    vocab: Vocabulary,
    refset: RefSet,
    machine: Machine,
    /// A track the last handover ended, at this time: its `track_end` goes out with the next
    /// frame's commands.
    handover_end: Option<Timestamp>,
    tracker: Box<dyn Perception>,
    conditioner: diversign_enhance::Conditioner,
    sink: Box<dyn CommandSink>,
    source: Box<dyn FrameSource>,
    hands: Vec<HandLandmarks>,
    out: Vec<diversign_core::CommandEvent>,
    issued: Vec<CommandEvent>,
    commands: Vec<(Timestamp, Command)>,
    n: usize,
    last_t: Option<Timestamp>,
    paced: Option<(Timestamp, Instant)>,
    safety_held: bool,
    finished: bool,
    withheld: usize,
    /// Whether gesture control is paused, by whom and why: the one place the pipeline keeps it
    /// (who has the vehicle is the sink's; the pipeline keeps the sink's reason only to act once
    /// when it changes).
    paused: Paused,
    last_image: Option<Timestamp>,
    setpoint: Setpoint,
    settings: Settings,
    /// Stage times of every frame (a live source's silences left out).
    pub latency: latency::Latency,
    silences: usize,
}

/// Whether gesture control is paused, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Paused {
    /// Not paused: the diver commands the vehicle.
    No,
    /// The operator paused (`paused by …`); only the operator resumes.
    ByOperator(String),
    /// The vehicle is not the diver's (not given yet, released, taken by the pilot): the sink's
    /// reason; resumed when the sink says the vehicle is the diver's again.
    ByVehicle(String),
}

impl Paused {
    /// Why, when paused.
    fn why(&self) -> Option<&str> {
        match self {
            Paused::No => None,
            Paused::ByOperator(w) | Paused::ByVehicle(w) => Some(w),
        }
    }
}

impl Pipeline {
    /// Opens the source and sets the logic up; the caller built the tracker (perception options)
    /// and the sink (vehicle).
    pub fn new(
        config: Config,
        vocab: Vocabulary,
        refset: RefSet,
        tracker: HandTracker,
        sink: Box<dyn CommandSink>,
    ) -> Result<Pipeline, PipelineError> {
        let source =
            diversign_media::open_spec(&config.source, config.fps, config.stall_timeout, &config.decoding)?;
        Ok(Pipeline::with_parts(config, vocab, refset, source, Box::new(tracker), sink))
    }

    /// How the source decodes, for the log (`None` for stills); a fallback it took is said once.
    pub fn decoding(&mut self) -> Option<String> {
        self.source.decoding()
    }

    /// A pipeline over parts the caller made: any frame source and any perception (`config.source`
    /// is then only what the run reports as its source).
    pub fn with_parts(
        config: Config,
        vocab: Vocabulary,
        refset: RefSet,
        source: Box<dyn FrameSource>,
        tracker: Box<dyn Perception>,
        sink: Box<dyn CommandSink>,
    ) -> Pipeline {
        let settings = Settings::from_vocabulary(&vocab);
        let machine = Machine::new(&vocab, &settings, config.condition);
        let mut conditioner = diversign_enhance::Conditioner::new(config.enhance);
        conditioner.set_stream(true);
        let mut p = Pipeline {
            config,
            vocab,
            refset,
            machine,
            handover_end: None,
            tracker,
            conditioner,
            sink,
            source,
            hands: Vec::new(),
            out: Vec::new(),
            issued: Vec::new(),
            commands: Vec::new(),
            n: 0,
            last_t: None,
            paced: None,
            safety_held: false,
            finished: false,
            withheld: 0,
            paused: Paused::No,
            last_image: None,
            setpoint: Setpoint::default(),
            settings,
            latency: latency::Latency::default(),
            silences: 0,
        };
        p.follow_control();
        p
    }

    /// A vehicle that is not the diver's (not given yet, released, taken by the pilot) pauses
    /// gesture control, with the sink's reason; one that became the diver's by itself (a
    /// `run --take-control` granted once the link was listened to) resumes it, unless the
    /// operator paused.
    fn follow_control(&mut self) {
        let (c, why) = self.sink.control();
        if c == Control::Diver && matches!(self.paused, Paused::ByVehicle(_)) {
            self.paused = Paused::No;
            self.restart_logic();
            return;
        }
        if c != Control::Diver && self.paused == Paused::No {
            // The pilot's motion is the pilot's; ours ends here, so that giving control back
            // later does not resume an old ascent or track.
            let t = self.last_t.unwrap_or_default();
            let _ = self.sink.stop(t, &why);
            self.paused = Paused::ByVehicle(why);
            self.restart_logic();
        }
    }

    /// Control changed hands: the logic starts again from idle, so that nothing the diver signed
    /// before (an authorisation, a confirmation under way, a track) carries over the handover in
    /// either direction (docs/design.md §6).
    /// A track under way ends with it: its `track_end` is issued with the next frame's commands.
    fn restart_logic(&mut self) {
        if self.machine.state().phase_name() == diversign_interact::PhaseName::Tracking {
            self.handover_end = Some(self.last_t.unwrap_or_default());
        }
        self.machine = Machine::new(&self.vocab, &self.settings, self.config.condition);
    }

    /// Perception (backend name, pinning).
    pub fn perception(&self) -> &dyn Perception {
        self.tracker.as_ref()
    }

    /// The water conditioning (its mode, and what it did with the last frame).
    pub fn conditioner(&self) -> &diversign_enhance::Conditioner {
        &self.conditioner
    }

    /// The run in one line, as it starts: source → backend (pinning) → condition → sink.
    pub fn header(&self) -> String {
        let pinned = self.perception().pinned().map(|p| format!(" ({p})")).unwrap_or_default();
        format!(
            "{} → {} backend{pinned} → {} → {}",
            self.config().source,
            self.perception().backend_name(),
            self.config().condition,
            self.describe_sink()
        )
    }

    /// The run in one line, as it ends: frames, seconds (`elapsed_s`, measured by the caller),
    /// frames the source dropped, the commands issued (and how many were withheld), the vehicle.
    pub fn summary(&self, elapsed_s: f64) -> String {
        let names: Vec<String> = self.commands().iter().map(|(_, c)| c.to_string()).collect();
        let commands = match (names.is_empty(), self.withheld()) {
            (true, _) => "none".to_string(),
            (false, 0) => names.join(" "),
            (false, n) => format!("{} ({n} of them not sent to the vehicle: withheld)", names.join(" ")),
        };
        // A silent tick (the stall timeout passing, the stream restarting) is not a frame.
        let silent = match self.silences {
            0 => String::new(),
            1 => ", 1 silence of the source (a tick with no frame)".into(),
            k => format!(", {k} silences of the source (ticks with no frame)"),
        };
        format!(
            "{} frames in {elapsed_s:.1} s ({} dropped by the source{silent}); commands: {commands}; vehicle: {}",
            self.frames(),
            self.dropped(),
            self.describe_sink()
        )
    }

    /// The sink's one-line description.
    pub fn describe_sink(&self) -> String {
        self.sink.describe()
    }

    /// The vocabulary.
    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocab
    }

    /// The reference set.
    pub fn refset(&self) -> &RefSet {
        &self.refset
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Commands issued so far, with their times.
    pub fn commands(&self) -> &[(Timestamp, Command)] {
        &self.commands
    }

    /// Commands issued but not sent to the vehicle (paused, not the diver's, link down).
    pub fn withheld(&self) -> usize {
        self.withheld
    }

    /// Frames the source delivered so far (its silent ticks left out: [`Pipeline::silences`]).
    pub fn frames(&self) -> usize {
        self.n - self.silences
    }

    /// Steps that stood for a live source's silence: no frame within the stall timeout, or the
    /// stream restarting. (`max_frames` counts them, so that a dead camera still ends a run.)
    pub fn silences(&self) -> usize {
        self.silences
    }

    /// Frames in total, when the source knows.
    pub fn len_hint(&self) -> Option<usize> {
        self.source.len_hint()
    }

    /// Frames the source dropped.
    pub fn dropped(&self) -> u64 {
        self.source.dropped()
    }

    /// Pauses or resumes gesture control (`by`: who asked, e.g. `the operator (console)`).
    /// Either way the logic starts again from idle: no authorisation carries over a handover.
    /// Paused, the logic still runs and its commands are logged, but the vehicle is held at
    /// neutral, released (a MAVLink vehicle: neutral sticks until the pilot's joystick is heard,
    /// docs/design.md §6) and sent none of them. Resuming gives the diver control: the operator's
    /// explicit action, refused while the vehicle is not heard or a pilot's joystick is forwarding.
    pub fn set_paused(&mut self, paused: bool, by: &str) -> Result<(), PipelineError> {
        let was_paused = self.paused();
        if paused {
            let t = self.last_t.unwrap_or_default();
            if !matches!(self.paused, Paused::ByOperator(_)) {
                // (Also drops a `--take-control` still waiting to be granted.)
                self.sink.pause(t)?;
                self.paused = Paused::ByOperator(format!("paused by {by}"));
            }
        } else {
            self.sink.take_control(by).map_err(PipelineError::Control)?;
            self.paused = Paused::No;
        }
        if paused != was_paused {
            self.restart_logic();
        }
        Ok(())
    }

    /// Whether gesture control is paused.
    pub fn paused(&self) -> bool {
        self.paused != Paused::No
    }

    /// Why gesture control is paused.
    pub fn paused_why(&self) -> Option<&str> {
        self.paused.why()
    }

    /// The last frame's time (zero before the first frame).
    pub fn last_time(&self) -> Timestamp {
        self.last_t.unwrap_or_default()
    }

    /// The setpoint in force after the last frame.
    pub fn setpoint(&self) -> Setpoint {
        self.setpoint
    }

    /// The logic's settings (its windows and confirmation times).
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    fn issue(&mut self, mut c: CommandEvent) -> Result<(), PipelineError> {
        if c.sent {
            (c.delivery, c.why) = self.sink.command(c.t, c.command)?;
            c.sent = c.delivery != Delivery::Withheld;
        } else {
            c.why = c
                .why
                .take()
                .or_else(|| self.paused.why().map(str::to_string))
                .or_else(|| Some("gesture control paused".into()));
        }
        if !c.sent {
            self.withheld += 1;
        }
        self.commands.push((c.t, c.command));
        self.issued.push(c);
        Ok(())
    }

    /// Processes the next frame and hands it to the observers; `false` at the end of the source.
    /// The stages in order: [`perceive`](Self::perceive) (conditioning, hands),
    /// [`recognise`](Self::recognise) (the label), [`decide`](Self::decide) (the logic, the stall
    /// hold, the commands), [`drive`](Self::drive) (the sink's setpoint).
    pub fn step(&mut self, observers: &mut [&mut dyn Observer]) -> Result<bool, PipelineError> {
        if self.config.max_frames.is_some_and(|m| self.n >= m) {
            return Ok(false);
        }
        let s = Instant::now();
        let Some(frame) = self.source.next_frame() else { return Ok(false) };
        let decode = s.elapsed();
        let index = self.n;
        self.n += 1;
        self.pace(frame.t);
        let arrival = Instant::now();
        self.follow_control();
        let (w, h) = self.perceive(&frame)?;
        // (A frame without an image was not conditioned, whatever the last report says.)
        let enhanced = frame.image.is_some() && self.conditioner.report().applied;
        let t_hands = arrival.elapsed();
        let s = Instant::now();
        let (pred, label) = self.recognise(w, h);
        let t_rec = s.elapsed();
        let s = Instant::now();
        self.decide(&frame, label)?;
        let (setpoint, error) = self.drive(frame.t, &pred, w, h)?;
        let t_logic = s.elapsed();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let timings = Timings {
            decode: ms(decode),
            hands: ms(t_hands),
            recognize: ms(t_rec),
            logic: ms(t_logic),
            total: ms(arrival.elapsed()),
        };
        if frame.stalled {
            // Waiting out the stall timeout is no decode: the stage times are the frames'.
            self.silences += 1;
        } else {
            self.latency.push(&timings);
        }
        // The conditioned picture, made whole only for an observer that draws it.
        let seen = enhanced
            && observers.iter().any(|o| o.wants_picture())
            && frame.image.as_ref().is_some_and(|img| self.conditioner.complete(img));
        let cls = self.refset.classifier();
        let candidate = pred.decision.map(|d: Decision| cls.classes[d.class as usize].as_str());
        let ev = FrameEvent {
            t: frame.t,
            index,
            name: &frame.name,
            image: frame.image.as_ref(),
            enhanced,
            seen: seen.then(|| self.conditioner.last()),
            size: (w, h),
            problem: frame.error.as_deref(),
            stalled: frame.stalled,
            hands: &self.hands,
            person: frame.image.as_ref().and_then(|_| self.tracker.person()),
            prediction: pred,
            label,
            label_name: self.vocab.label_name(label),
            candidate,
            commands: &self.issued,
            state: self.machine.state().view(&self.vocab),
            confirms_at: self.machine.confirms_at().map(Timestamp::secs),
            setpoint,
            pose: self.sink.pose(),
            vehicle: self.sink.status(),
            error,
            last_command: self.commands.last(),
            timings,
            dropped: self.source.dropped(),
            // What this run will process: the source's length, cut by --max-frames.
            frames_total: match (self.source.len_hint(), self.config.max_frames) {
                (Some(n), Some(m)) => Some(n.min(m)),
                (n, _) => n,
            },
            paused: self.paused(),
            paused_why: self.paused.why(),
            frame_age_s: self.last_image.map_or(0.0, |l| (frame.t.0 - l.0).max(0) as f64 / 1e6),
        };
        for o in observers.iter_mut() {
            o.frame(&ev)?;
        }
        Ok(true)
    }

    /// `--pace`: waits until the frame is due on the wall clock, the first frame's arrival being
    /// its time zero (the only use of the clock besides latency).
    fn pace(&mut self, t: Timestamp) {
        if self.config.pace {
            let (t0, w0) = *self.paced.get_or_insert((t, Instant::now()));
            let due = w0 + Duration::from_micros((t.0 - t0.0).max(0) as u64);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
    }

    /// Stage 1: the hands in the frame (conditioned for water when it looks underwater); a frame
    /// without an image has none and resets tracking. Returns the frame's size (1×1 without one).
    fn perceive(&mut self, frame: &diversign_media::Frame) -> Result<(u32, u32), PipelineError> {
        if frame.image.is_some() {
            self.last_image = Some(frame.t);
        }
        Ok(match &frame.image {
            Some(img) => {
                see(&mut self.conditioner, &mut *self.tracker, img, &mut self.hands)?;
                (img.width, img.height)
            }
            None => {
                self.tracker.reset();
                self.conditioner.reset();
                self.hands.clear();
                (1, 1)
            }
        })
    }

    /// Stage 2: the recognizer's prediction and the label handed to the logic; one hand showing
    /// the `detect_on` gesture asks perception to look for a second.
    fn recognise(&mut self, w: u32, h: u32) -> (Prediction, Label) {
        let obs = Observation {
            width: w,
            height: h,
            hands: self.hands.iter().map(|h| Hand { points: h.landmarks }).collect(),
        };
        let quality: Vec<HandQuality> = self
            .hands
            .iter()
            .map(|l| HandQuality { presence: l.presence, handedness: l.handedness_score })
            .collect();
        let poor = self.config.gate.judge_all(&obs, &quality);
        let cls = self.refset.classifier();
        let pred = cls.classify_with(&obs, &poor);
        let label = match pred.outcome {
            Outcome::Class(c) => self.vocab.label(&cls.classes[c as usize]).unwrap_or(Label::Reject),
            Outcome::Reject => Label::Reject,
            Outcome::None => Label::None,
        };
        if obs.hands.len() == 1 && self.config.detect_on.as_deref() == Some(self.vocab.label_name(label)) {
            self.tracker.request_detection();
        }
        (pred, label)
    }

    /// Stage 3: the logic takes the label; a stalled source makes the vehicle hold station (once
    /// per silence); every command is issued — sent, or withheld while paused.
    fn decide(&mut self, frame: &diversign_media::Frame, label: Label) -> Result<(), PipelineError> {
        self.issued.clear();
        self.out.clear();
        if let Some(t) = self.handover_end.take() {
            // The track the handover ended (the logic restarted from idle).
            // (Withheld: the vehicle's motion already ended at the handover, by the stop or the
            // pause, or was never sent.)
            self.issue(CommandEvent {
                t,
                command: Command::TrackEnd,
                safety: None,
                sent: false,
                delivery: Delivery::Withheld,
                why: Some(self.paused.why().unwrap_or("control changed hands").to_string()),
            })?;
        }
        self.machine.step(frame.t, label, &mut self.out)?;
        if frame.stalled {
            // docs/design.md §3 safety: the source went silent, so the vehicle holds station (once
            // per silence; the logic itself sees frames without hands).
            if !self.safety_held {
                let why = frame.error.clone().unwrap_or_else(|| "the source stalled".into());
                self.issue(CommandEvent {
                    t: frame.t,
                    command: Command::Hold,
                    safety: Some(why),
                    sent: true,
                    delivery: Delivery::Withheld,
                    why: None,
                })?;
                self.safety_held = true;
            }
        } else if frame.image.is_some() {
            self.safety_held = false;
        }
        let logic_out = std::mem::take(&mut self.out);
        for c in &logic_out {
            self.issue(CommandEvent {
                t: c.t,
                command: c.command,
                safety: None,
                sent: !self.paused(),
                delivery: Delivery::Withheld,
                why: None,
            })?;
        }
        self.out = logic_out;
        Ok(())
    }

    /// Stage 4: time passes on the vehicle to the frame's; the diver's image error (from the
    /// recognised hand box, normalised to [-1, 1] about the image centre) steers a track. Paused,
    /// the vehicle gets no error and neutral is reported. Returns the setpoint and the error.
    fn drive(
        &mut self,
        t: Timestamp,
        pred: &Prediction,
        w: u32,
        h: u32,
    ) -> Result<(Setpoint, Option<[f32; 2]>), PipelineError> {
        let error = pred.bbox.map(|b| {
            let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
            [(cx - w as f32 / 2.0) / (w as f32 / 2.0), (cy - h as f32 / 2.0) / (h as f32 / 2.0)]
        });
        let dt = self.last_t.map_or(0.0, |l| (t.0 - l.0) as f32 / 1e6);
        self.last_t = Some(t);
        let setpoint = if self.paused() {
            self.sink.update(t, None, dt).map(|_| Setpoint::default())?
        } else {
            self.sink.update(t, error, dt)?
        };
        self.setpoint = setpoint;
        Ok((setpoint, error))
    }

    /// Ends the run: the vehicle holds station with neutral sticks, a stop (a signal, an error) is
    /// a safety hold in the commands, and the observers hear why. `stopped`: why, when something
    /// other than the source's end stopped the run.
    pub fn finish(
        &mut self,
        stopped: Option<EndReason>,
        observers: &mut [&mut dyn Observer],
    ) -> Result<EndEvent, PipelineError> {
        let reason = match stopped {
            Some(r) => r,
            None if self.config.max_frames.is_some_and(|m| self.n >= m) => EndReason::MaxFrames,
            None => EndReason::EndOfSource,
        };
        let t = self.last_t.unwrap_or_default();
        self.finished = true;
        let stopped = self.sink.stop(t, &reason.to_string())?;
        let setpoint = stopped.setpoint;
        self.setpoint = setpoint;
        let e =
            EndEvent { t, reason: reason.clone(), frames: self.n, setpoint, commands: self.commands.len() };
        // Every observer hears the end, even when one before it fails (an annotator whose folder
        // went away must not cost the recording its end.json); the first error is returned.
        let mut first = None;
        if reason.is_stop() {
            let c = CommandEvent {
                t,
                command: Command::Hold,
                safety: Some(format!("stopped by {reason}")),
                // What went over the wire: withheld (with why) when the vehicle was not
                // diversign's to command.
                sent: stopped.delivery != Delivery::Withheld,
                delivery: stopped.delivery,
                why: stopped.why,
            };
            for o in observers.iter_mut() {
                if let Err(err) = o.command(&c) {
                    first.get_or_insert(err);
                }
            }
        }
        for o in observers.iter_mut() {
            if let Err(err) = o.end(&e) {
                first.get_or_insert(err);
            }
        }
        if let Some(err) = first {
            return Err(err);
        }
        Ok(e)
    }
}

impl Drop for Pipeline {
    /// A pipeline dropped without [`Pipeline::finish`] (a panic unwinding, an error that skipped
    /// it) still leaves the vehicle neutral and released.
    fn drop(&mut self) {
        if !self.finished {
            let t = self.last_t.unwrap_or_default();
            let _ = self.sink.stop(t, "the run was cut short (a panic or an unhandled error)");
        }
    }
}
