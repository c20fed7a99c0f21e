//! Controls from the surface: what an operator may ask of a running run (pause or resume gesture
//! control, start or stop recording, write a marker), the one JSON body that asks for them
//! (`POST /api/control` on the console, `diversign/NAME/control` on Zenoh), and the request that
//! carries them to the run's loop with the channel its answer goes back on.

use serde::de::{Deserializer, Error as _};
use serde::Deserialize;
use serde_json::Value;
use std::sync::mpsc::{Receiver, SyncSender};

/// One control.
#[derive(Clone, Debug, PartialEq)]
pub enum Control {
    /// Pause (`true`) or resume gesture control.
    Pause(bool),
    /// Start (`true`) or stop recording.
    Record(bool),
    /// Write a marker into the recording.
    Mark(String),
}

/// Longest marker text, characters.
pub const MAX_MARK: usize = 500;

/// A control body: any of `paused`, `record`, `mark`.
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
/// (non-empty text); applied in that order.
pub fn parse_controls(body: &[u8]) -> Result<Vec<Control>, String> {
    let v: Value = serde_json::from_slice(body).map_err(|e| format!("the body is not JSON: {e}"))?;
    if !v.is_object() {
        return Err("expected a JSON object such as {\"paused\": true}".into());
    }
    let b: ControlBody = serde_json::from_value(v).map_err(|e| {
        let e = e.to_string();
        match e.strip_prefix("unknown field ") {
            Some(rest) => format!("unknown control {}", shorten(rest)),
            None => e,
        }
    })?;
    let out: Vec<Control> =
        [b.paused.map(Control::Pause), b.record.map(Control::Record), b.mark.map(Control::Mark)]
            .into_iter()
            .flatten()
            .collect();
    if out.is_empty() {
        return Err("no control given: expected paused, record or mark".into());
    }
    Ok(out)
}

fn shorten(s: &str) -> String {
    let shown: String = s.chars().take(120).collect();
    if s.chars().count() > 120 {
        format!("{shown}…")
    } else {
        shown
    }
}

/// Controls waiting for the run's loop, with the channel their answer goes back on.
pub struct ControlRequest {
    /// What to do, in order.
    pub controls: Vec<Control>,
    reply: SyncSender<Result<Value, String>>,
}

impl ControlRequest {
    /// A request, with the receiver its answer arrives on.
    pub fn new(controls: Vec<Control>) -> (ControlRequest, Receiver<Result<Value, String>>) {
        let (reply, rx) = std::sync::mpsc::sync_channel(1);
        (ControlRequest { controls, reply }, rx)
    }

    /// Answers the client: what was done (merged into the reply), or why it was refused.
    pub fn answer(self, r: Result<Value, String>) {
        let _ = self.reply.try_send(r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_parse_or_say_why() {
        assert_eq!(parse_controls(br#"{"paused": true}"#), Ok(vec![Control::Pause(true)]));
        assert_eq!(
            parse_controls(br#"{"mark": " buddy check ", "record": false}"#),
            Ok(vec![Control::Record(false), Control::Mark("buddy check".into())])
        );
        for (body, why) in [
            (&b"{"[..], "the body is not JSON"),
            (b"[1]", "expected a JSON object"),
            (b"{}", "no control given: expected paused, record or mark"),
            (br#"{"pause": true}"#, "unknown control `pause`, expected one of `paused`, `record`, `mark`"),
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
        let (req, rx) = ControlRequest::new(vec![Control::Pause(true)]);
        assert_eq!(req.controls, vec![Control::Pause(true)]);
        req.answer(Err("the run has ended".into()));
        assert_eq!(rx.try_recv().ok(), Some(Err("the run has ended".to_string())));
    }
}
