//! Trial annotations: CSV with header `session,start,end,intent` (extra columns allowed), one row per
//! Hold–task interaction. Times are in the log's seconds; `intent` is the task gesture meant.
//!
//! Parsed line by line and split on commas rather than with the `csv` crate, on purpose: the
//! format has no quoting (no field holds a comma), a byte-order mark is accepted, and every error
//! names the file, the line and the field; the crate's quoting rules would give a stray `"` a
//! meaning these files never had. The parser is fuzzed (tests/fuzz.rs).

use crate::{EvalError, RecognitionLog};
use diversign_core::{GestureId, Timestamp, Vocabulary};
use std::path::Path;

/// One annotated interaction.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// The session it belongs to (empty when the log has no sessions).
    pub session: String,
    /// Window start (inclusive).
    pub start: Timestamp,
    /// Window end (inclusive).
    pub end: Timestamp,
    /// The task gesture the diver meant.
    pub intent: GestureId,
    /// 1-based line in the trials file.
    pub line: usize,
}

/// Reads a trials CSV file.
pub fn read_trials(path: &Path, vocab: &Vocabulary) -> Result<Vec<Trial>, EvalError> {
    let text = diversign_core::text::read_utf8(path).map_err(|e| EvalError::text(path, e))?;
    parse_trials(&text, &path.display().to_string(), vocab)
}

/// Parses trials CSV text; `file` names it in errors.
pub fn parse_trials(text: &str, file: &str, vocab: &Vocabulary) -> Result<Vec<Trial>, EvalError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(EvalError::line(file, 1, "empty file: expected header `session,start,end,intent`"));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if let Some((i, dup)) = cols.iter().enumerate().find(|(i, c)| !c.is_empty() && cols[..*i].contains(c)) {
        return Err(EvalError::line(file, 1, format!("column `{dup}` appears twice (column {})", i + 1)));
    }
    let col = |name: &str| {
        cols.iter().position(|c| *c == name).ok_or_else(|| {
            EvalError::line(
                file,
                1,
                format!("missing column `{name}` (header must include session,start,end,intent)"),
            )
        })
    };
    let (cs, cst, ce, ci) = (col("session")?, col("start")?, col("end")?, col("intent")?);
    let mut trials = Vec::new();
    for (i, raw) in lines {
        let line = i + 1;
        let f: Vec<&str> = raw.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            let quoted = if raw.contains('"') {
                " (fields are not quoted in a trials file: a session whose name holds a comma or a quote cannot be named here; rename the session in the log)"
            } else {
                ""
            };
            return Err(EvalError::line(
                file,
                line,
                format!("expected {} fields, found {}{quoted}", cols.len(), f.len()),
            ));
        }
        let time = |k: usize, name: &str| -> Result<Timestamp, EvalError> {
            let v: f64 = f[k]
                .parse()
                .map_err(|_| EvalError::line(file, line, format!("`{name}` = {:?} is not a number", f[k])))?;
            Timestamp::from_secs(v).map_err(|e| EvalError::line(file, line, format!("`{name}`: {e}")))
        };
        let (start, end) = (time(cst, "start")?, time(ce, "end")?);
        if end < start {
            return Err(EvalError::line(file, line, format!("end {} is before start {}", f[ce], f[cst])));
        }
        let intent = vocab.id(f[ci]).ok_or_else(|| {
            EvalError::line(
                file,
                line,
                format!("unknown intent {:?} (not a gesture of the vocabulary)", f[ci]),
            )
        })?;
        if !vocab.command(intent).is_task() {
            return Err(EvalError::line(file, line, format!("intent {:?} is not a task gesture", f[ci])));
        }
        trials.push(Trial { session: f[cs].to_string(), start, end, intent, line });
    }
    Ok(trials)
}

/// Splits trials by the log's sessions (index-aligned with `log.sessions`), sorted by start.
///
/// A log without `session` fields takes every trial whatever its session column says. Trials of
/// one session may not overlap.
pub fn assign_trials(
    log: &RecognitionLog,
    trials: &[Trial],
    file: &str,
) -> Result<Vec<Vec<Trial>>, EvalError> {
    let mut out: Vec<Vec<Trial>> = vec![Vec::new(); log.sessions.len().max(1)];
    for t in trials {
        let k = if log.has_sessions {
            log.sessions.iter().position(|s| s.name.as_deref() == Some(t.session.as_str())).ok_or_else(
                || {
                    EvalError::line(
                        file,
                        t.line,
                        format!("session {:?} is not in the log {}", t.session, log.file),
                    )
                },
            )?
        } else {
            0
        };
        out[k].push(t.clone());
    }
    for s in &mut out {
        s.sort_by_key(|t| (t.start, t.end));
        for w in s.windows(2) {
            if w[1].start <= w[0].end {
                return Err(EvalError::line(
                    file,
                    w[1].line,
                    format!(
                        "trial overlaps the trial on line {} (start {} <= its end {})",
                        w[0].line,
                        w[1].start.secs(),
                        w[0].end.secs()
                    ),
                ));
            }
        }
    }
    out.truncate(log.sessions.len());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse_trials(text, "trials.csv", &Vocabulary::default_set()).unwrap_err().to_string()
    }

    #[test]
    fn parses_columns_in_any_order_with_extras() {
        let v = Vocabulary::default_set();
        let t = parse_trials("intent,note,end,start,session\nDiving,x,4.5,1,pool\n", "t", &v).unwrap();
        assert_eq!(t[0].intent, v.id("Diving").unwrap());
        assert_eq!(t[0].start, Timestamp(1_000_000));
        assert_eq!(t[0].end, Timestamp(4_500_000));
        assert_eq!(t[0].line, 2);
    }

    #[test]
    fn bad_input_names_file_line_and_problem() {
        assert!(err("session,start,intent\n").contains("missing column `end`"));
        assert!(err("session,start,end,intent\na,2,1,Diving\n")
            .starts_with("trials.csv:2: end 1 is before start 2"));
        assert!(err("session,start,end,intent\na,1,2,Jump\n").contains("unknown intent \"Jump\""));
        assert!(err("session,start,end,intent\na,1,2,Hold\n").contains("not a task gesture"));
        assert!(err("session,start,end,intent\na,x,2,Left\n").contains("`start` = \"x\" is not a number"));
        assert!(err("session,start,end,intent\na,1,2\n").contains("expected 4 fields, found 3"));
        assert!(err("").contains("empty file"));
    }
}
