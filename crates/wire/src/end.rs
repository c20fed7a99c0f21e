//! How a run ended: [`EndReason`], and the [`EndRecord`] that carries it (`end.json`, the `…/end`
//! sample, the console's `end`).

use diversign_vehicle::Setpoint;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Why a run (or a recording of it) ended. On the wire it is its text (its `Display`); programs
/// match on the variant, and a reader turns any text back into one ([`EndReason::parse`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EndReason {
    /// The source had no more frames.
    EndOfSource,
    /// `--max-frames` frames were processed.
    MaxFrames,
    /// A signal stopped the run (`SIGINT`, `SIGTERM`, `SIGHUP`, or `signal N`).
    Signal(String),
    /// An error ended the run (its message).
    Error(String),
    /// The operator stopped a recording from the console (the run goes on).
    RecordingStopped,
    /// The recording was dropped before the run ended (a panic unwinding, an unhandled error);
    /// the pipeline's own drop sent the vehicle neutral.
    CutShort,
    /// A text no variant above writes (`bench` from the Zenoh load test, or a newer version's).
    Other(String),
}

const END_OF_SOURCE: &str = "end of the source";
const MAX_FRAMES: &str = "--max-frames reached";
const RECORDING_STOPPED: &str = "recording stopped from the console";
const ERROR: &str = "error: ";
const CUT_SHORT: &str = "the run was cut short (a panic or an unhandled error): the vehicle was sent neutral";

impl EndReason {
    /// A stop from outside the source (a signal, an error): the vehicle's neutral is then also a
    /// safety hold in the commands.
    pub fn is_stop(&self) -> bool {
        matches!(self, EndReason::Signal(_) | EndReason::Error(_))
    }

    /// The reason a text on the wire says (the inverse of `Display`; never fails).
    pub fn parse(text: &str) -> EndReason {
        match text {
            END_OF_SOURCE => EndReason::EndOfSource,
            MAX_FRAMES => EndReason::MaxFrames,
            RECORDING_STOPPED => EndReason::RecordingStopped,
            CUT_SHORT => EndReason::CutShort,
            "SIGINT" | "SIGTERM" | "SIGHUP" => EndReason::Signal(text.to_string()),
            t if t
                .strip_prefix("signal ")
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())) =>
            {
                EndReason::Signal(t.to_string())
            }
            t => match t.strip_prefix(ERROR) {
                Some(e) => EndReason::Error(e.to_string()),
                None => EndReason::Other(t.to_string()),
            },
        }
    }
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EndReason::EndOfSource => f.write_str(END_OF_SOURCE),
            EndReason::MaxFrames => f.write_str(MAX_FRAMES),
            EndReason::Signal(s) | EndReason::Other(s) => f.write_str(s),
            EndReason::Error(e) => write!(f, "{ERROR}{e}"),
            EndReason::RecordingStopped => f.write_str(RECORDING_STOPPED),
            EndReason::CutShort => f.write_str(CUT_SHORT),
        }
    }
}

impl Serialize for EndReason {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for EndReason {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<EndReason, D::Error> {
        Ok(EndReason::parse(&String::deserialize(d)?))
    }
}

/// The end of a run: `end.json`, the `…/end` sample, the console's `end`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EndRecord {
    /// The last frame's time, seconds.
    pub t: f64,
    /// Why the run ended.
    pub reason: EndReason,
    /// Frames processed.
    pub frames: usize,
    /// The neutral setpoint the vehicle was left with.
    #[serde(default)]
    pub setpoint: Setpoint,
    /// Commands issued.
    pub commands: usize,
    /// A shore watcher's recording: what it heard of the run (absent in the run's own).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub heard_by_watch: Option<HeardByWatch>,
}

/// What a watcher's recording says, in `end.json`, of what it heard of the run.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct HeardByWatch {
    /// Frames heard.
    pub frames: u64,
    /// The first frame heard's number.
    pub first_frame: Option<u64>,
    /// Frames the run had that were not heard.
    pub missing: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reason_reads_back_from_its_text() {
        for r in [
            EndReason::EndOfSource,
            EndReason::MaxFrames,
            EndReason::Signal("SIGINT".into()),
            EndReason::Signal("SIGHUP".into()),
            EndReason::Signal("signal 12".into()),
            EndReason::Error("the camera went away".into()),
            EndReason::RecordingStopped,
            EndReason::CutShort,
            EndReason::Other("bench".into()),
        ] {
            assert_eq!(EndReason::parse(&r.to_string()), r, "{r}");
            let text = serde_json::to_string(&r).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(serde_json::from_str::<EndReason>(&text).ok(), Some(r));
        }
        assert_eq!(EndReason::parse("signal x"), EndReason::Other("signal x".into()));
        assert!(EndReason::parse("error: x").is_stop() && !EndReason::parse("bench").is_stop());
    }

    #[test]
    fn a_watcher_s_end_carries_what_it_heard_and_the_run_s_does_not() {
        let mut e = EndRecord {
            t: 0.3,
            reason: EndReason::EndOfSource,
            frames: 9,
            setpoint: Setpoint::default(),
            commands: 1,
            heard_by_watch: None,
        };
        let own = serde_json::to_string(&e).unwrap_or_else(|e| panic!("{e}"));
        assert!(!own.contains("heard_by_watch"), "{own}");
        e.heard_by_watch = Some(HeardByWatch { frames: 3, first_frame: Some(5), missing: 6 });
        let heard = serde_json::to_string(&e).unwrap_or_else(|e| panic!("{e}"));
        assert!(heard.ends_with(r#""heard_by_watch":{"frames":3,"first_frame":5,"missing":6}}"#), "{heard}");
        assert_eq!(serde_json::from_str::<EndRecord>(&heard).ok(), Some(e));
    }
}
