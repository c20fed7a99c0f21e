//! Replaying a recognition log through the interaction machine, one fresh machine per session.

use crate::{EvalError, Frame, RecognitionLog};
use diversign_core::{CommandEvent, Vocabulary};
use diversign_interact::{Condition, Machine, Settings, State};

/// The commands a replay produced, per session (index-aligned with the log's sessions).
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayResult {
    /// The condition replayed.
    pub condition: Condition,
    /// Commands per session, in time order.
    pub commands: Vec<Vec<CommandEvent>>,
}

/// Replays one session's frames; `on_state` sees each frame and the state after it.
pub fn replay_session(
    vocab: &Vocabulary,
    settings: &Settings,
    condition: Condition,
    frames: &[Frame],
    file: &str,
    out: &mut Vec<CommandEvent>,
    mut on_state: impl FnMut(&Frame, State),
) -> Result<(), EvalError> {
    let mut m = Machine::new(vocab, settings, condition);
    for f in frames {
        m.step(f.t, f.label, out).map_err(|e| EvalError::line(file, f.line, e.to_string()))?;
        on_state(f, m.state());
    }
    Ok(())
}

/// Replays every session of a log under one condition.
pub fn replay_log(
    vocab: &Vocabulary,
    settings: &Settings,
    condition: Condition,
    log: &RecognitionLog,
) -> Result<ReplayResult, EvalError> {
    let mut commands = Vec::with_capacity(log.sessions.len());
    for s in &log.sessions {
        let mut out = Vec::new();
        replay_session(vocab, settings, condition, &s.frames, &log.file, &mut out, |_, _| {})?;
        commands.push(out);
    }
    Ok(ReplayResult { condition, commands })
}
