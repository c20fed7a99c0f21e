//! What a replay, the report and the recordings browser read of a recognition line:
//! [`LabelLine`], the few fields of a [`crate::Recognition`] that any recognizer's log carries,
//! read leniently enough that every log and recording ever written still opens; and what the
//! evaluation writes besides a recording's records: a session log's line ([`SessionLine`], the
//! real-clip sessions) and a replay's state line ([`ReplayState`]).

use serde::de::{Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::Deserialize;
use serde_json::Value;
use std::borrow::Cow;
use std::fmt;

/// A line of a recognition log as the replay reads it: `t` and `label` (required by the reader),
/// the `session` it belongs to (logs that hold several), and the recognizer's `candidate` and
/// `gate_ratio` where it logged them. These are [`crate::Recognition`]'s fields of the same
/// names; every other field of a line is ignored, so that a log written by another recognizer
/// (a label and a time per frame) replays too. `t` and `session` are kept as they were written,
/// for the reader to say what is wrong with them.
#[derive(Debug, Default, Deserialize)]
pub struct LabelLine<'a> {
    /// Seconds (the reader requires a number).
    #[serde(default)]
    pub t: Option<Value>,
    /// The label handed to the logic (a gesture, `REJECT`, `NONE`).
    #[serde(default, borrow)]
    pub label: Option<Cow<'a, str>>,
    /// The session: a string or a number; absent, the one unnamed session.
    #[serde(default)]
    pub session: Option<Value>,
    /// The class the recognizer's decision was about.
    #[serde(default, borrow)]
    pub candidate: Option<Cow<'a, str>>,
    /// Distance over that class's gate (≤ 1 accepted).
    #[serde(default)]
    pub gate_ratio: Option<f64>,
    /// The frame's name (kept as written: a line whose `name` is not a text still replays).
    #[serde(default)]
    pub name: Option<Value>,
    /// The frame's index; in recordings made before the one schema (2026-12-22), its name.
    #[serde(default)]
    pub frame: Option<Value>,
    /// How many hands were found: a recording's list of hands, or a session log's count.
    #[serde(default)]
    pub hands: HandsSeen,
}

impl LabelLine<'_> {
    /// `t`, when it is a number (a reader that must say what is wrong with it reads `t` itself).
    pub fn seconds(&self) -> Option<f64> {
        self.t.as_ref().and_then(Value::as_f64)
    }

    /// The frame's name: `name`, or an older recording's `frame` when that is a string.
    pub fn frame_name(&self) -> Option<String> {
        match (&self.name, &self.frame) {
            (Some(Value::String(n)), _) => Some(n.clone()),
            (None, Some(Value::String(s))) => Some(s.clone()),
            _ => None,
        }
    }
}

/// The number of hands a line says were found: the length of a recording's `hands` list (each
/// hand skipped over, not built), or the count a session log writes; 0 when absent or anything
/// else (a field the replay does not use must not stop a log from replaying).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HandsSeen(pub usize);

impl<'de> Deserialize<'de> for HandsSeen {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<HandsSeen, D::Error> {
        struct Count;
        impl<'de> Visitor<'de> for Count {
            type Value = HandsSeen;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a list of hands or a count")
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<HandsSeen, E> {
                Ok(HandsSeen(usize::try_from(n).unwrap_or(usize::MAX)))
            }
            fn visit_unit<E: serde::de::Error>(self) -> Result<HandsSeen, E> {
                Ok(HandsSeen(0))
            }
            fn visit_i64<E: serde::de::Error>(self, _: i64) -> Result<HandsSeen, E> {
                Ok(HandsSeen(0))
            }
            fn visit_f64<E: serde::de::Error>(self, _: f64) -> Result<HandsSeen, E> {
                Ok(HandsSeen(0))
            }
            fn visit_bool<E: serde::de::Error>(self, _: bool) -> Result<HandsSeen, E> {
                Ok(HandsSeen(0))
            }
            fn visit_str<E: serde::de::Error>(self, _: &str) -> Result<HandsSeen, E> {
                Ok(HandsSeen(0))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<HandsSeen, A::Error> {
                while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
                Ok(HandsSeen(0))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<HandsSeen, A::Error> {
                let mut n = 0;
                while seq.next_element::<IgnoredAny>()?.is_some() {
                    n += 1;
                }
                Ok(HandsSeen(n))
            }
        }
        d.deserialize_any(Count)
    }
}

/// A line of an assembled session log (the real-clip sessions `data/sessions`): a recognition as
/// a replay reads it ([`LabelLine`]'s fields), with what the session was made of.
#[derive(Clone, Debug, serde::Serialize, PartialEq)]
pub struct SessionLine<'a> {
    /// Seconds on the session's clock (to the microsecond).
    pub t: f64,
    /// The session.
    pub session: &'a str,
    /// The label handed to the logic.
    pub label: &'a str,
    /// Distance to the nearest reference of the candidate class (four decimals).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Vote margin.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<u32>,
    /// The class the recognizer's decision was about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub candidate: Option<&'a str>,
    /// Distance over that class's gate (four decimals).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gate_ratio: Option<f64>,
    /// Hands the recognizer was given (a count, where a recording lists them).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hands: Option<usize>,
    /// The frame of the clip it came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clip_frame: Option<usize>,
    /// What the diver was doing (the clip's label, or `NONE`).
    pub truth: &'a str,
    /// The clip (empty when nothing was in view).
    pub clip: &'a str,
}

/// A replay's `commands.jsonl` line: a [`crate::CommandRecord`]'s first three fields — a replay
/// sends nothing, so it has no delivery — and it reads back as one.
#[derive(Clone, Debug, serde::Serialize, Deserialize, PartialEq)]
pub struct ReplayCommand {
    /// Seconds.
    pub t: f64,
    /// The command.
    pub command: diversign_core::Command,
    /// The session, as the log named it.
    pub session: Value,
}

/// A replay's `states.jsonl` line: the logic's state after a frame of a session.
#[derive(Clone, Debug, serde::Serialize, Deserialize, PartialEq)]
pub struct ReplayState {
    /// Seconds.
    pub t: f64,
    /// The session, as the log named it.
    pub session: Value,
    /// The frame's label.
    pub label: String,
    /// The logic's state after it.
    pub state: crate::LogicState,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{HandSample, Recognition};

    #[test]
    fn a_recorded_recognition_reads_as_the_line_a_replay_takes() {
        let r = Recognition {
            t: 1.25,
            frame: 7,
            label: "REJECT".into(),
            candidate: Some("Hold".into()),
            gate_ratio: Some(1.1604),
            hands: vec![HandSample::boxed([1.5, 2.0, 30.1, 40.0])],
            ..Recognition::default()
        };
        let text = serde_json::to_string(&r).unwrap_or_else(|e| panic!("{e}"));
        let line: LabelLine = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(line.seconds(), Some(r.t));
        assert_eq!(line.label.as_deref(), Some("REJECT"));
        assert_eq!((line.candidate.as_deref(), line.gate_ratio), (Some("Hold"), Some(1.1604)));
        assert_eq!(line.session, None);
        assert_eq!((line.hands, line.frame_name()), (HandsSeen(1), Some(String::new())));
    }

    #[test]
    fn a_replay_s_command_line_is_a_command_record_s_first_fields() {
        let c = ReplayCommand {
            t: 2.5,
            command: diversign_core::Command::Descend,
            session: Value::from("real-a"),
        };
        let text = serde_json::to_string(&c).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(text, r#"{"t":2.5,"command":"descend","session":"real-a"}"#);
        let r: crate::CommandRecord = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((r.t, r.command, r.session, r.delivery), (c.t, c.command, Some(c.session), None));
    }

    #[test]
    fn older_recordings_and_session_logs_read_too() {
        let old: LabelLine = serde_json::from_str(
            r#"{"t":0.5,"frame":"a.jpg","label":"Hold","hands":[{"box":[0,0,1,1]},{"box":[2,2,3,3]}]}"#,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((old.frame_name().as_deref(), old.hands), (Some("a.jpg"), HandsSeen(2)));
        let log: LabelLine =
            serde_json::from_str(r#"{"t":0.1,"session":"real-a","label":"Hold","hands":2,"clip":"x"}"#)
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((log.hands, log.session), (HandsSeen(2), Some(Value::from("real-a"))));
        // Fields the replay does not use, of another type than diversign writes, are read past.
        for odd in [r#""two""#, "2.5", "-1", "true", r#"{"n":2}"#] {
            let line = format!(r#"{{"t":0,"label":"Hold","hands":{odd},"name":7}}"#);
            let l: LabelLine = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line}: {e}"));
            assert_eq!(
                (l.hands, l.frame_name(), l.label.as_deref()),
                (HandsSeen(0), None, Some("Hold")),
                "{line}"
            );
        }
    }
}
