//! A run's description, [`RunInfo`]: the recording's `config.json`, the console's `info` (with the
//! gesture card its page shows) and the Zenoh `…/info` sample are this one record.

use diversign_recognize::quality::QualityGate;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::PathBuf;

/// What a run is: its source and clock, the logic's condition, the vehicle, perception, the
/// reference set, the build, and the gestures it understands. Every field reads as its default
/// from a description that lacks it (a recording from an older version).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct RunInfo {
    /// The source.
    pub source: String,
    /// Frames per second of the run's clock.
    pub fps: f64,
    /// The interaction condition (`formed`, `full`, …).
    pub condition: String,
    /// The vehicle sink.
    pub vehicle: String,
    /// The reference set's file (none: the bundled one).
    pub refset: Option<PathBuf>,
    /// The hands backend.
    pub backend: String,
    /// The CPUs the hands graph is pinned to, when it is.
    pub pinned: Option<String>,
    /// Hands tracked at most.
    pub max_hands: usize,
    /// Palm detection every this many frames while tracking (none: only when a hand is lost).
    pub redetect_every: Option<u32>,
    /// The gesture that makes the next frame re-detect (`none`).
    pub detect_on: String,
    /// Which hands are the diver's when more people are in view.
    pub diver: String,
    /// Where annotated frames go.
    pub annotate: Option<PathBuf>,
    /// The vehicle's name (the console's title, Zenoh's key chunk).
    pub name: String,
    /// Conditioning for water (`auto`, `on`, `off`).
    pub enhance: String,
    /// The landmark-quality gate's bars.
    pub gate: QualityGate,
    /// The video decoder asked for (`auto`, `software`, `hardware`).
    pub decoder: String,
    /// Frames are decoded down to this width, when set.
    pub decode_width: Option<u32>,
    /// diversign's version.
    pub version: String,
    /// The gesture card: what each gesture of the run's vocabulary means.
    pub gestures: Vec<GestureCard>,
    /// A recording the operator started mid-run: when, seconds on the run's clock…
    #[serde(skip_serializing_if = "Option::is_none")]
    pub started_at_s: Option<f64>,
    /// …and from where (`console`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub started_by: Option<String>,
    /// The publishing Zenoh session's id, on the `…/info` sample (a watcher that hears the
    /// vehicle again knows by it whether this is the same run) and in a watcher's recording.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub run: Option<String>,
    /// Who made the recording when it was not the run itself (`diversign watch`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recorded_by: Option<String>,
    /// More that a caller says of the run (the demo's `demo` and `water`); a key that is one of
    /// the fields above is not written twice ([`RunInfo::FIELDS`], [`RunInfo::with_more`]).
    #[serde(flatten)]
    pub more: Map<String, Value>,
}

impl RunInfo {
    /// The names of the typed fields, as written.
    pub const FIELDS: [&'static str; 23] = [
        "source",
        "fps",
        "condition",
        "vehicle",
        "refset",
        "backend",
        "pinned",
        "max_hands",
        "redetect_every",
        "detect_on",
        "diver",
        "annotate",
        "name",
        "enhance",
        "gate",
        "decoder",
        "decode_width",
        "version",
        "gestures",
        "started_at_s",
        "started_by",
        "run",
        "recorded_by",
    ];

    /// The description with a caller's `more`, less any key that names a typed field (which the
    /// typed field says; a JSON object with a key twice is not one reader agrees on).
    pub fn with_more(mut self, more: &Map<String, Value>) -> RunInfo {
        self.more = more
            .iter()
            .filter(|(k, _)| !Self::FIELDS.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        self
    }
}

/// One line of the gesture card.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct GestureCard {
    /// The gesture's name.
    pub gesture: String,
    /// The command it asks for.
    pub command: String,
    /// Hands it uses.
    pub hands: u8,
    /// What it looks like.
    pub shape: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_typed_fields_are_the_fields_written_and_a_caller_cannot_write_one_twice() {
        let every = RunInfo {
            started_at_s: Some(1.0),
            started_by: Some("console".into()),
            run: Some("z".into()),
            recorded_by: Some("w".into()),
            ..RunInfo::default()
        };
        let text = serde_json::to_string(&every).unwrap_or_else(|e| panic!("{e}"));
        let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        let keys: Vec<&str> =
            v.as_object().map(|m| m.keys().map(String::as_str).collect()).unwrap_or_default();
        assert_eq!(keys, RunInfo::FIELDS);
        let mut more = Map::new();
        more.insert("source".into(), "elsewhere".into());
        more.insert("demo".into(), true.into());
        let info = RunInfo { source: "cam".into(), ..RunInfo::default() }.with_more(&more);
        let text = serde_json::to_string(&info).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(text.matches("\"source\"").count(), 1, "{text}");
        assert!(text.contains(r#""source":"cam""#) && text.ends_with(r#""demo":true}"#), "{text}");
    }

    #[test]
    fn a_description_comes_back_as_it_went_and_an_old_one_still_reads() {
        let mut more = Map::new();
        more.insert("water".into(), "1C:2".into());
        let info = RunInfo {
            source: "images:data/demo".into(),
            fps: 15.0,
            condition: "formed".into(),
            vehicle: "sim".into(),
            backend: "litert".into(),
            max_hands: 2,
            detect_on: "none".into(),
            name: "rov".into(),
            version: "0.1.0".into(),
            gestures: vec![GestureCard {
                gesture: "Hold".into(),
                command: "hold".into(),
                hands: 1,
                shape: "fist".into(),
            }],
            more,
            ..RunInfo::default()
        };
        let text = serde_json::to_string(&info).unwrap_or_else(|e| panic!("{e}"));
        assert!(text.starts_with(r#"{"source":"images:data/demo","fps":15.0"#), "{text}");
        assert!(text.ends_with(r#""water":"1C:2"}"#), "the caller's fields last: {text}");
        assert_eq!(serde_json::from_str::<RunInfo>(&text).ok(), Some(info));
        // A config.json of an older version: fields missing, one it no longer knows.
        let old: RunInfo =
            serde_json::from_str(r#"{"source":"a.mp4","condition":"full","annotate":"out","old":1}"#)
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((old.source.as_str(), old.annotate), ("a.mp4", Some(PathBuf::from("out"))));
        assert_eq!((old.gate, old.more.get("old")), (QualityGate::default(), Some(&Value::from(1))));
    }
}
