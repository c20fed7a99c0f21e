//! Recognition logs: JSONL, one object per frame, `{"t": seconds, "label": …, "session": …}` —
//! a recording's `recognitions.jsonl`, or any recognizer's log — each line read as the wire's
//! [`LabelLine`] (the fields of a recognition a replay takes).
//!
//! Other fields are allowed and ignored here (those the view reads besides, a frame's name and its
//! hands, are read past whatever their type). Frames are grouped by `session` (a string or number;
//! absent means the one unnamed session) in order of first appearance; time may not go backwards
//! within a session.

use crate::EvalError;
use diversign_core::{Label, Timestamp, Vocabulary};
use diversign_wire::LabelLine;
use serde_json::Value;
use std::path::Path;

/// One frame of a recognition log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The frame's time.
    pub t: Timestamp,
    /// What was recognised.
    pub label: Label,
    /// 1-based line in the log file.
    pub line: usize,
    /// The recognizer's best class before the rejection gate (`candidate` field), if logged.
    pub candidate: Option<Label>,
    /// Distance over that class's gate (`gate_ratio` field; ≤ 1 accepted), if logged.
    pub gate_ratio: Option<f32>,
}

/// The frames of one session, in time order.
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    /// The session's name (`None` for a log without `session` fields).
    pub name: Option<String>,
    /// The session field exactly as it appeared (string or number), echoed into outputs.
    pub value: Value,
    /// The frames.
    pub frames: Vec<Frame>,
}

/// A parsed recognition log.
#[derive(Clone, Debug, PartialEq)]
pub struct RecognitionLog {
    /// The file it came from (for messages).
    pub file: String,
    /// Its sessions, in order of first appearance.
    pub sessions: Vec<Session>,
    /// True if any frame carried a `session` field.
    pub has_sessions: bool,
    /// What was read past (a last line cut by a crash), for the user.
    pub warnings: Vec<String>,
}

/// How to treat questionable input.
#[derive(Clone, Copy, Debug, Default)]
pub struct LogOptions {
    /// Map labels that are not in the vocabulary to `REJECT` instead of failing.
    pub unknown_label_as_reject: bool,
}

/// Reads a recognition log file.
pub fn read_log(path: &Path, vocab: &Vocabulary, opts: LogOptions) -> Result<RecognitionLog, EvalError> {
    let text = diversign_core::text::read_utf8(path).map_err(|e| EvalError::text(path, e))?;
    parse_log(&text, &path.display().to_string(), vocab, opts)
}

/// Parses recognition-log text; `file` names it in errors.
pub fn parse_log(
    text: &str,
    file: &str,
    vocab: &Vocabulary,
    opts: LogOptions,
) -> Result<RecognitionLog, EvalError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut sessions: Vec<Session> = Vec::new();
    let mut has_sessions = false;
    let mut current: usize = usize::MAX;
    let mut warnings = Vec::new();
    // A recording is appended line by line: a last line without its newline whose JSON ends early
    // is where a crash cut the file. Anything else that does not parse is corruption.
    let unterminated = !text.is_empty() && !text.ends_with('\n');
    let n_lines = text.lines().count();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let rec: LabelLine = match serde_json::from_str(raw) {
            Ok(r) => r,
            Err(e) if unterminated && line == n_lines && cut_short(&e, raw) => {
                warnings.push(format!(
                    "{file}:{line}: the last line is cut short (the recording stopped mid-write); replayed up to line {}",
                    line - 1
                ));
                break;
            }
            Err(e) => return Err(EvalError::line(file, line, format!("bad JSON: {e}"))),
        };
        let t = match rec.t {
            None | Some(Value::Null) => return Err(EvalError::line(file, line, "missing field `t`")),
            Some(Value::Number(n)) => n
                .as_f64()
                .ok_or_else(|| EvalError::line(file, line, format!("`t` = {n} is not a usable number")))?,
            Some(other) => {
                return Err(EvalError::line(
                    file,
                    line,
                    format!("`t` must be a number of seconds, found {other}"),
                ))
            }
        };
        let t = Timestamp::from_secs(t).map_err(|e| EvalError::line(file, line, format!("`t`: {e}")))?;
        let label_name = rec.label.ok_or_else(|| EvalError::line(file, line, "missing field `label`"))?;
        let label = match vocab.label(&label_name) {
            Some(l) => l,
            None if opts.unknown_label_as_reject => Label::Reject,
            None => {
                let known: Vec<&str> = vocab.gestures().iter().map(|g| g.name.as_str()).collect();
                return Err(EvalError::line(
                    file,
                    line,
                    format!(
                        "unknown label {label_name:?} (vocabulary: {}, REJECT, NONE; --unknown-label-as-reject maps it to REJECT)",
                        known.join(", ")
                    ),
                ));
            }
        };
        let (name, value) = match rec.session {
            None | Some(Value::Null) => (None, Value::Null),
            Some(Value::String(s)) => (Some(s.clone()), Value::String(s)),
            Some(Value::Number(n)) => (Some(n.to_string()), Value::Number(n)),
            Some(other) => {
                return Err(EvalError::line(
                    file,
                    line,
                    format!("`session` must be a string or number, found {other}"),
                ))
            }
        };
        has_sessions |= name.is_some();
        if current >= sessions.len() || sessions[current].name != name {
            current = match sessions.iter().position(|s| s.name == name) {
                Some(k) => k,
                None => {
                    sessions.push(Session { name, value, frames: Vec::new() });
                    sessions.len() - 1
                }
            };
        }
        let s = &mut sessions[current];
        if let Some(prev) = s.frames.last() {
            if t < prev.t {
                return Err(EvalError::line(
                    file,
                    line,
                    format!(
                        "time goes backwards within session {}: t = {} after t = {} (line {})",
                        s.name.as_deref().unwrap_or("(unnamed)"),
                        t.secs(),
                        prev.t.secs(),
                        prev.line
                    ),
                ));
            }
        }
        let candidate = match rec.candidate.as_deref() {
            None => None,
            Some(c) => match vocab.label(c) {
                Some(l @ Label::Gesture(_)) => Some(l),
                _ if opts.unknown_label_as_reject => None,
                _ => return Err(EvalError::line(file, line, format!("unknown candidate {c:?}"))),
            },
        };
        let gate_ratio = match rec.gate_ratio {
            Some(g) if g.is_finite() && g >= 0.0 => Some(g as f32),
            Some(g) => {
                return Err(EvalError::line(file, line, format!("`gate_ratio` {g} must be a number >= 0")))
            }
            None => None,
        };
        s.frames.push(Frame { t, label, line, candidate, gate_ratio });
    }
    Ok(RecognitionLog { file: file.to_string(), sessions, has_sessions, warnings })
}

/// Whether `e`, from parsing `raw`, says that `raw` is JSON cut short: the input ended early, or
/// it ended in the middle of a number, which serde_json reports as an invalid number rather than
/// as an early end. A number's prefix is invalid only when it ends in `.`, `-`, `+`, `e` or `E`
/// (`0.`, `-`, `1e-`); a prefix ending in a digit is a number, and the early end is reported.
fn cut_short(e: &serde_json::Error, raw: &str) -> bool {
    e.is_eof()
        || (e.to_string().starts_with("invalid number")
            && raw.trim_end().ends_with(['.', '-', '+', 'e', 'E']))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RecognitionLog, EvalError> {
        parse_log(text, "log.jsonl", &Vocabulary::default_set(), LogOptions::default())
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn a_last_line_cut_in_a_number_is_a_cut_and_a_wrong_character_is_not() {
        for cut in ["{\"t\":0.", "{\"t\":-", "{\"t\":1e", "{\"t\":1e-", "{\"t\":0.5,\"la", "{\"t\":0.5"] {
            let log = parse(&format!("{{\"t\":0.0,\"label\":\"Hold\"}}\n{cut}")).unwrap();
            assert_eq!(log.sessions[0].frames.len(), 1, "{cut}");
            assert!(
                log.warnings[0].contains("log.jsonl:2: the last line is cut short"),
                "{cut}: {:?}",
                log.warnings
            );
        }
        let e = err("{\"t\":0.0,\"label\":\"Hold\"}\n{\"t\":0.5,\"label\":\"Ho\"x");
        assert!(e.starts_with("log.jsonl:2: bad JSON: expected"), "{e}");
        let e = err("{\"t\":0.0,\"label\":\"Hold\"}\n{\"t\":0.x");
        assert!(e.starts_with("log.jsonl:2: bad JSON: invalid number"), "{e}");
    }

    #[test]
    fn groups_sessions_and_keeps_extra_fields_out_of_the_way() {
        let log = parse(concat!(
            "{\"t\":0.0,\"label\":\"Hold\",\"session\":\"pool\",\"distance\":0.1}\n",
            "{\"t\":0.5,\"label\":\"NONE\",\"session\":\"pool\",\"hands\":[[1,2]]}\n",
            "\n",
            "{\"t\":0.0,\"label\":\"REJECT\",\"session\":2}\n",
            "{\"t\":1.0,\"label\":\"Diving\",\"session\":\"pool\"}\n",
        ))
        .unwrap();
        assert!(log.has_sessions);
        assert_eq!(log.sessions.len(), 2);
        assert_eq!(log.sessions[0].name.as_deref(), Some("pool"));
        assert_eq!(log.sessions[0].frames.len(), 3);
        assert_eq!(log.sessions[1].name.as_deref(), Some("2"));
        assert_eq!(log.sessions[1].value, serde_json::json!(2));
        assert_eq!(log.sessions[0].frames[2].line, 5);
    }

    #[test]
    fn bad_input_names_file_line_and_problem() {
        assert!(err("{\"t\":0,\"label\":\"Hold\"}\n{not json}\n").starts_with("log.jsonl:2: bad JSON"));
        assert!(err("{\"label\":\"Hold\"}").contains("log.jsonl:1: missing field `t`"));
        assert!(err("{\"t\":\"soon\",\"label\":\"Hold\"}").contains("must be a number"));
        assert!(err("{\"t\":NaN,\"label\":\"Hold\"}").contains("bad JSON"));
        assert!(err("{\"t\":1e400,\"label\":\"Hold\"}").contains("log.jsonl:1"));
        assert!(err("{\"t\":0}").contains("missing field `label`"));
        let e = err("{\"t\":1,\"label\":\"Hold\"}\n{\"t\":0.5,\"label\":\"Hold\"}");
        assert!(e.starts_with("log.jsonl:2: time goes backwards"), "{e}");
        let e = err("{\"t\":1,\"label\":\"Wave\"}");
        assert!(e.contains("unknown label \"Wave\""), "{e}");
        assert!(err("{\"t\":1,\"label\":\"Hold\",\"session\":[1]}").contains("session"));
    }

    #[test]
    fn unknown_label_maps_to_reject_only_when_asked() {
        let opts = LogOptions { unknown_label_as_reject: true };
        let log = parse_log("{\"t\":1,\"label\":\"Wave\"}", "l", &Vocabulary::default_set(), opts).unwrap();
        assert_eq!(log.sessions[0].frames[0].label, Label::Reject);
        assert!(!log.has_sessions);
    }
}
