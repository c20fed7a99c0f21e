//! `diversign run`: frames → hands → recognition → interaction logic → vehicle sink, recorded.

use crate::hands::PerceptionArgs;
use crate::refset::load_refset;
use anyhow::{Context, Result};
use clap::Args;
use diversign_core::{Label, Vocabulary};
use diversign_interact::{Condition, Machine, Settings};
use diversign_media::{annotate, Recorder};
use diversign_recognize::{Hand, Observation, Outcome};
use diversign_vehicle::{open_sink, Profile};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `diversign run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Frames: a folder, `playlist:FILE` (lines `IMAGE SECONDS`) or an image; with the `video`
    /// feature also a video file, `v4l2:///dev/video0`, `rtp://0.0.0.0:5600` or `gst:PIPELINE`.
    #[arg(long)]
    pub source: String,
    /// Stop after this many frames (live sources run until interrupted otherwise).
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Deliver a recorded source's frames no faster than their timestamps, as a live camera would
    /// (for measuring live latency on a file).
    #[arg(long)]
    pub pace: bool,
    /// Live sources: after this many seconds without a frame the vehicle holds station (safety).
    #[arg(long, default_value_t = 1.0)]
    pub stall_timeout: f64,
    /// Frame rate of the source's clock (folders and playlists).
    #[arg(long, default_value_t = 10.0)]
    pub fps: f64,
    /// Reference set (default: the bundled one).
    #[arg(long)]
    pub refset: Option<PathBuf>,
    /// Vocabulary (default: the bundled one).
    #[arg(long)]
    pub vocabulary: Option<PathBuf>,
    /// Interaction condition.
    #[arg(long, default_value = "full")]
    pub condition: String,
    /// Vehicle sink: sim, log, log:FILE or mavlink:CONNECTION.
    #[arg(long, default_value = "sim")]
    pub vehicle: String,
    /// Record the session into this folder (recognitions, commands, states, config).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Ask for palm detection at once when this gesture is recognised on one hand (the first half
    /// of a two-hand gesture); `none` to switch it off.
    #[arg(long, default_value = "Surfacing")]
    pub detect_on: String,
    /// Write every frame, annotated (landmarks, hand box, label and distance, logic state with the
    /// authorisation countdown, last command): into a video file when the path ends in .mp4, .mkv,
    /// .webm or .avi (feature `video`), otherwise as DIR/<milliseconds>.jpg.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Largest width of annotated frames, pixels (larger frames are shrunk).
    #[arg(long, default_value_t = 960)]
    pub annotate_width: u32,
    /// Show the annotated frames live in a window (feature `video`); the value is the GStreamer
    /// sink (default autovideosink). A window that cannot keep up drops frames.
    #[arg(long, num_args = 0..=1, default_missing_value = "autovideosink", value_name = "SINK")]
    pub show: Option<String>,
    /// Write annotated frames into a non-empty --annotate folder (frames of the same names are
    /// replaced), or over an existing --annotate video file.
    #[arg(long)]
    pub force: bool,
    /// Which hands are the diver's when more people are in view: `largest-pair` (the largest
    /// hand and a second hand of similar size within arm's reach of it: the closest person) or
    /// `confidence` (MediaPipe's most confident palms).
    #[arg(long, default_value = "largest-pair")]
    pub diver: String,
    #[command(flatten)]
    pub perception: PerceptionArgs,
}

impl RunArgs {
    /// `diversign run --source SOURCE` with every other flag at its command-line default (one
    /// place for the defaults: clap's).
    pub fn defaults(source: &str) -> Result<RunArgs> {
        #[derive(clap::Parser)]
        struct Cmd {
            #[command(flatten)]
            args: RunArgs,
        }
        Ok(<Cmd as clap::Parser>::try_parse_from(["run", "--source", source])?.args)
    }
}

/// File name of the annotated frame at `t` seconds (milliseconds, zero-padded so names sort by time).
pub fn annotated_file(t: f64) -> String {
    format!("{:08}.jpg", (t * 1e3).round() as i64)
}

/// The text drawn on an annotated frame.
fn overlay_lines(
    t: f64,
    label: &str,
    d: Option<diversign_recognize::Decision>,
    candidate: Option<&str>,
    st: &diversign_interact::StateView,
    last: Option<&(f64, String)>,
) -> Vec<String> {
    let mut v = vec![format!("T {t:.2} S  {label}")];
    if let (Some(d), Some(c)) = (d, candidate) {
        v[0].push_str(&format!("  NEAREST {c} D={:.3} VOTES {}", d.distance, d.margin));
    }
    let mut st_line = format!("STATE {}", st.phase);
    if st.holding {
        st_line.push_str(" HOLDING");
    }
    if let Some(g) = st.confirming {
        st_line.push_str(&format!(" CONFIRMING {g}"));
    }
    if let Some(dl) = st.auth_deadline {
        st_line.push_str(&format!(" AUTH {:.1} S LEFT", (dl - t).max(0.0)));
    }
    if let Some(tu) = st.tracking_until {
        st_line.push_str(&format!(" TRACK {:.1} S LEFT", (tu - t).max(0.0)));
    }
    v.push(st_line);
    v.push(match last {
        Some((tc, c)) => format!("LAST {c} AT {tc:.2} S"),
        None => "LAST -".into(),
    });
    v
}

/// Per-frame stage latencies of a run, in milliseconds.
#[derive(Default)]
struct Latency {
    decode: Vec<f64>,
    hands: Vec<f64>,
    recognize: Vec<f64>,
    logic: Vec<f64>,
    total: Vec<f64>,
}

impl Latency {
    /// The end-of-run table: per-stage median and p99 after the first frame (whose model warm-up is
    /// shown on its own), and arrival → command against a 30 fps frame.
    fn report(&self) -> String {
        let first = self.total.first().copied().unwrap_or(0.0);
        let mut o = format!("latency (ms, frames after the first; first frame {first:.1} ms incl. warm-up)\n                   median     p99\n");
        let rest = |v: &Vec<f64>| v.get(1..).unwrap_or(&[]).to_vec();
        for (name, v) in [
            ("decode", &self.decode),
            ("hands", &self.hands),
            ("recognize", &self.recognize),
            ("logic+vehicle", &self.logic),
            ("arrival→command", &self.total),
        ] {
            let (m, p) = crate::stats::median_p99(&rest(v));
            o.push_str(&format!("  {name:<15} {m:>7.2} {p:>7.2}\n"));
        }
        let (m, p) = crate::stats::median_p99(&rest(&self.total));
        let period = 1000.0 / 30.0;
        o.push_str(&format!(
            "  arrival→command vs a 30 fps frame period ({period:.1} ms): median {:.2}, p99 {:.2} periods ({} frames)",
            m / period,
            p / period,
            self.total.len().saturating_sub(1)
        ));
        o
    }
}

fn r4(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4
}

/// The signal (SIGINT, SIGTERM) that stopped the run, 0 while none: set by the first one during a
/// run; the loop stops after the current frame, so the recording, the annotated video and the
/// latency report are completed and the vehicle is sent neutral.
static STOP: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// The signal that stopped the last run, if one did (the process then exits 128 + it).
pub fn stop_signal() -> Option<i32> {
    match STOP.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

extern "C" fn on_stop_signal(sig: libc::c_int) {
    STOP.store(sig, std::sync::atomic::Ordering::SeqCst);
    // A second signal ends the process the usual way.
    // SAFETY: resetting a signal's disposition is async-signal-safe.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
    }
}

/// While alive, Ctrl-C (SIGINT) and SIGTERM end the run cleanly after the current frame; dropping
/// it restores the default (terminate).
struct StopOnSignals;

impl StopOnSignals {
    fn install() -> StopOnSignals {
        STOP.store(0, std::sync::atomic::Ordering::SeqCst);
        let handler = on_stop_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: the handler only stores to an atomic and resets the disposition.
        unsafe {
            libc::signal(libc::SIGINT, handler);
            libc::signal(libc::SIGTERM, handler);
        }
        StopOnSignals
    }
}

impl Drop for StopOnSignals {
    fn drop(&mut self) {
        // SAFETY: restoring the default disposition.
        unsafe {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
        }
    }
}

/// Commands issued: (seconds, command name).
pub type Commands = Vec<(f64, String)>;

/// `run`'s re-detection cadence unless `--redetect-every` says otherwise.
pub const RUN_REDETECT_EVERY: u32 = 5;

/// Runs `diversign run`; returns the commands issued.
pub fn run(a: RunArgs) -> Result<Commands> {
    Ok(run_measured(a)?.0)
}

/// Runs `diversign run`; returns the commands issued and every frame's arrival → command time
/// in milliseconds (the first frame, with the models' warm-up, left out).
pub fn run_measured(mut a: RunArgs) -> Result<(Commands, Vec<f64>)> {
    a.perception.redetect_every.get_or_insert(RUN_REDETECT_EVERY);
    let vocab = match &a.vocabulary {
        Some(p) => Vocabulary::load(p)?,
        None => Vocabulary::default_set(),
    };
    let refset = load_refset(a.refset.as_deref(), &vocab)?;
    let cls = refset.classifier();
    let condition: Condition = a.condition.parse().context("--condition")?;
    let mut machine = Machine::new(&vocab, &Settings::from_vocabulary(&vocab), condition);
    if !(a.stall_timeout.is_finite() && a.stall_timeout > 0.0 && a.stall_timeout <= 3600.0) {
        anyhow::bail!(
            "--stall-timeout {}: expected seconds in (0, 3600]",
            diversign_core::fmt_num(a.stall_timeout)
        );
    }
    if vocab.id(&a.detect_on).is_none() && a.detect_on != "none" {
        anyhow::bail!(
            "--detect-on {}: not a gesture of the vocabulary (or `none`)",
            crate::files::shorten(&a.detect_on)
        );
    }
    let spec = diversign_media::SourceSpec::parse(&a.source)?;
    let mut source =
        diversign_media::open_spec(&spec, a.fps, std::time::Duration::from_secs_f64(a.stall_timeout))?;
    let Some(selection) = diversign_hands::tracker::Selection::parse(&a.diver) else {
        anyhow::bail!("--diver {:?}: expected largest-pair or confidence", a.diver);
    };
    let mut tracker = a.perception.open(false, a.pace || spec.is_live())?;
    tracker.set_selection(selection);
    let mut sink = open_sink(&a.vehicle, Profile::default())?;
    let mut rec = match &a.record {
        Some(d) => Some(
            Recorder::create(
                d,
                &json!({"source": a.source, "fps": a.fps, "condition": a.condition, "vehicle": a.vehicle,
                        "refset": a.refset, "backend": tracker.backend_name(), "pinned": tracker.pinned().map(|p| p.to_string()), "max_hands": a.perception.max_hands,
                        "redetect_every": a.perception.redetect_every, "detect_on": a.detect_on, "diver": a.diver}),
            )
            .with_context(|| format!("recording into {}", d.display()))?,
        ),
        None => None,
    };
    let mut outputs = Outputs::open(&a)?;
    let pinned = tracker.pinned().map(|p| format!(" ({p})")).unwrap_or_default();
    eprintln!(
        "run: {} → {} backend{pinned} → {} → {}",
        a.source,
        tracker.backend_name(),
        condition,
        sink.describe()
    );
    let (mut out, mut commands) = (Vec::new(), Vec::new());
    let start = Instant::now();
    let mut paced: Option<(diversign_core::Timestamp, Instant)> = None;
    let mut hands = Vec::new();
    let mut last_t = None;
    let mut n = 0usize;
    let mut lat = Latency::default();
    let mut safety_held = false;
    let _signals = StopOnSignals::install();
    loop {
        let s = Instant::now();
        if a.max_frames.is_some_and(|m| n >= m) {
            break;
        }
        if stop_signal().is_some() {
            eprintln!("run: stopped by a signal after {n} frames; finishing the outputs");
            break;
        }
        let Some(frame) = source.next_frame() else { break };
        lat.decode.push(s.elapsed().as_secs_f64() * 1e3);
        n += 1;
        if a.pace {
            let (t0, w0) = *paced.get_or_insert((frame.t, Instant::now()));
            let due = w0 + std::time::Duration::from_micros((frame.t.0 - t0.0).max(0) as u64);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
        let arrival = Instant::now();
        let s = arrival;
        let (w, h) = match &frame.image {
            Some(img) => {
                if let Some(note) = &frame.error {
                    eprintln!("warning: {}: {note}", frame.name);
                }
                tracker.process_into(img, &mut hands)?;
                (img.width, img.height)
            }
            None => {
                eprintln!(
                    "warning: {}: {} — treated as a frame without hands",
                    frame.name,
                    frame.error.as_deref().unwrap_or("no image")
                );
                tracker.reset();
                hands.clear();
                (1, 1)
            }
        };
        let t_hands = s.elapsed();
        let s = Instant::now();
        let obs = Observation {
            width: w,
            height: h,
            hands: hands.iter().map(|h| Hand { points: h.landmarks }).collect(),
        };
        let pred = cls.classify(&obs);
        let label = match pred.outcome {
            Outcome::Class(c) => vocab.label(&cls.classes[c as usize]).unwrap_or(Label::Reject),
            Outcome::Reject => Label::Reject,
            Outcome::None => Label::None,
        };
        if obs.hands.len() == 1 && vocab.label_name(label) == a.detect_on {
            tracker.request_detection();
        }
        let t_rec = s.elapsed();
        let s = Instant::now();
        out.clear();
        machine.step(frame.t, label, &mut out)?;
        if frame.stalled {
            // docs/design.md §3 safety: the source went silent, so the vehicle holds station (once per
            // silence; the logic itself sees frames without hands).
            if !safety_held {
                eprintln!("safety: no frame from the source — the vehicle holds station");
                sink.command(frame.t, diversign_core::Command::Hold)?;
                commands.push((frame.t.secs(), "hold".to_string()));
                if let Some(r) = &mut rec {
                    r.command(&json!({"t": frame.t.secs(), "command": "hold", "session": null, "safety": frame.error}))?;
                }
                safety_held = true;
            }
        } else if frame.image.is_some() {
            safety_held = false;
        }
        for c in &out {
            sink.command(c.t, c.command)?;
            commands.push((c.t.secs(), c.command.to_string()));
            if let Some(r) = &mut rec {
                r.command(&json!({"t": c.t.secs(), "command": c.command.as_str(), "session": null}))?;
            }
        }
        let error = pred.bbox.map(|b| {
            let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
            [(cx - w as f32 / 2.0) / (w as f32 / 2.0), (cy - h as f32 / 2.0) / (h as f32 / 2.0)]
        });
        let dt = last_t.map_or(0.0, |l: diversign_core::Timestamp| (frame.t.0 - l.0) as f32 / 1e6);
        last_t = Some(frame.t);
        let sp = sink.update(frame.t, error, dt)?;
        let t_logic = s.elapsed();
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        lat.hands.push(ms(t_hands));
        lat.recognize.push(ms(t_rec));
        lat.logic.push(ms(t_logic));
        lat.total.push(ms(arrival.elapsed()));
        if let (true, Some(img)) = (outputs.wanted(), &frame.image) {
            let lines = overlay_lines(
                frame.t.secs(),
                vocab.label_name(label),
                pred.decision,
                pred.decision.map(|d| cls.classes[d.class as usize].as_str()),
                &machine.state().view(&vocab),
                commands.last(),
            );
            let hands_pts: Vec<[[f32; 3]; 21]> = hands.iter().map(|h| h.landmarks).collect();
            // Shrink first so lines and text are drawn at the output's resolution.
            let small = annotate::shrink(img, a.annotate_width);
            let f = small.width as f32 / img.width as f32;
            let bbox = pred.bbox.map(|b| b.map(|v| v * f));
            let ann =
                annotate::annotate(&small, &annotate::Annotation { hands: &hands_pts, bbox, lines: &lines });
            outputs.write(&ann, frame.t)?;
        }
        if let Some(r) = &mut rec {
            let d = pred.decision;
            r.recognition(&json!({
                "t": frame.t.secs(),
                "label": vocab.label_name(label),
                "distance": d.map(|d| r4(d.distance)),
                "margin": d.map(|d| d.margin),
                "candidate": d.map(|d| cls.classes[d.class as usize].clone()),
                "gate_ratio": d.map(|d| r4(d.gate_ratio)),
                "frame": frame.name,
                "damaged": frame.image.as_ref().and(frame.error.as_deref()),
                "width": w,
                "height": h,
                "hands": hands.iter().map(crate::hands::hand_json).collect::<Vec<_>>(),
                "bbox": pred.bbox,
                "timings_ms": {"hands": t_hands.as_secs_f64() * 1e3, "recognize": t_rec.as_secs_f64() * 1e3},
            }))?;
            r.state(&json!({"t": frame.t.secs(), "state": machine.state().view(&vocab), "setpoint": sp, "pose": sink.pose()}))?;
        }
        if n.is_multiple_of(50) {
            // Asked each time: a video file knows its length only once its first frames are decoded.
            let total = source.len_hint();
            let fps = n as f64 / start.elapsed().as_secs_f64().max(1e-9);
            let eta = total
                .map(|t| format!(", ETA {:.0} s", (t.saturating_sub(n)) as f64 / fps))
                .unwrap_or_default();
            let dropped = match source.dropped() {
                0 => String::new(),
                d => format!(", {d} dropped by the source (processing behind)"),
            };
            eprintln!(
                "  {n}{} frames, {fps:.1} fps{eta}{dropped}",
                total.map(|t| format!("/{t}")).unwrap_or_default()
            );
        }
    }
    // Every stop leaves the vehicle holding station with neutral sticks, and the recording says
    // why the run ended.
    let why = match stop_signal() {
        Some(libc::SIGINT) => "SIGINT".to_string(),
        Some(libc::SIGTERM) => "SIGTERM".to_string(),
        Some(s) => format!("signal {s}"),
        None if a.max_frames.is_some_and(|m| n >= m) => "--max-frames reached".into(),
        None => "end of the source".into(),
    };
    let t_end = last_t.unwrap_or_default();
    let neutral = sink.stop(t_end, &why)?;
    if let Some(r) = &mut rec {
        if stop_signal().is_some() {
            r.command(&json!({"t": t_end.secs(), "command": "hold", "session": null, "safety": format!("stopped by {why}")}))?;
        }
        r.end(&json!({"t": t_end.secs(), "reason": why, "frames": n, "setpoint": neutral, "commands": commands.len()}))?;
    }
    eprintln!(
        "run: {n} frames in {:.1} s ({} dropped by the source); commands: {}; vehicle: {}",
        start.elapsed().as_secs_f64(),
        source.dropped(),
        if commands.is_empty() {
            "none".to_string()
        } else {
            commands.iter().map(|c| c.1.as_str()).collect::<Vec<_>>().join(" ")
        },
        sink.describe()
    );
    eprintln!("{}", lat.report());
    outputs.finish()?;
    Ok((commands, lat.total.get(1..).unwrap_or(&[]).to_vec()))
}

/// Where annotated frames go: a folder of JPEGs, and GStreamer writers (a video file, a live
/// window).
struct Outputs {
    dir: Option<PathBuf>,
    #[cfg(feature = "video")]
    videos: Vec<diversign_media::video_out::VideoWriter>,
}

impl Outputs {
    fn open(a: &RunArgs) -> Result<Outputs> {
        let video_file = a.annotate.as_deref().filter(|p| diversign_media::is_video_path(p));
        #[cfg(not(feature = "video"))]
        {
            if let Some(p) = video_file {
                anyhow::bail!(
                    "--annotate {}: writing video needs GStreamer: build with `--features video` (or give a folder)",
                    p.display()
                );
            }
            if a.show.is_some() {
                anyhow::bail!("--show needs GStreamer: build with `--features video`");
            }
        }
        let dir = match &a.annotate {
            Some(d) if video_file.is_none() => {
                crate::files::out_dir(d, a.force)?;
                Some(d.clone())
            }
            _ => None,
        };
        if let Some(p) = video_file {
            crate::files::check_new(p, a.force)?;
        }
        #[cfg(feature = "video")]
        let videos = {
            use diversign_media::video_out::VideoWriter;
            let file = video_file.map(VideoWriter::file).transpose()?;
            let show = a.show.as_deref().map(VideoWriter::display).transpose()?;
            file.into_iter().chain(show).collect()
        };
        Ok(Outputs {
            dir,
            #[cfg(feature = "video")]
            videos,
        })
    }

    fn wanted(&self) -> bool {
        #[cfg(feature = "video")]
        if !self.videos.is_empty() {
            return true;
        }
        self.dir.is_some()
    }

    fn write(&mut self, img: &diversign_hands::image::RgbImage, t: diversign_core::Timestamp) -> Result<()> {
        if let Some(d) = &self.dir {
            annotate::write_jpeg(img, &d.join(annotated_file(t.secs())))?;
        }
        #[cfg(feature = "video")]
        for v in &mut self.videos {
            v.push(img, t)?;
        }
        Ok(())
    }

    /// Completes the video file (the window just closes).
    fn finish(self) -> Result<()> {
        #[cfg(feature = "video")]
        for v in self.videos {
            v.finish()?;
        }
        Ok(())
    }
}
