//! Offline evaluation: reading recognition logs and trial annotations, replaying them through the
//! interaction logic, and the trial metrics of docs/design.md §4 (MTR, IFTR, incorrect output, per-gesture
//! trigger rates, response delay, Tracking premature interruption); and simulated underwater views of
//! land photos with the evaluation of perception on them (`underwater`).

pub mod analysis;
pub mod log;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod recognition;
pub mod refset_eval;
pub mod replay;
pub mod report;
pub mod scoring;
pub mod sessions;
pub mod stats;
pub mod sweep;
pub mod trials;
pub mod underwater;

pub use log::{parse_log, read_log, Frame, LogOptions, RecognitionLog, Session};
pub use metrics::{compute_metrics, Metrics, SessionRun, TrialOutcome};
pub use replay::{replay_log, replay_session, ReplayResult};
pub use trials::{assign_trials, parse_trials, read_trials, Trial};

/// Errors from reading or evaluating recordings; every variant names the file and, where it can,
/// the line.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A file could not be read or written.
    #[error("{file}: {err}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error (not a `source`: its text is already in the message).
        err: std::io::Error,
    },
    /// A line of an input file is wrong.
    #[error("{file}:{line}: {msg}")]
    Line {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
}

impl EvalError {
    pub(crate) fn line(file: &str, line: usize, msg: impl Into<String>) -> Self {
        EvalError::Line { file: file.to_string(), line, msg: msg.into() }
    }

    pub(crate) fn io(file: &std::path::Path, source: std::io::Error) -> Self {
        EvalError::Io { file: file.display().to_string(), err: source }
    }

    /// Reading `file` as text failed: an I/O error, or bytes that are not UTF-8 on a line.
    pub(crate) fn text(file: &std::path::Path, e: diversign_core::text::TextError) -> Self {
        match e {
            diversign_core::text::TextError::Io(err) => EvalError::io(file, err),
            e => EvalError::line(&file.display().to_string(), e.line().unwrap_or(0), e.to_string()),
        }
    }
}
