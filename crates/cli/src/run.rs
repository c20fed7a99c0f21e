//! `diversign run`: frames → hands → recognition → interaction logic → vehicle sink, recorded.

use crate::console::ServeArgs;
use crate::hands::PerceptionArgs;
use anyhow::Result;
use clap::Args;
use diversign_console::live::LiveConsole;
use diversign_hands::tracker::Selection;
use diversign_interact::Condition;
use diversign_media::SourceSpec;
use diversign_pipeline::control::Controller;
use diversign_pipeline::run::{Built, RunSpec};
use diversign_pipeline::session::{Outlet, Session};
use diversign_pipeline::stop::{signal_name, Signals};
use diversign_pipeline::{Config, EndReason, Pipeline};
use diversign_vehicle::VehicleSpec;
use std::path::PathBuf;

/// Arguments of `diversign run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Frames: a folder, `playlist:FILE` (lines `IMAGE SECONDS`) or an image; with the `video`
    /// feature also a video file, `v4l2:///dev/video0`, `rtp://0.0.0.0:5600` or `gst:PIPELINE`.
    #[arg(long)]
    pub source: String,
    /// Stop after this many frames (live sources run until interrupted otherwise; a live source's
    /// silent ticks count, so that a dead camera still ends the run).
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Deliver a recorded source's frames no faster than their timestamps, as a live camera would
    /// (for measuring live latency on a file).
    #[arg(long)]
    pub pace: bool,
    /// Live sources: after this many seconds without a frame the vehicle holds station (safety).
    #[arg(long, default_value_t = diversign_pipeline::DEFAULT_STALL_S, value_name = "SECONDS", value_parser = crate::args::positive_seconds(3600.0))]
    pub stall_timeout: f64,
    /// Frame rate of the source's clock (folders and playlists).
    #[arg(long, default_value_t = diversign_pipeline::DEFAULT_FPS)]
    pub fps: f64,
    /// How video sources are decoded.
    #[command(flatten)]
    pub decoding: diversign_media::Decoding,
    /// Reference set (default: the bundled one).
    #[arg(long)]
    pub refset: Option<PathBuf>,
    /// Vocabulary (default: the bundled one).
    #[arg(long)]
    pub vocabulary: Option<PathBuf>,
    /// Interaction condition: formed (waits for a gesture to be formed), or the paper's direct,
    /// hold, hold_confirm, full.
    #[arg(long, default_value = "formed")]
    pub condition: Condition,
    /// Vehicle sink: sim, log, log:FILE or mavlink:CONNECTION.
    #[arg(long, default_value = "sim")]
    pub vehicle: VehicleSpec,
    /// A MAVLink vehicle is the diver's from the start. Without it the run starts with the pilot
    /// in charge (gesture control paused, nothing sent) until the operator gives the diver
    /// control (the console's button, a Zenoh control `{"paused": false}`, a Cockpit action).
    #[arg(long)]
    pub take_control: bool,
    /// Record the session into this folder (recognitions, commands, states, config).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Ask for palm detection at once when this gesture is recognised on one hand (the first half
    /// of a two-hand gesture); `none` to switch it off.
    #[arg(long, default_value = diversign_pipeline::DEFAULT_DETECT_ON, value_name = "GESTURE", value_parser = crate::args::gesture_or_none)]
    pub detect_on: crate::args::GestureOrNone,
    /// Write every frame, annotated (landmarks, hand box, label and distance, logic state with the
    /// authorisation countdown, last command): into a video file when the path ends in .mp4, .mkv,
    /// .webm or .avi (feature `video`), otherwise as DIR/<milliseconds>.jpg.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Largest width of annotated frames, pixels (larger frames are shrunk), 64–7680.
    #[arg(long, default_value_t = 960, value_parser = clap::value_parser!(u32).range(64..=7680))]
    pub annotate_width: u32,
    /// Show the annotated frames live in a window (feature `video`); the value is the GStreamer
    /// sink (default autovideosink). A window that cannot keep up drops frames.
    #[arg(long, num_args = 0..=1, default_missing_value = "autovideosink", value_name = "SINK")]
    pub show: Option<String>,
    /// Write annotated frames into a non-empty --annotate folder (frames of the same names are
    /// replaced), or over an existing --annotate video file; append to an existing
    /// --vehicle log:FILE.
    #[arg(long)]
    pub force: bool,
    /// Which hands are the diver's when more people are in view: `largest-pair` (the largest
    /// hand and a second hand of similar size within arm's reach of it: the closest person) or
    /// `confidence` (MediaPipe's most confident palms).
    #[arg(long, value_enum, default_value_t = Selection::LargestPair)]
    pub diver: Selection,
    #[command(flatten)]
    pub perception: PerceptionArgs,
    #[command(flatten)]
    pub enhance: crate::hands::EnhanceArgs,
    #[command(flatten)]
    pub gate: diversign_recognize::QualityGate,
    #[command(flatten)]
    pub console: ServeArgs,
    #[command(flatten)]
    pub zenoh: crate::zenoh::PublishArgs,
}

/// Commands issued: (seconds, command).
pub type Commands = Vec<(f64, diversign_core::Command)>;

/// How a run ended, for the binary to print and exit with.
pub struct Driven {
    /// The commands issued.
    pub commands: Commands,
    /// Every frame's arrival → command time after the first, ms.
    pub latencies: Vec<f64>,
    /// The signal that stopped the run, if one did (the process then exits 128 + it).
    pub stopped_by: Option<i32>,
}

/// What a run writes and serves besides driving the vehicle.
pub struct Outputs {
    /// The recording, the annotated frames, the controller, the linger.
    pub session: Session,
    /// The live console (`--serve`).
    pub console: Option<LiveConsole>,
    /// The live session on Zenoh (`--publish zenoh`).
    pub publisher: Option<Box<dyn Outlet>>,
}

/// The run's specification from its flags.
pub fn spec(a: &RunArgs) -> Result<RunSpec> {
    let mut s = RunSpec::new(SourceSpec::parse(&a.source)?, a.perception.clone());
    s.config = Config {
        fps: a.fps,
        stall_timeout: std::time::Duration::from_secs_f64(a.stall_timeout),
        decoding: a.decoding,
        max_frames: a.max_frames,
        pace: a.pace,
        condition: a.condition,
        detect_on: a.detect_on.0.clone(),
        enhance: a.enhance.enhance,
        gate: a.gate,
        ..s.config
    };
    s.diver = a.diver;
    s.vocabulary = a.vocabulary.clone();
    s.refset = a.refset.clone();
    s.vehicle = a.vehicle.clone();
    s.take_control = a.take_control;
    s.force = a.force;
    s.record = a.record.clone();
    s.annotate = a.annotate.clone();
    s.annotate_width = a.annotate_width;
    s.show = a.show.clone();
    s.name = a.console.name.clone();
    Ok(s)
}

/// The run's parts from its flags: the pipeline and what it writes and serves.
fn build(a: &RunArgs) -> Result<(Pipeline, Outputs)> {
    if let Some(t) = &a.console.token {
        diversign_console::live::check_token(t)?;
    }
    crate::zenoh::check(&a.zenoh, a.console.token.as_deref())?;
    let Built { pipeline: p, mut session, info } = spec(a)?.build(&mut |n| eprintln!("{n}"))?;
    let recording = session.recorder.as_ref().map(|r| r.dir().display().to_string());
    let console = crate::console::start(&a.console, &p, &info, recording)?;
    let publisher = crate::zenoh::start(&a.zenoh, &a.console.name, &info, a.console.token.as_deref())?;
    let controlled = console.is_some() || (publisher.is_some() && a.zenoh.zenoh_control);
    session.controller = controlled.then(|| Controller::new(a.console.record_root.clone(), info));
    session.linger = if console.is_some() { a.console.linger } else { 0.0 };
    Ok((p, Outputs { session, console, publisher }))
}

/// Runs `diversign run`; returns the commands issued and what stopped it.
pub fn run(a: RunArgs) -> Result<Driven> {
    let (p, mut out) = build(&a)?;
    drive_with(p, &mut out)
}

/// Drives a built pipeline to its end with the run's observers (progress, annotator, recorder,
/// console, publisher), stopping cleanly on SIGINT/SIGTERM/SIGHUP; the outputs are kept by the
/// caller (to read the console's counters after the run).
pub fn drive_with(mut p: Pipeline, out: &mut Outputs) -> Result<Driven> {
    let signals = Signals::install()?;
    let caught = std::cell::Cell::new(None);
    let stop = || {
        let sig = signals.caught()?;
        caught.set(Some(sig));
        Some(EndReason::Signal(signal_name(sig)))
    };
    let mut outlets: Vec<&mut dyn Outlet> = Vec::new();
    if let Some(c) = out.console.as_mut() {
        outlets.push(c);
    }
    if let Some(z) = out.publisher.as_mut() {
        outlets.push(z.as_mut());
    }
    let end = out.session.run(&mut p, outlets, &stop, &|l| eprintln!("{l}"))?;
    // A Ctrl-C that only ended the console's linger after a complete run is not a stop.
    let stopped_by = caught.get().filter(|_| matches!(end.reason, EndReason::Signal(_)));
    let commands: Commands = p.commands().iter().map(|(t, c)| (t.secs(), *c)).collect();
    Ok(Driven { commands, latencies: p.latency.after_first(), stopped_by })
}
