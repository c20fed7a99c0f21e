//! `diversign replay` as a library: a recognition log (with trials) replayed under one or every
//! condition into an output folder — commands.jsonl, states.jsonl on request, metrics.json per
//! condition, replay.json (what was replayed, for the report), the comparison table as CSV and
//! Markdown when every condition ran.

use crate::{output, EvalError, LogOptions, RecognitionLog, ReplayResult};
use diversign_core::files::{self, OutputError};
use diversign_core::Vocabulary;
use diversign_interact::{Condition, Settings};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What to replay and where.
#[derive(Clone, Debug)]
pub struct ReplayJob {
    /// The recognition log.
    pub log: PathBuf,
    /// Trial annotations (metrics need them).
    pub trials: Option<PathBuf>,
    /// One condition, or every one (`None`: each into a folder of its own).
    pub condition: Option<Condition>,
    /// The interaction logic's settings.
    pub settings: Settings,
    /// Labels outside the vocabulary are REJECT instead of an error.
    pub unknown_label_as_reject: bool,
    /// Also write states.jsonl.
    pub states: bool,
    /// The output folder (new or empty, or with `force` its files of the same names replaced).
    pub out: PathBuf,
    /// Replace files in a non-empty `out`.
    pub force: bool,
}

/// The parameters in effect under a condition, for metrics.json.
pub fn effective_params(vocab: &Vocabulary, s: &Settings, c: Condition) -> Value {
    let e = s.effective(vocab, c);
    let confirm: serde_json::Map<String, Value> = vocab
        .iter()
        .zip(&e.confirm_us)
        .map(|((_, g), us)| (g.name.clone(), json!(*us as f64 / 1e6)))
        .collect();
    json!({
        "authorisation": e.authorise,
        "auth_window_s": e.auth_window_us as f64 / 1e6,
        "track_persistence_s": e.track_persistence_us.map(|us| us as f64 / 1e6),
        "confirm_s": confirm,
    })
}

/// Runs the replay; the log's warnings go to `warn`. Returns the comparison table in Markdown
/// when metrics were computed (trials given).
pub fn run(
    j: &ReplayJob,
    vocab: &Vocabulary,
    warn: &mut dyn FnMut(String),
) -> Result<Option<String>, EvalError> {
    let conditions: Vec<Condition> = j.condition.map(|c| vec![c]).unwrap_or_else(|| Condition::ALL.to_vec());
    let opts = LogOptions { unknown_label_as_reject: j.unknown_label_as_reject };
    let log = crate::read_log(&j.log, vocab, opts)?;
    for w in &log.warnings {
        warn(format!("warning: {w}"));
    }
    let trials = match &j.trials {
        Some(p) => {
            let t = crate::read_trials(p, vocab)?;
            Some(crate::assign_trials(&log, &t, &p.display().to_string())?)
        }
        None => None,
    };
    files::out_dir(&j.out, j.force)?;
    let mut rows = Vec::new();
    for &c in &conditions {
        let dir = if j.condition.is_none() { j.out.join(c.as_str()) } else { j.out.clone() };
        std::fs::create_dir_all(&dir).map_err(|e| OutputError::io("creating", &dir, e))?;
        let result = if j.states {
            with_states(vocab, &j.settings, c, &log, &dir.join("states.jsonl"))?
        } else {
            crate::replay_log(vocab, &j.settings, c, &log)?
        };
        output::write_commands(&dir.join("commands.jsonl"), &log, &result)?;
        if let Some(t) = &trials {
            let m = output::evaluate(vocab, &log, &result, t);
            output::write_metrics(&dir, &m, c, &effective_params(vocab, &j.settings, c))?;
            rows.push((c, m));
        }
    }
    if rows.is_empty() {
        return Ok(None);
    }
    // What was replayed, for the report (it draws each trial's frames from the log).
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string();
    let about = json!({"log": abs(&j.log), "trials": j.trials.as_deref().map(abs),
                       "conditions": conditions.iter().map(|c| c.as_str()).collect::<Vec<_>>()});
    files::write_into(&j.out.join("replay.json"), format!("{about:#}\n").as_bytes())?;
    let (csv, md) = output::comparison_table(&rows);
    if j.condition.is_none() {
        files::write_into(&j.out.join("comparison.csv"), csv.as_bytes())?;
        files::write_into(&j.out.join("comparison.md"), md.as_bytes())?;
    }
    Ok(Some(md))
}

/// Replays `log` under `c`, the machine's state after every frame into `path` (states.jsonl).
fn with_states(
    vocab: &Vocabulary,
    settings: &Settings,
    c: Condition,
    log: &RecognitionLog,
    path: &Path,
) -> Result<ReplayResult, EvalError> {
    // A link of that name is replaced itself, not written through.
    if path.symlink_metadata().is_ok_and(|m| m.file_type().is_symlink()) {
        std::fs::remove_file(path).map_err(|e| OutputError::io("replacing", path, e))?;
    }
    let f = std::fs::File::create(path).map_err(|e| OutputError::io("creating", path, e))?;
    let mut w = std::io::BufWriter::new(f);
    let mut commands = Vec::new();
    let mut err = None;
    for s in &log.sessions {
        let mut out = Vec::new();
        crate::replay_session(vocab, settings, c, &s.frames, &log.file, &mut out, |f, st| {
            let line = diversign_wire::ReplayState {
                t: f.t.secs(),
                session: s.value.clone(),
                label: vocab.label_name(f.label).to_string(),
                state: diversign_wire::LogicState::from(&st.view(vocab)),
            };
            let text = serde_json::to_string(&line).unwrap_or_default();
            if let Err(e) = writeln!(w, "{text}") {
                err.get_or_insert(e);
            }
        })?;
        commands.push(out);
    }
    if let Some(e) = err {
        return Err(OutputError::io("writing", path, e).into());
    }
    w.flush().map_err(|e| OutputError::io("writing", path, e))?;
    Ok(ReplayResult { condition: c, commands })
}
