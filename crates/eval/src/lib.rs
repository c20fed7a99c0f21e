//! Offline evaluation: reading recognition logs and trial annotations, replaying them through the
//! interaction logic, and the trial metrics of docs/design.md §4 (MTR, IFTR, incorrect output, per-gesture
//! trigger rates, response delay, Tracking premature interruption); and simulated underwater views of
//! land photos with the evaluation of perception on them (`underwater`).

pub mod analysis;
pub mod demo_input;
pub mod distance;
pub mod log;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod recognition;
pub mod refset_eval;
pub mod replay;
pub mod replay_dir;
pub mod report;
pub mod scoring;
pub mod sessions;
pub mod simulated;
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
    /// A file could not be read, or a line of it is wrong.
    #[error(transparent)]
    File(#[from] diversign_core::text::FileError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] diversign_core::files::OutputError),
    /// A landmark file.
    #[error(transparent)]
    Recognize(#[from] diversign_recognize::RecognizeError),
    /// The inputs do not allow what was asked (the message says why).
    #[error("{0}")]
    Invalid(String),
}

impl EvalError {
    pub(crate) fn line(file: &str, line: usize, msg: impl Into<String>) -> Self {
        EvalError::File(diversign_core::text::FileError::line(file, line, msg))
    }

    pub(crate) fn io(file: &std::path::Path, source: std::io::Error) -> Self {
        EvalError::File(diversign_core::text::FileError::io(&file.display().to_string(), source))
    }

    /// Reading `file` as text failed: an I/O error, or bytes that are not UTF-8 on a line.
    pub(crate) fn text(file: &std::path::Path, e: diversign_core::text::TextError) -> Self {
        EvalError::File(diversign_core::text::FileError::text(&file.display().to_string(), e))
    }
}
