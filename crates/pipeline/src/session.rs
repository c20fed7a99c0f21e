//! A run driven to its end: before every frame the stop is asked and the controls waiting (from
//! the console, over Zenoh) are applied; every observer hears every frame; an error mid-run ends
//! the run like a stop (the vehicle neutral, every observer hears the end and why) and is then
//! returned. The binary supplies the observers, the outlets and how a stop is noticed (signals).

use crate::annotate::Annotator;
use crate::control::{ControlRequest, ControlView, Controller};
use crate::record::Recorder;
use crate::{EndEvent, EndReason, FrameEvent, Observer, Pipeline, PipelineError};
use std::time::Instant;

/// A run's outputs as one: the recording, the annotated frames, and the controller that does
/// what the outlets' controls ask.
pub struct Session {
    /// The recording (`--record`, or started by a control).
    pub recorder: Option<Recorder>,
    /// Annotated frames, video files, the live window.
    pub annotator: Annotator,
    /// Does what controls ask (none: controls are not taken).
    pub controller: Option<Controller>,
    /// Seconds the outlets keep serving the final state after a run that was not stopped.
    pub linger: f64,
}

impl Session {
    /// Only annotated frames (or nothing): no recording, no controller.
    pub fn annotated(annotator: Annotator) -> Session {
        Session { recorder: None, annotator, controller: None, linger: 0.0 }
    }

    /// Drives `p` to its end (see [`drive`]) with [`Progress`] lines and the `outlets` (the
    /// console, the publisher: kept by the caller, to read their figures afterwards), then
    /// lingers, says how the run went (the summary, the latency table) and closes the outlets.
    /// `log` gets every line the operator should see; `stop()` names why to stop (a signal).
    pub fn run(
        &mut self,
        p: &mut Pipeline,
        mut outlets: Vec<&mut dyn Outlet>,
        stop: &dyn Fn() -> Option<EndReason>,
        log: &dyn Fn(String),
    ) -> Result<EndEvent, PipelineError> {
        log(format!("run: {}", p.header()));
        let start = Instant::now();
        let mut progress = Progress::new(log);
        let mut d = Drive {
            observers: vec![&mut progress, &mut self.annotator],
            recorder: &mut self.recorder,
            outlets: outlets.iter_mut().map(|o| &mut **o as &mut dyn Outlet).collect(),
            controller: self.controller.as_ref(),
        };
        let end = drive(p, &mut d, stop, &mut |l| log(format!("run: {l}")))?;
        drop(d);
        if self.linger > 0.0 && !outlets.is_empty() && !matches!(end.reason, EndReason::Signal(_)) {
            log(format!(
                "console: the run ended; serving its final state for {} s (Ctrl-C ends)",
                self.linger
            ));
            // At most a day (the flag's bound), whatever a caller gives.
            let until = Instant::now() + std::time::Duration::from_secs_f64(self.linger.min(86_400.0));
            while Instant::now() < until && stop().is_none() {
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        }
        log(format!("run: {}", p.summary(start.elapsed().as_secs_f64())));
        log(p.latency.report());
        for o in outlets.iter_mut() {
            // What is queued goes out, then a publisher's liveliness token goes: watchers see the end.
            o.close();
        }
        Ok(end)
    }
}

/// An observer that also takes controls from the surface (the console, the Zenoh publisher).
pub trait Outlet: Observer {
    /// Controls received since the last call.
    fn take_controls(&mut self) -> Vec<ControlRequest>;
    /// Where a control's effect is shown, if it is shown here.
    fn view(&self) -> Option<&dyn ControlView> {
        None
    }
    /// What a publishing outlet measured (none for others).
    fn published(&self) -> Option<Published> {
        None
    }
    /// The run is over: what is queued goes out, then the outlet closes.
    fn close(&mut self) {}
}

/// What a publishing outlet measured during a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Published {
    /// Nanoseconds the outlet spent on each frame.
    pub frame_ns: Vec<u64>,
    /// Samples handed to the transport.
    pub sent: u64,
    /// Samples dropped.
    pub dropped: u64,
}

/// What a drive feeds and serves.
pub struct Drive<'a> {
    /// Observers of every frame (progress, the annotator).
    pub observers: Vec<&'a mut dyn Observer>,
    /// The recording, when there is one (controls can start and stop it).
    pub recorder: &'a mut Option<Recorder>,
    /// The console and the publisher.
    pub outlets: Vec<&'a mut dyn Outlet>,
    /// Does what controls ask (none: controls are not taken).
    pub controller: Option<&'a Controller>,
}

impl Drive<'_> {
    /// Every observer of one step.
    fn all(&mut self) -> Vec<&mut dyn Observer> {
        let mut v: Vec<&mut dyn Observer> = Vec::new();
        for o in self.observers.iter_mut() {
            v.push(&mut **o);
        }
        if let Some(r) = self.recorder.as_mut() {
            v.push(r);
        }
        for o in self.outlets.iter_mut() {
            v.push(&mut **o);
        }
        v
    }

    /// Applies the controls waiting; returns what to log.
    fn controls(&mut self, p: &mut Pipeline) -> Vec<String> {
        let Some(c) = self.controller else { return Vec::new() };
        let mut requests = Vec::new();
        for o in self.outlets.iter_mut() {
            requests.extend(o.take_controls());
        }
        if requests.is_empty() {
            return Vec::new();
        }
        let view = self.outlets.iter().find_map(|o| o.view());
        c.apply(view, requests, p, self.recorder)
    }
}

/// Drives `p` to its end: the source ends, `--max-frames` is reached, or `stop()` names why
/// (a signal). `log` gets the lines the operator should see. Returns the end; an error mid-run
/// is returned after the run was finished like a stop.
pub fn drive(
    p: &mut Pipeline,
    d: &mut Drive,
    stop: &dyn Fn() -> Option<EndReason>,
    log: &mut dyn FnMut(String),
) -> Result<EndEvent, PipelineError> {
    let mut stopped = None;
    let failed = loop {
        if let Some(r) = stop() {
            log(format!("stopped by a signal ({r}) after {} frames; finishing the outputs", p.frames()));
            stopped = Some(r);
            break None;
        }
        for line in d.controls(p) {
            log(format!("control: {line}"));
        }
        match p.step(&mut d.all()) {
            Ok(true) => {}
            Ok(false) => break None,
            Err(e) => break Some(e),
        }
    };
    if let Some(e) = failed {
        let reason = EndReason::Error(e.to_string());
        log(format!("{reason}; the vehicle is sent neutral and the outputs finished"));
        if let Err(e2) = p.finish(Some(reason), &mut d.all()) {
            log(format!("finishing after the error: {e2}"));
        }
        return Err(e);
    }
    p.finish(stopped, &mut d.all())
}

/// What an operator watching a run needs to read, as lines for `log`: warnings about frames, the
/// safety hold, the vehicle's control state and whether it is heard, progress every 50 frames
/// (with the ETA of a file and the frames a live source dropped). The clock here only measures
/// the frame rate shown.
pub struct Progress<'a> {
    start: Instant,
    /// The vehicle's control state last said, and whether "not heard" was said.
    control: Option<(diversign_vehicle::control::Control, Option<String>)>,
    unheard_said: bool,
    /// Whether the vehicle was heard at the last frame, and whether it ever was.
    heard: Option<bool>,
    ever_heard: bool,
    /// Whether the last frame had a person in view and no hand, and when that was last said.
    person: bool,
    person_said: Option<f64>,
    log: &'a dyn Fn(String),
}

/// "A diver is in view but no hand is found" is said at most once in this many seconds.
pub const PERSON_SAID_EVERY_S: f64 = 5.0;

impl<'a> Progress<'a> {
    /// Progress from now on, into `log`.
    pub fn new(log: &'a dyn Fn(String)) -> Progress<'a> {
        Progress {
            start: Instant::now(),
            control: None,
            unheard_said: false,
            heard: None,
            ever_heard: false,
            person: false,
            person_said: None,
            log,
        }
    }
}

impl Observer for Progress<'_> {
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        match (f.image, f.problem) {
            (Some(_), Some(note)) => (self.log)(format!("warning: {}: {note}", f.name)),
            (None, p) if !f.stalled => {
                // (A decode error may already start with the frame's name.)
                let p = p.unwrap_or("no image");
                let p = p.strip_prefix(f.name).and_then(|r| r.strip_prefix(": ")).unwrap_or(p);
                (self.log)(format!("warning: {}: {p} — treated as a frame without hands", f.name))
            }
            _ => {}
        }
        if let Some(why) = f.commands.iter().find_map(|c| c.safety.as_deref()) {
            (self.log)(format!("safety: no frame from the source — the vehicle holds station ({why})"));
        }
        match (&f.person, self.person) {
            (Some(p), false) => {
                let t = f.t.secs();
                if self.person_said.is_none_or(|s| t - s >= PERSON_SAID_EVERY_S) {
                    (self.log)(format!(
                        "perception: a diver is in view but no hand is found at {t:.2} s (body {:.0} px, \
                         score {:.2}): dark gloves, or hands too small or hidden",
                        p.body_px, p.score
                    ));
                    self.person_said = Some(t);
                }
                self.person = true;
            }
            (None, true) => self.person = false,
            _ => {}
        }
        let v = &f.vehicle;
        if v.kind == diversign_vehicle::SinkKind::Mavlink && v.heard != self.heard {
            let t = f.t.secs();
            match (v.heard, self.ever_heard) {
                (Some(true), false) => (self.log)(format!(
                    "vehicle: first heard at {t:.2} s ({}, mode {})",
                    if v.armed == Some(true) { "armed" } else { "disarmed" },
                    v.reported_mode.as_deref().unwrap_or("unknown")
                )),
                (Some(true), true) => (self.log)(format!("vehicle: heard again at {t:.2} s")),
                (Some(false), true) if self.heard == Some(true) => (self.log)(format!(
                    "vehicle: lost at {t:.2} s (no autopilot HEARTBEAT): nothing is sent until it is heard again"
                )),
                _ => {}
            }
            self.ever_heard |= v.heard == Some(true);
            self.heard = v.heard;
        }
        if v.kind == diversign_vehicle::SinkKind::Mavlink {
            // A change of hands, or of why (a `--take-control` refused keeps the state).
            let now = (v.control, v.control_why.clone());
            if self.control.as_ref() != Some(&now) {
                (self.log)(format!("control: {} — {}", v.control.as_str(), now.1.as_deref().unwrap_or("")));
                self.control = Some(now);
            }
            if v.heard == Some(false) && !self.unheard_said && self.start.elapsed().as_secs_f64() > 2.0 {
                (self.log)(
                    "warning: the vehicle is not heard on MAVLink (no autopilot HEARTBEAT): nothing is \
                     sent to it; check the --vehicle endpoint (BlueOS: tcpout:127.0.0.1:5777 or \
                     udpout:<vehicle>:14550)"
                        .into(),
                );
                self.unheard_said = true;
            } else if v.heard == Some(true) {
                self.unheard_said = false;
            }
        }
        let n = f.index + 1;
        if n.is_multiple_of(50) {
            let fps = n as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            let total = f.frames_total;
            let eta = total
                .map(|t| format!(", ETA {:.0} s", (t.saturating_sub(n)) as f64 / fps))
                .unwrap_or_default();
            let dropped = match f.dropped {
                0 => String::new(),
                d => format!(", {d} dropped by the source (processing behind)"),
            };
            let of = total.map(|t| format!("/{t}")).unwrap_or_default();
            (self.log)(format!("  {n}{of} frames, {fps:.1} fps{eta}{dropped}"));
        }
        Ok(())
    }
}
