//! Writing replay results: `commands.jsonl`, `metrics.json`, `trials.csv`, `states.jsonl`, and the
//! condition comparison table (the paper's Table III) as CSV and Markdown.

use crate::scoring::pct;
use crate::{compute_metrics, EvalError, Metrics, RecognitionLog, ReplayResult, SessionRun, Trial};
use diversign_core::Vocabulary;
use diversign_interact::Condition;
use diversign_wire::ReplayCommand;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::Path;

/// A result file, new: a link of that name (left by someone in a replaced output folder) is
/// replaced itself, never written through to its target.
fn create(path: &Path) -> Result<BufWriter<std::fs::File>, EvalError> {
    if path.symlink_metadata().is_ok_and(|m| m.file_type().is_symlink()) {
        std::fs::remove_file(path).map_err(|e| EvalError::io(path, e))?;
    }
    std::fs::File::create(path).map(BufWriter::new).map_err(|e| EvalError::io(path, e))
}

/// Writes the replay's commands ([`ReplayCommand`] lines), session by session, in time order.
pub fn write_commands(path: &Path, log: &RecognitionLog, result: &ReplayResult) -> Result<(), EvalError> {
    let mut w = create(path)?;
    let io = |e| EvalError::io(path, e);
    for (s, cmds) in log.sessions.iter().zip(&result.commands) {
        for c in cmds {
            let line = ReplayCommand { t: c.t.secs(), command: c.command, session: s.value.clone() };
            writeln!(w, "{}", serde_json::to_string(&line).unwrap_or_default()).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

/// Computes the metrics of a replay against per-session trials (from [`crate::assign_trials`]).
pub fn evaluate(
    vocab: &Vocabulary,
    log: &RecognitionLog,
    result: &ReplayResult,
    trials: &[Vec<Trial>],
) -> Metrics {
    let runs: Vec<SessionRun> = log
        .sessions
        .iter()
        .zip(&result.commands)
        .zip(trials)
        .map(|((s, c), t)| SessionRun {
            session: s.name.as_deref().unwrap_or(""),
            frames: &s.frames,
            commands: c,
            trials: t,
        })
        .collect();
    compute_metrics(vocab, &runs)
}

/// Writes `metrics.json` (the metrics plus the condition and parameters) and `trials.csv`
/// (one outcome per trial).
pub fn write_metrics(
    dir: &Path,
    metrics: &Metrics,
    condition: Condition,
    params: &Value,
) -> Result<(), EvalError> {
    let path = dir.join("metrics.json");
    let mut v = serde_json::to_value(metrics).map_err(|e| EvalError::io(&path, e.into()))?;
    if let Value::Object(m) = &mut v {
        m.insert("condition".into(), json!(condition.as_str()));
        m.insert("parameters".into(), params.clone());
    }
    let text = serde_json::to_string_pretty(&v).map_err(|e| EvalError::io(&path, e.into()))?;
    std::fs::write(&path, text + "\n").map_err(|e| EvalError::io(&path, e))?;
    let path = dir.join("trials.csv");
    let mut w = create(&path)?;
    let io = |e| EvalError::io(&path, e);
    writeln!(w, "session,start,end,intent,triggered,incorrect,first_task_command,delay_s,delay_from_start_s")
        .map_err(io)?;
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for t in &metrics.trials {
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{}",
            t.session,
            t.start,
            t.end,
            t.intent,
            t.triggered,
            t.incorrect,
            t.first_task_command.unwrap_or(""),
            opt(t.delay_s),
            opt(t.delay_from_start_s)
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)
}

fn frac(n: usize, d: usize) -> String {
    if d == 0 {
        "–".into()
    } else {
        format!("{n}/{d}")
    }
}

/// The comparison table as `(csv, markdown)`.
pub fn comparison_table(rows: &[(Condition, Metrics)]) -> (String, String) {
    let mut csv = String::from(
        "condition,n_trials,n_intervals,mtr,iftr,incorrect,n_missed,n_false_intervals,n_incorrect,tracking_premature,mean_delay_s\n",
    );
    let mut md = String::from(
        "| condition | MTR | IFTR | incorrect output | Tracking premature | mean delay (s) |\n|---|---|---|---|---|---|\n",
    );
    let num = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
    for (c, m) in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{}",
            c,
            m.n_trials,
            m.n_intervals,
            num(m.mtr),
            num(m.iftr),
            num(m.incorrect),
            m.n_missed,
            m.n_false_intervals,
            m.n_incorrect,
            num(m.tracking.premature_interruption_rate),
            num(m.response_delay.mean_s)
        );
        let _ = writeln!(
            md,
            "| {} | {} ({}) | {} ({}) | {} ({}) | {} ({}) | {} |",
            c,
            pct(m.mtr),
            frac(m.n_missed, m.n_trials),
            pct(m.iftr),
            frac(m.n_false_intervals, m.n_intervals),
            pct(m.incorrect),
            frac(m.n_incorrect, m.n_trials),
            pct(m.tracking.premature_interruption_rate),
            frac(m.tracking.n_premature, m.tracking.n_trials_ended_by_hold),
            m.response_delay.mean_s.map(|v| format!("{v:.3}")).unwrap_or_else(|| "–".into())
        );
    }
    (csv, md)
}
