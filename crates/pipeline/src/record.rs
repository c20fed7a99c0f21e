//! The recorder: an [`Observer`] that appends and flushes one record per line into a recording
//! folder, in the [`crate::wire`] schema (a replay reads `recognitions.jsonl` through
//! `diversign_eval::log`, as the wire's `LabelLine`: `t`, `label`, `session`, `candidate`,
//! `gate_ratio`, and for the report and the browser the frame's name and its hands):
//!
//! - `recognitions.jsonl`: one [`Recognition`] per frame (the replay format), hands with their
//!   landmarks;
//! - `commands.jsonl`: one [`CommandRecord`] per command (a `safety` field for the stall hold and
//!   a stop; `sent: false` while gesture control was paused or the vehicle not the diver's;
//!   `delivery` what became of it when issued, with `why`);
//! - `states.jsonl`: one [`StateRecord`] per frame (the logic's state, the setpoint, the pose; on
//!   a MAVLink vehicle its status too: control, link, armed, modes, telemetry, alarms, and what
//!   became of the newest commands);
//! - `marks.jsonl`: operator's markers ([`MarkRecord`]);
//! - `config.json` at the start, `end.json` at the end ([`EndRecord`]).

use crate::wire::{self, EndReason, EndRecord, MarkRecord, RunInfo};
use crate::{CommandEvent, EndEvent, FrameEvent, Observer, PipelineError};
use diversign_vehicle::Setpoint;
use std::path::Path;

fn out(e: std::io::Error) -> PipelineError {
    PipelineError::Output(e.to_string())
}

/// Records a run into a folder.
pub struct Recorder {
    rec: diversign_media::Recorder,
    /// Whether frames are being recorded (the console can stop and start).
    pub active: bool,
    /// end.json is written.
    ended: bool,
    /// The last frame's time, the frames and commands seen (for an end.json written on drop).
    last: (f64, usize, usize),
}

impl Recorder {
    /// Creates the recording in `dir` (new or empty) with `config`.
    pub fn create(dir: &Path, config: &RunInfo) -> Result<Recorder, PipelineError> {
        let rec = diversign_media::Recorder::create(dir, config)
            .map_err(|e| PipelineError::Output(format!("recording into {}: {e}", dir.display())))?;
        Ok(Recorder { rec, active: true, ended: false, last: (0.0, 0, 0) })
    }

    /// The recording's folder.
    pub fn dir(&self) -> &Path {
        self.rec.dir()
    }

    /// Writes an operator's marker.
    pub fn mark(&mut self, t: f64, text: &str) -> Result<(), PipelineError> {
        self.rec.mark(&MarkRecord { t, mark: text.to_string() }).map_err(out)
    }
}

impl Observer for Recorder {
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        self.last = (f.t.secs(), f.index + 1, self.last.2 + f.commands.len());
        if !self.active {
            return Ok(());
        }
        for c in f.commands {
            self.rec.command(&wire::command(c)).map_err(out)?;
        }
        self.rec.recognition(&wire::recognition(f)).map_err(out)?;
        self.rec.state(&wire::state(f)).map_err(out)
    }

    fn command(&mut self, c: &CommandEvent) -> Result<(), PipelineError> {
        self.rec.command(&wire::command(c)).map_err(out)
    }

    fn end(&mut self, e: &EndEvent) -> Result<(), PipelineError> {
        self.ended = true;
        self.rec.end(&wire::end(e)).map_err(out)
    }
}

impl Drop for Recorder {
    /// A recording dropped before its end (a panic unwinding) still says how it ended.
    fn drop(&mut self) {
        if !self.ended {
            let (t, frames, commands) = self.last;
            let e = EndRecord {
                t,
                reason: EndReason::CutShort,
                frames,
                setpoint: Setpoint::default(),
                commands,
                heard_by_watch: None,
            };
            let _ = self.rec.end(&e);
        }
    }
}
