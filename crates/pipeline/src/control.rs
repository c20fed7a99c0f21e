//! Controls from the surface: what an operator may ask of a running run (pause or resume gesture
//! control, start or stop recording, write a marker), the one JSON body that asks for them
//! (`POST /api/control` on the console, `diversign/NAME/control` on Zenoh), the request that
//! carries them to the run's loop with the channel its answer goes back on, and the
//! [`Controller`] that does what they ask between frames (all or nothing per request).

use crate::record::Recorder;
use crate::{EndEvent, EndReason, Observer, Pipeline, PipelineError};
use diversign_wire::RunInfo;
use serde::de::{Deserializer, Error as _};
use serde::Deserialize;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender};

/// One control an operator asks for (who has the vehicle is `diversign_vehicle::control::Control`).
#[derive(Clone, Debug, PartialEq)]
pub enum Operator {
    /// Pause (`true`) or resume gesture control.
    Pause(bool),
    /// Start (`true`) or stop recording.
    Record(bool),
    /// Write a marker into the recording.
    Mark(String),
}

/// Longest marker text, characters.
pub const MAX_MARK: usize = 500;

/// A control body: any of `paused`, `record`, `mark`, and the run's `token` where controls need
/// one (over Zenoh; over HTTP the `Authorization: Bearer` header carries it instead).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlBody {
    /// Pause (`true`) or resume gesture control.
    #[serde(default, deserialize_with = "paused")]
    pub paused: Option<bool>,
    /// Start (`true`) or stop recording.
    #[serde(default, deserialize_with = "record")]
    pub record: Option<bool>,
    /// A marker's text.
    #[serde(default, deserialize_with = "mark")]
    pub mark: Option<String>,
    /// The run's control token (`--token`).
    #[serde(default)]
    pub token: Option<String>,
}

fn flag<'de, D: Deserializer<'de>>(d: D, name: &str) -> Result<Option<bool>, D::Error> {
    match Value::deserialize(d)? {
        Value::Bool(b) => Ok(Some(b)),
        _ => Err(D::Error::custom(format!("\"{name}\" must be true or false"))),
    }
}

fn paused<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    flag(d, "paused")
}

fn record<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    flag(d, "record")
}

fn mark<'de, D: Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
    let Value::String(s) = Value::deserialize(d)? else {
        return Err(D::Error::custom("\"mark\" must be a text"));
    };
    let s = s.trim();
    if s.is_empty() {
        return Err(D::Error::custom("\"mark\" is empty"));
    }
    if s.chars().count() > MAX_MARK {
        return Err(D::Error::custom(format!("\"mark\" is longer than {MAX_MARK} characters")));
    }
    Ok(Some(s.to_string()))
}

/// Parses a control body: a JSON object with any of `paused` (bool), `record` (bool), `mark`
/// (non-empty text), applied in that order (a `token` is allowed and not checked here: see
/// [`parse_authorised`]).
pub fn parse_controls(body: &[u8]) -> Result<Vec<Operator>, String> {
    parse_with_token(body).map(|(c, _)| c)
}

/// Whether `a` and `b` are equal, in time independent of where they differ (tokens).
fn same_secret(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Why a control's token is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TokenRefusal {
    /// None was given.
    Missing,
    /// The one given is not the run's.
    Wrong,
}

/// Checks a control's token (`given`) against the run's (`required`; none: controls need none).
pub fn check_token(given: Option<&str>, required: Option<&str>) -> Result<(), TokenRefusal> {
    match (required, given) {
        (None, _) => Ok(()),
        (Some(_), None) => Err(TokenRefusal::Missing),
        (Some(r), Some(g)) if same_secret(g.trim(), r) => Ok(()),
        (Some(_), Some(_)) => Err(TokenRefusal::Wrong),
    }
}

/// Parses a control body that must carry the run's `token` in the body (controls over Zenoh),
/// when `required` is set.
pub fn parse_authorised(body: &[u8], required: Option<&str>) -> Result<Vec<Operator>, String> {
    let (controls, token) = parse_with_token(body)?;
    match check_token(token.as_deref(), required) {
        Ok(()) => Ok(controls),
        Err(TokenRefusal::Missing) => {
            Err("controls need the run's token: add \"token\": \"TOKEN\" (the run's --token) to the \
             control, e.g. watch NAME --token TOKEN --control JSON"
                .into())
        }
        Err(TokenRefusal::Wrong) => Err("wrong token".into()),
    }
}

/// A control body's controls and the token it carries, if any (the console takes a token there
/// when no header carries one: Cockpit's actions can put a variable in a body, not in a header).
pub fn parse_with_token(body: &[u8]) -> Result<(Vec<Operator>, Option<String>), String> {
    let v: Value = serde_json::from_slice(body).map_err(|e| format!("the body is not JSON: {e}"))?;
    if !v.is_object() {
        return Err("expected a JSON object such as {\"paused\": true}".into());
    }
    let b: ControlBody = serde_json::from_value(v).map_err(|e| {
        let e = e.to_string();
        match e.strip_prefix("unknown field ") {
            Some(rest) => format!("unknown control {}", diversign_core::text::shorten(rest, 120)),
            None => e,
        }
    })?;
    let out: Vec<Operator> =
        [b.paused.map(Operator::Pause), b.record.map(Operator::Record), b.mark.map(Operator::Mark)]
            .into_iter()
            .flatten()
            .collect();
    if out.is_empty() {
        return Err("no control given: expected paused, record or mark".into());
    }
    Ok((out, b.token))
}

/// Where a control came from: the state and the log name it ("given control by the operator
/// (Zenoh)").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// The console's `POST /api/control` (its page, a Cockpit action, a script).
    Console,
    /// `diversign/NAME/control` on Zenoh.
    Zenoh,
}

impl Origin {
    /// Who asked, as the state says it.
    pub fn by(self) -> &'static str {
        match self {
            Origin::Console => "the operator (console)",
            Origin::Zenoh => "the operator (Zenoh)",
        }
    }
}

/// Controls waiting for the run's loop, with the channel their answer goes back on.
pub struct ControlRequest {
    /// What to do, in order.
    pub controls: Vec<Operator>,
    /// Where they came from.
    pub origin: Origin,
    reply: SyncSender<Result<Value, String>>,
}

impl ControlRequest {
    /// A request from `origin`, with the receiver its answer arrives on.
    pub fn new(controls: Vec<Operator>, origin: Origin) -> (ControlRequest, Receiver<Result<Value, String>>) {
        let (reply, rx) = std::sync::mpsc::sync_channel(1);
        (ControlRequest { controls, origin, reply }, rx)
    }

    /// Answers the client: what was done (merged into the reply), or why it was refused.
    pub fn answer(self, r: Result<Value, String>) {
        let _ = self.reply.try_send(r);
    }
}

/// What shows the operator a control's effect (the live console).
pub trait ControlView {
    /// Gesture control was paused or resumed.
    fn set_paused(&self, paused: bool);
    /// A recording started (into `dir`) or stopped.
    fn set_recording(&self, active: bool, dir: Option<String>);
    /// A marker was written at `t` seconds.
    fn marked(&self, text: &str, t: f64);
}

/// Does what controls ask between frames: pauses and resumes gesture control, starts recordings
/// in new folders `rec-001`, `rec-002`, … under a root (with the run's configuration) and stops
/// them, writes markers.
pub struct Controller {
    root: PathBuf,
    config: RunInfo,
}

impl Controller {
    /// Recordings into new folders under `root`, each with `config`.
    pub fn new(root: PathBuf, config: RunInfo) -> Controller {
        Controller { root, config }
    }

    /// A new recording in the first free `rec-NNN` under the root, started at `t` seconds. A
    /// folder that exists (ours from before, or the user's) is never touched.
    pub fn start_recording(&self, t: f64) -> Result<Recorder, PipelineError> {
        let fail = |what: &PathBuf, e: std::io::Error| {
            PipelineError::Output(format!("creating {}: {e}", what.display()))
        };
        std::fs::create_dir_all(&self.root).map_err(|e| fail(&self.root, e))?;
        for k in 1..10_000 {
            let dir = self.root.join(format!("rec-{k:03}"));
            match std::fs::create_dir(&dir) {
                Ok(()) => {
                    let cfg = RunInfo {
                        started_at_s: Some(t),
                        started_by: Some("console".into()),
                        ..self.config.clone()
                    };
                    return Recorder::create(&dir, &cfg);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(fail(&dir, e)),
            }
        }
        Err(PipelineError::Output(format!("{}: no free rec-NNN folder left", self.root.display())))
    }

    /// Applies `requests` (from the console, or over Zenoh) and answers each: what was done, or
    /// why nothing was. Returns the lines the operator's log should show.
    pub fn apply(
        &self,
        view: Option<&dyn ControlView>,
        requests: Vec<ControlRequest>,
        p: &mut Pipeline,
        rec: &mut Option<Recorder>,
    ) -> Vec<String> {
        let mut log = Vec::new();
        for req in requests {
            let r = self.apply_one(view, p, rec, &req.controls, req.origin, &mut log);
            let t = p.last_time().secs();
            req.answer(r.map(|done| json!({ "done": done, "t": t })).map_err(|e| e.to_string()));
        }
        log
    }

    fn apply_one(
        &self,
        view: Option<&dyn ControlView>,
        p: &mut Pipeline,
        rec: &mut Option<Recorder>,
        controls: &[Operator],
        origin: Origin,
        log: &mut Vec<String>,
    ) -> Result<Vec<String>, PipelineError> {
        // All or nothing: a request that cannot be done whole changes nothing.
        let mut recording = rec.is_some();
        for c in controls {
            match c {
                Operator::Record(b) => recording = *b,
                Operator::Mark(_) if !recording => return Err(PipelineError::Refused(
                    "not recording: start a recording to write a marker (nothing in this request was done)"
                        .into(),
                )),
                _ => {}
            }
        }
        let mut done = Vec::new();
        let t = p.last_time().secs();
        for c in controls {
            match c {
                Operator::Pause(b) => {
                    p.set_paused(*b, origin.by())?;
                    if let Some(v) = view {
                        v.set_paused(*b);
                    }
                    let what = if *b { "paused (vehicle neutral)" } else { "resumed" };
                    log.push(format!("gesture control {what} at {t:.2} s by {}", origin.by()));
                    let what = if *b {
                        "gesture control paused: the vehicle is neutral"
                    } else {
                        "gesture control resumed"
                    };
                    done.push(what.to_string());
                }
                Operator::Record(true) => match rec {
                    Some(r) => done.push(format!("already recording into {}", r.dir().display())),
                    None => {
                        let r = self.start_recording(t)?;
                        let dir = r.dir().display().to_string();
                        log.push(format!("recording into {dir} from {t:.2} s"));
                        if let Some(v) = view {
                            v.set_recording(true, Some(dir.clone()));
                        }
                        done.push(format!("recording into {dir}"));
                        *rec = Some(r);
                    }
                },
                Operator::Record(false) => match rec.take() {
                    Some(mut r) => {
                        let e = EndEvent {
                            t: p.last_time(),
                            reason: EndReason::RecordingStopped,
                            frames: p.frames(),
                            setpoint: p.setpoint(),
                            commands: p.commands().len(),
                        };
                        r.end(&e)?;
                        let dir = r.dir().display().to_string();
                        log.push(format!("recording into {dir} stopped at {t:.2} s"));
                        if let Some(v) = view {
                            v.set_recording(false, None);
                        }
                        done.push(format!("recording stopped ({dir})"));
                    }
                    None => done.push("not recording".into()),
                },
                Operator::Mark(text) => match rec {
                    Some(r) => {
                        r.mark(t, text)?;
                        if let Some(v) = view {
                            v.marked(text, t);
                        }
                        done.push(format!("marker at {t:.2} s"));
                    }
                    None => {
                        return Err(PipelineError::Refused(
                            "not recording: start a recording to write a marker".into(),
                        ))
                    }
                },
            }
        }
        Ok(done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_parse_or_say_why() {
        assert_eq!(parse_controls(br#"{"paused": true}"#), Ok(vec![Operator::Pause(true)]));
        assert!(same_secret("abc", "abc") && !same_secret("abc", "abd") && !same_secret("abc", "abcd"));
        // Over Zenoh the token travels in the body.
        let with = br#"{"paused": false, "token": "s3cret-token"}"#;
        assert_eq!(parse_authorised(with, Some("s3cret-token")), Ok(vec![Operator::Pause(false)]));
        assert_eq!(parse_authorised(with, None), Ok(vec![Operator::Pause(false)]));
        let e = parse_authorised(br#"{"paused": false}"#, Some("s3cret-token")).unwrap_err();
        assert!(e.contains("need the run's token") && e.contains("--token"), "{e}");
        assert_eq!(
            parse_authorised(br#"{"paused": false, "token": "guess-guess"}"#, Some("s3cret-token")),
            Err("wrong token".to_string())
        );
        assert_eq!(check_token(Some("a"), Some("b")), Err(TokenRefusal::Wrong));
        assert_eq!(
            parse_controls(br#"{"mark": " buddy check ", "record": false}"#),
            Ok(vec![Operator::Record(false), Operator::Mark("buddy check".into())])
        );
        for (body, why) in [
            (&b"{"[..], "the body is not JSON"),
            (b"[1]", "expected a JSON object"),
            (b"{}", "no control given: expected paused, record or mark"),
            (
                br#"{"pause": true}"#,
                "unknown control `pause`, expected one of `paused`, `record`, `mark`, `token`",
            ),
            (br#"{"paused": "yes"}"#, "\"paused\" must be true or false"),
            (br#"{"record": 1}"#, "\"record\" must be true or false"),
            (br#"{"mark": "  "}"#, "\"mark\" is empty"),
            (br#"{"mark": 3}"#, "\"mark\" must be a text"),
        ] {
            let e = parse_controls(body).err().unwrap_or_default();
            assert!(e.starts_with(why), "{} → {e}", String::from_utf8_lossy(body));
        }
        let long = format!("{{\"mark\": \"{}\"}}", "x".repeat(MAX_MARK + 1));
        assert_eq!(
            parse_controls(long.as_bytes()).err().as_deref(),
            Some("\"mark\" is longer than 500 characters")
        );
    }

    #[test]
    fn an_answer_reaches_the_asker() {
        let (req, rx) = ControlRequest::new(vec![Operator::Pause(true)], Origin::Console);
        assert_eq!(req.controls, vec![Operator::Pause(true)]);
        req.answer(Err("the run has ended".into()));
        assert_eq!(rx.try_recv().ok(), Some(Err("the run has ended".to_string())));
    }
}
